"""Independent replay of a counterexample of :func:`~mcsynth.strategy.verify.verify`.

:func:`replay` re-evaluates a failing :class:`~mcsynth.strategy.verdict.VerifyResult`
from its valuations alone, with the plain
:func:`~mcsynth.logic.evaluate.compile_formula` and none of the checker's
tables, joins or graph code, so that tests and callers can confirm that a
trace really shows what it claims.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.tabulate import vars_by_name
from mcsynth.strategy.verdict import Value, VerifyResult, decode

__all__ = ["replay"]


def _encode(spec: GR1Spec, val: Mapping[str, Value]) -> dict[str, int]:
    return {v.name: v.domain.encode(val[v.name]) for v in spec.variables if v.name in val}


def _holds(clauses: Sequence[Clause], vmap: dict[str, Variable],
           a: Mapping[str, int]) -> list[bool]:
    return [bool(np.asarray(compile_formula(c.formula, vmap)(a))) for c in clauses]


def replay(spec: GR1Spec, result: VerifyResult, mealy: Mealy | None = None) -> str | None:
    """Re-check a counterexample from its valuations alone; ``None`` if it is genuine.

    Otherwise a sentence saying what is wrong with it.  With ``mealy``, the
    trace must also follow the machine's transitions (``result.nodes``).
    """
    if result.ok:
        return "not a counterexample"
    vmap = vars_by_name(spec)
    tr = [_encode(spec, s) for s in result.trace]
    full = [s for s in tr if len(s) == len(spec.variables)]

    def step(i: int) -> dict[str, int]:
        a: dict[str, int] = dict(tr[i])
        a.update({key(k, True): v for k, v in tr[i + 1].items()})
        return a

    if not tr:
        # only "the machine has no initial node at all" has nothing to show
        if result.kind == "init" and mealy is not None and not mealy.initial.size:
            return None
        return "empty trace"
    if not all(_holds(spec.env_init, vmap, tr[0])):
        return "the first state violates env_init"
    if mealy is not None and result.kind != "init":
        real = [i for i in result.nodes if i >= 0]
        if not real or real[0] not in set(int(x) for x in mealy.initial):
            return "the trace does not start in an initial node"
        for i, j in zip(real, real[1:]):
            if j not in set(int(x) for x in mealy.successors(i)):
                return f"{i} -> {j} is not a transition of the machine"
        for i, s in zip(real, full):
            if _encode(spec, decode(mealy.variables, mealy.state[i])) != s:
                return f"node {i} does not carry the valuation of the trace"
    last = len(tr) - 1
    for i in range(last):
        if not all(_holds(spec.env_safety, vmap, step(i))):
            return f"step {i} -> {i + 1} violates env_safety"
    kind = result.kind
    if kind == "init":
        if len(tr) != 1:
            return "an init counterexample has one state"
        if result.clause is not None:
            return None if not _holds([result.clause], vmap, tr[0])[0] else "sys_init holds"
        return None
    for i in range(last - (1 if kind in ("deadlock", "nondeterminism", "safety") else 0)):
        if not all(_holds(spec.sys_safety, vmap, step(i))):
            return f"step {i} -> {i + 1} already violates sys_safety"
    if kind == "safety":
        if last < 1 or result.clause is None:
            return "a safety counterexample needs a transition and a clause"
        return None if not _holds([result.clause], vmap, step(last - 1))[0] else \
            "the last transition satisfies the clause"
    if kind in ("deadlock", "nondeterminism"):
        if last < 1:
            return "no move"
        if mealy is not None:
            u = [i for i in result.nodes if i >= 0][-1]
            want = tuple(tr[last][v.name] for v in mealy.inputs)
            hits = [j for j in mealy.successors(u)
                    if tuple(int(x) for x in mealy.state[j, :len(mealy.inputs)]) == want]
            if kind == "deadlock" and hits:
                return "the machine does answer that move"
            if kind == "nondeterminism" and len(set(int(h) for h in hits)) < 2:
                return "the machine answers that move once"
        return None
    if kind == "liveness":
        loop = result.loop
        if loop is None or not 0 <= loop <= last or result.clause is None:
            return "a liveness counterexample needs a loop start and a goal"
        back = dict(tr[last])
        back.update({key(k, True): v for k, v in tr[loop].items()})
        if not all(_holds(spec.env_safety, vmap, back)) or \
                not all(_holds(spec.sys_safety, vmap, back)):
            return "the step back to the loop start violates a safety clause"
        if mealy is not None:
            nodes = result.nodes
            if nodes[loop] not in set(int(x) for x in mealy.successors(nodes[last])):
                return "the loop does not close in the machine"
        cyc = tr[loop:]
        for j, c in enumerate(spec.env_justice):
            if not any(_holds([c], vmap, s)[0] for s in cyc):
                return f"the loop never satisfies env justice {j}"
        if any(_holds([result.clause], vmap, s)[0] for s in cyc):
            return "the loop reaches the goal"
        return None
    return f"unknown kind {kind!r}"
