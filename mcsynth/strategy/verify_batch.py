"""Verification of many machines against specs of one shape, sharing the work.

The robots of a flow have specs that differ only in names; checking each on
its own would compile, split and tabulate the same clauses once per robot.
:func:`verify_all` renames and hash-conses the specs so that one
:class:`~mcsynth.strategy.tabulate.VarMap` serves every check; each machine
is still checked by the same :class:`~mcsynth.strategy.verify.Verifier`.
"""

from __future__ import annotations

import time
from typing import Callable, Sequence

from mcsynth.engines.base import InitSemantics
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Formula, Name, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.clause_pieces import forget_keys
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.tabulate import VarMap
from mcsynth.strategy.verdict import VerifyResult
from mcsynth.strategy.verify import ALL_ENV_EXIST_SYS_INIT, Verifier, check_variables, verify

__all__ = ["verify_all"]


def verify_all(jobs: Sequence[tuple[Mealy, GR1Spec]],
               init: InitSemantics = ALL_ENV_EXIST_SYS_INIT, *,
               deterministic: bool = True,
               before: Callable[[], object] | None = None) -> list[VerifyResult]:
    """``[verify(m, spec) for m, spec in jobs]``, sharing the work on the specs.

    The robots of a flow have specs of one shape: the same variables up to
    their names (same domains and owners, in order) and mostly the same
    clauses up to those names.  Each spec is renamed to the first one's
    variable names, its formulas hash-consed into one table (equal
    sub-formulas of different jobs become one object), and all checks share
    one :class:`VarMap`: a clause that two jobs have is split, compiled and
    tabulated once, and so is a bucket of such clauses.  Each machine is
    still checked on its own, against its own spec.  A job that fails is
    checked again by :func:`verify`, so its counterexample and clause are
    in its own names.  Specs of other shapes are checked one by one.

    ``before`` is called before each job (e.g. to raise on a timeout); each
    result's ``stats["seconds"]`` is the time its job took.
    """
    jobs = list(jobs)
    for m, spec in jobs:
        check_variables(m, spec)
    if len(jobs) < 2:
        return [_timed(lambda: verify(m, spec, init, deterministic=deterministic), before)
                for m, spec in jobs]
    m0, s0 = jobs[0]
    shape = [(v.domain, v.owner) for v in s0.variables]
    names = {v.name: v for v in s0.variables}
    interned: dict[Formula, Formula] = {}
    vmap = VarMap(names)
    out: list[VerifyResult] = []

    def one(m: Mealy, spec: GR1Spec) -> VerifyResult:
        if [(v.domain, v.owner) for v in spec.variables] != shape:
            return verify(m, spec, init, deterministic=deterministic)
        canon = _interned_spec(spec, s0.variables, interned)
        cm = Mealy(m0.inputs, m0.outputs, m.state, m.mode, m.initial, m.trans_ptr,
                   m.trans_to, m.rgrad, m.meta)
        try:
            res = Verifier(cm, canon, init, deterministic, vmap).run()
        except McsynthError:
            # e.g. a join another job tuned carries too many rows: the general path decides
            res = None
        return res if res is not None and res.ok else verify(m, spec, init,
                                                             deterministic=deterministic)

    try:
        for m, spec in jobs:
            out.append(_timed(lambda: one(m, spec), before))
    finally:
        forget_keys()
    return out


def _timed(run: Callable[[], VerifyResult], before: Callable[[], object] | None) -> VerifyResult:
    if before is not None:
        before()
    t0 = time.perf_counter()
    res = run()
    res.stats["seconds"] = time.perf_counter() - t0
    return res


def _interned_spec(spec: GR1Spec, variables: Sequence[Variable],
                   table: dict[Formula, Formula]) -> GR1Spec:
    """``spec`` over ``variables`` (renamed by position), every node taken from ``table``.

    Hash-consing bottom-up: a node's arguments are table entries already,
    so looking the node up compares them by identity, not by walking them.
    """
    names = {v.name: w.name for v, w in zip(spec.variables, variables)}
    memo: dict[int, Formula] = {}

    def canon(f: Formula) -> Formula:
        got = memo.get(id(f))
        if got is None:
            if isinstance(f, Op):
                g: Formula = Op(f.op, tuple(canon(a) for a in f.args))
            elif isinstance(f, Name):
                g = Name(names.get(f.name, f.name), f.primed)
            else:
                g = f
            got = memo[id(f)] = table.setdefault(g, g)
        return got

    def sec(cs: tuple[Clause, ...]) -> tuple[Clause, ...]:
        return tuple(Clause(canon(c.formula), c.loc, c.name) for c in cs)

    return GR1Spec(tuple(variables), sec(spec.env_init), sec(spec.sys_init),
                   sec(spec.env_safety), sec(spec.sys_safety), sec(spec.env_justice),
                   sec(spec.sys_justice), spec.name)
