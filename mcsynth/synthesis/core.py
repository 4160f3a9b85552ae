"""Unrealizable cores: a minimal set of guarantees that is still unrealizable.

:func:`unrealizable_core` shrinks the system guarantees of an unrealizable
spec to a minimal set that is still unrealizable, by deletion (the
classic linear deletion filter for minimal unsatisfiable subsets, e.g.
Marques-Silva, *Minimal unsatisfiability: models, algorithms and
applications*, ISMVL 2010; used for GR(1) by Cimatti, Roveri, Schuppan and
Tchaltsev, *Diagnostic information for realizability*, VMCAI 2008): try
each guarantee clause in turn, drop it for good when the rest is still
unrealizable.  Every clause that remains is necessary: without it (and
with the other remaining ones) the spec becomes realizable.  Assumptions
are kept whole.  Each realizability check is one run of the explicit
engine without strategy extraction: the engine that decides is passed in
(``decide``), so this module needs no engine and the explicit one
(:func:`mcsynth.synthesis.explicit.unrealizable_core`) can call it for its
own ``core=True``.
"""

from __future__ import annotations

import time
from typing import Callable

from mcsynth.engines.base import Status
from mcsynth.errors import TimeoutExpired
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["deletion_core", "Decide"]

_GUARANTEES = ("sys_init", "sys_safety", "sys_justice")

# decide(spec, seconds left or None) -> the spec's status; UNKNOWN when time ran out
Decide = Callable[[GR1Spec, "float | None"], Status]


def _check(decide: Decide, spec: GR1Spec, deadline: float | None) -> Status:
    left = None if deadline is None else deadline - time.perf_counter()
    if left is not None and left <= 0:
        raise TimeoutExpired("the unrealizable core did not finish within the timeout")
    status = decide(spec, left)
    if status is Status.UNKNOWN:
        raise TimeoutExpired("the unrealizable core did not finish within the timeout")
    return status


def deletion_core(spec: GR1Spec, decide: Decide, *, timeout: float | None = None,
                  progress: Callable[[int, int | None, str], None] | None = None
                  ) -> tuple[Clause, ...]:
    """A minimal set of guarantee clauses that is still unrealizable (see module docstring).

    ``spec`` must be unrealizable by ``decide``; the result is in the
    order of the spec's sections (sys_init, sys_safety, sys_justice).
    """
    deadline = None if timeout is None else time.perf_counter() + timeout
    keep: dict[str, list[Clause]] = {s: list(spec.section(s)) for s in _GUARANTEES}  # type: ignore[arg-type]
    total = sum(len(v) for v in keep.values())
    done = 0
    for sec in _GUARANTEES:
        idx = 0
        while idx < len(keep[sec]):
            trial = {s: tuple(v) for s, v in keep.items()}
            trial[sec] = tuple(keep[sec][:idx] + keep[sec][idx + 1:])
            if _check(decide, spec.with_sections(**trial), deadline) is Status.UNREALIZABLE:
                keep[sec].pop(idx)
            else:
                idx += 1
            done += 1
            if progress is not None:
                progress(done, total, "core candidates")
    return tuple(c for s in _GUARANTEES for c in keep[s])
