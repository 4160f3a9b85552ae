"""Plumbing shared by the sat, smt and bdd engines: backends, deadlines, verification.

Owns the checks every engine result goes through before it is returned:
an optional backend that is missing becomes a :class:`McsynthError` that
lists the backends that are importable here, a ``timeout`` becomes a
:class:`Deadline` that raises :class:`TimeoutExpired`, and a strategy is
handed to the independent :func:`mcsynth.strategy.verify.verify` -- a
strategy that fails it is an engine bug, reported as such, never returned.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass

from mcsynth.engines.base import InitSemantics
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["Deadline", "available_backends", "require", "verified", "BACKENDS"]

# backend name -> module to import
BACKENDS: dict[str, str] = {
    "cudd": "dd.cudd", "autoref": "dd.autoref", "pysat": "pysat.solvers", "z3": "z3",
}


def available_backends() -> list[str]:
    """The optional solver backends importable in this Python."""
    out = []
    for name, mod in BACKENDS.items():
        try:
            importlib.import_module(mod)
        except ImportError:
            continue
        out.append(name)
    return out


def require(name: str, engine: str) -> object:
    """Import backend ``name`` or fail with the list of the available ones."""
    try:
        return importlib.import_module(BACKENDS[name])
    except ImportError:
        have = ", ".join(available_backends()) or "none"
        raise McsynthError(
            f'engine "{engine}" needs the backend "{name}" ({BACKENDS[name]}), which is not '
            f"installed; the available backends are: {have}") from None


@dataclass
class Deadline:
    """A wall-clock budget; :meth:`check` raises :class:`TimeoutExpired` past it."""

    timeout: float | None
    what: str = "synthesis"

    def __post_init__(self) -> None:
        self.start = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def remaining(self) -> float | None:
        return None if self.timeout is None else self.timeout - self.elapsed()

    def check(self) -> None:
        if self.timeout is not None and self.elapsed() > self.timeout:
            raise TimeoutExpired(f"{self.what} did not finish within the timeout of "
                                 f"{self.timeout:g} s")


def verified(mealy: Mealy, spec: GR1Spec, init: InitSemantics, engine: str) -> Mealy:
    """``mealy`` if it passes :func:`verify`; an engine bug otherwise."""
    from mcsynth.strategy.verify import verify
    res = verify(mealy, spec, init)
    if not res.ok:
        raise McsynthError(
            f'internal error: the strategy of engine "{engine}" for {spec.name} fails '
            f"verification ({res.kind}: {res.message})")
    return mealy
