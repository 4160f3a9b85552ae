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

from mcsynth import limits
from mcsynth.engines.base import InitSemantics
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.ast import TRUE, Const, Formula, Name, Op, conj, eq
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["Deadline", "available_backends", "require", "verified", "verified_for_init",
           "state_formula", "check_domains", "BACKENDS", "ENUMERATED_VALUES"]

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
        """Past this budget or the process's deadline (:mod:`mcsynth.limits`): raise."""
        if self.timeout is not None and self.elapsed() > self.timeout:
            raise TimeoutExpired(f"{self.what} did not finish within the timeout of "
                                 f"{self.timeout:g} s")
        limits.check(self.what)


#: most values of one variable an enumerating engine (explicit, sat, smt) lists
ENUMERATED_VALUES = 1 << 24

_INT64 = (-(1 << 63), (1 << 63) - 1)


def check_domains(spec: GR1Spec, engine: str) -> None:
    """Refuse, naming the variable, a domain ``engine`` cannot take -- before any work.

    Every engine stores a strategy's values in 64-bit integers, so bounds
    outside them fit none; the enumerating engines (explicit, sat, smt)
    list a variable's values, so one with more than
    :data:`ENUMERATED_VALUES` of them belongs to the bdd engine, which
    encodes values in bits.
    """
    for v in spec.variables:
        d = v.domain
        if d.is_bool or d.is_enum:
            continue
        if d.lo < _INT64[0] or d.hi > _INT64[1]:
            raise McsynthError(
                f"variable {v.name}: its range {d.lo}..{d.hi} does not fit in 64-bit integers, "
                f"in which every engine stores a strategy's values; use bounds within "
                f"{_INT64[0]}..{_INT64[1]}")
        if engine != "bdd" and d.size > ENUMERATED_VALUES:
            raise McsynthError(
                f"variable {v.name} has {d.size:,} values, too many for the {engine} engine, "
                f"which lists a variable's values (at most {ENUMERATED_VALUES:,}); the bdd "
                f"engine encodes them in bits (--engine bdd)")


def verified(mealy: Mealy, spec: GR1Spec, init: InitSemantics, engine: str) -> Mealy:
    """``mealy`` if it passes :func:`verify`; an engine bug otherwise."""
    from mcsynth.strategy.verify import verify
    res = verify(mealy, spec, init)
    if not res.ok:
        raise McsynthError(
            f'internal error: the strategy of engine "{engine}" for {spec.name} fails '
            f"verification ({res.kind}: {res.message})")
    return mealy


def state_formula(mealy: Mealy, node: int) -> Formula:
    """The conjunction ``v = value`` fixing every variable to its value at ``node``."""
    parts: list[Formula] = []
    for v, c in zip(mealy.variables, mealy.state[node]):
        if v.domain.is_bool:
            parts.append(Name(v.name) if c else Op("!", (Name(v.name),)))
        elif v.domain.is_enum:
            parts.append(eq(Name(v.name), Const(v.domain.values[int(c)])))
        else:
            parts.append(eq(Name(v.name), Const(int(c))))
    return conj(parts) if parts else TRUE


def verified_for_init(mealy: Mealy, spec: GR1Spec, init: InitSemantics, engine: str) -> Mealy:
    """:func:`verified`, where ONE_SIDE_INIT with a sys_init checks from the state picked.

    gr1c's ONE_SIDE_INIT quantifies a nonempty SYSINIT existentially: the
    strategy starts in one state of its choice, so (as the explicit engine
    does) the check is against the spec restricted to that state.
    """
    if init is InitSemantics.ONE_SIDE_INIT and spec.sys_init and mealy.initial.size:
        f = state_formula(mealy, int(mealy.initial[0]))
        spec = spec.with_sections(sys_init=(Clause(f, None, "chosen initial state"),))
    return verified(mealy, spec, init, engine)
