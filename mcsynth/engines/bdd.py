"""The ``bdd`` engine: symbolic GR(1) synthesis on binary decision diagrams.

In the way of gr1c and slugs, in three modules:

* :mod:`mcsynth.engines.bdd_game` -- the bit encoding (current and next
  bits interleaved, grouped for CUDD's dynamic reordering), the
  conjunctively partitioned transition relations with early
  quantification, and ``cpre`` as chains of ``and_exists``;
* :mod:`mcsynth.engines.bdd_fixpoint` -- the three-nested fixpoint of
  Piterman, Pnueli and Sa'ar (JCSS 78(3) 2012, eq. (3)), stopped early
  once the initial condition fails;
* :mod:`mcsynth.engines.bdd_strategy` -- the mode-counter strategy of JCSS
  2012 Sec. 5 as BDD relations, whose reachable part alone is enumerated
  into a :class:`~mcsynth.strategy.mealy.Mealy`, counted first and bounded
  by the memory budget and the deadline.

With ``strategy=False`` (``synth -r``, as ``gr1c -r``) the engine keeps no
intermediate sets, builds no strategy and enumerates nothing: the initial
condition (:class:`~mcsynth.engines.base.InitSemantics`) is decided on the
BDDs.  With a strategy, the initial states are a BDD too (one output per
initial input valuation, the least, for ``ALL_ENV_EXIST_SYS_INIT``), listed
only as part of the reachable strategy.

Backend: ``dd.cudd`` when importable, else the pure-Python ``dd.autoref``.
"""

from __future__ import annotations

import time
from typing import Any

from mcsynth.engines.base import InitSemantics, Progress, Result, Status
from mcsynth.engines.bdd_fixpoint import Fixpoint, solve_gr1
from mcsynth.engines.bdd_game import SymbolicGame, bdd_backend
from mcsynth.engines.bdd_strategy import determinize, enumerate_strategy
from mcsynth.engines.support import Deadline, check_domains, verified_for_init
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.limits import LimitExceeded
from mcsynth.logic.spec import GR1Spec

__all__ = ["BddEngine", "ENGINE", "SymbolicGame", "bdd_backend", "solve_gr1"]


def _init_failure(g: SymbolicGame, z: Any, init: InitSemantics) -> str:
    """Why the initial condition fails on ``z`` ("" when it holds).

    Each condition only asks more of a smaller ``z``, so it may be tested on
    the fixpoint's over-approximations.
    """
    false = g.bdd.false
    if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        good_x = g.exist(g.y, g.sys_init & z)
        if g.env_init & ~good_x != false:
            return "some initial input valuation has no winning initial output"
        return ""
    if init is InitSemantics.ONE_SIDE_INIT and g.spec.sys_init:
        # gr1c: a nonempty SYSINIT alone is quantified existentially
        if g.sys_init & z == false:
            return ("sys_init is unsatisfiable" if g.sys_init == false else
                    "no state satisfying sys_init is winning")
        return ""
    if _all_initial(g, init) & ~z != false:
        return "some initial state is losing for the system"
    return ""


def _all_initial(g: SymbolicGame, init: InitSemantics) -> Any:
    """The initial states every one of which must be winning (ALL_INIT, ONE_SIDE_INIT, ROBOTICS)."""
    if init is InitSemantics.ONE_SIDE_INIT:
        return g.env_init & g.dom
    return g.env_init & g.sys_init


def _initial_set(g: SymbolicGame, z: Any, init: InitSemantics, deadline: Deadline) -> Any:
    """The strategy's initial states (mode 0) as a BDD over the current bits."""
    if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        ybits = [n for v in g.outputs for n in reversed(g.bit_names[(v.name, False)])]
        return determinize(g, g.env_init & g.sys_init & z, ybits, deadline)
    if init is InitSemantics.ONE_SIDE_INIT and g.spec.sys_init:
        return g.bdd.cube(g.bdd.pick(g.sys_init & z, care_vars=set(g.x + g.y)))
    return _all_initial(g, init)


def _roots(g: SymbolicGame, spec: GR1Spec, init: InitSemantics) -> Any:
    if init is InitSemantics.ONE_SIDE_INIT:
        return g.sys_init if spec.sys_init else g.env_init & g.dom
    return g.env_init & g.sys_init


# construction + fixpoint seconds under which the reachable states are counted by default
_COUNT_BELOW = 0.5


class BddEngine:
    """Symbolic GR(1) synthesis with ``dd`` (see module docstring)."""

    name = "bdd"

    def __init__(self, backend: str | None = None, count_states: bool | None = None,
                 reduce: bool = True) -> None:
        self.backend = backend
        # solve without the outputs nobody reads (mcsynth.engines.reduce), then lift
        self.reduce = reduce
        # the reachable-state count is a statistic: None counts it for small specs only
        self.count_states = count_states

    def synthesize(self, spec: GR1Spec, *,
                   init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                   strategy: bool = True, timeout: float | None = None,
                   progress: Progress | None = None) -> Result:
        t0 = time.perf_counter()
        check_domains(spec, self.name)
        if init is InitSemantics.ONE_SIDE_INIT and spec.env_init and spec.sys_init:
            raise McsynthError("ONE_SIDE_INIT needs env_init or sys_init to be empty; "
                               "both are given")
        try:
            return self._synthesize(spec, init, strategy, Deadline(timeout, "bdd synthesis"),
                                    progress)
        except TimeoutExpired as e:
            return Result(Status.UNKNOWN, self.name, reason=e.message,
                          stats={"seconds": time.perf_counter() - t0, "timeout": timeout})

    def _synthesize(self, spec: GR1Spec, init: InitSemantics, strategy: bool, deadline: Deadline,
                    progress: Progress | None) -> Result:
        # the reduced spec's REALIZABLE holds only once its strategy lifts, so realizability
        # alone is decided on the spec itself (the BDDs do not mind the unread outputs)
        if strategy and self.reduce and init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
            from mcsynth.engines.reduce import reduce_spec
            red = reduce_spec(spec)
            if red is not None:
                got = self._solve(red.spec, spec, init, strategy, deadline, progress, red)
                if got is not None:
                    return got
        got = self._solve(spec, spec, init, strategy, deadline, progress, None)
        assert got is not None
        return got

    def _solve(self, spec: GR1Spec, original: GR1Spec, init: InitSemantics, strategy: bool,
               deadline: Deadline, progress: Progress | None, red: Any) -> Result | None:
        """Solve ``spec``; with ``red`` (a :class:`~mcsynth.engines.reduce.Reduction` of
        ``original``) lift the strategy back, or return None when it does not lift.

        The reduced spec only drops guarantees, so its UNREALIZABLE is final; a
        lifted strategy is verified against ``original``, never trusted.
        """
        t0 = deadline.start
        g = SymbolicGame(spec, self.backend, deadline)
        t1 = time.perf_counter()
        fix: Fixpoint = solve_gr1(g, deadline, progress, keep=strategy,
                                  still_ok=lambda z: not _init_failure(g, z, init))
        t2 = time.perf_counter()
        why = _init_failure(g, fix.z, init)
        stats: dict[str, Any] = {
            "backend": type(g.bdd).__module__,
            "bdd_nodes": len(g.bdd),
            "partitions": [len(g.env_sched.steps), len(g.sys_sched.steps)],
            "fixpoint_iterations": fix.iterations,
            "construction_seconds": t1 - t0,
            "fixpoint_seconds": t2 - t1,
        }
        if not fix.early:
            stats["winning_states"] = g.count(fix.z)
        # the states explicit enumeration would visit, for comparison of sizes
        # (a statistic only: the forward images of a holistic spec can cost far more
        # than its fixpoint, so they get a budget of their own and are dropped past it)
        count = self.count_states if self.count_states is not None else t2 - t0 < _COUNT_BELOW
        reach = g.reachable(_roots(g, spec, init), deadline, budget=max(1.0, 2.0 * (t2 - t0))) \
            if count else None
        if reach is not None:
            stats["states"] = g.count(reach)
        if why:
            stats["seconds"] = time.perf_counter() - t0
            return Result(Status.UNREALIZABLE, self.name, stats=stats, reason=why)
        starts = _initial_set(g, fix.z, init, deadline)
        if starts == g.bdd.false:
            why = "vacuous: there is no initial state, so every strategy satisfies the spec"
            stats["vacuous"] = True
        mealy = None
        if strategy:
            from mcsynth.strategy.minimize import minimize
            t3 = time.perf_counter()
            try:
                raw = enumerate_strategy(g, fix, starts, deadline, stats)
            except LimitExceeded as e:
                stats["seconds"] = time.perf_counter() - t0
                return Result(Status.UNKNOWN, self.name, stats=stats,
                              reason=f"realizable, but no strategy within the limits: {e.message}")
            if red is not None:
                raw = red.lift(raw)
                if raw is None:
                    return None
                stats["reduced_outputs"] = list(red.names)
            t4 = time.perf_counter()
            stats["extraction_seconds"] = t4 - t3
            stats["strategy_states_before"] = raw.n_nodes
            mealy = verified_for_init(minimize(raw), original, init, self.name)
            stats["verify_seconds"] = time.perf_counter() - t4
            stats["strategy_states"] = mealy.n_nodes
        stats["seconds"] = time.perf_counter() - t0
        return Result(Status.REALIZABLE, self.name, strategy=mealy, stats=stats, reason=why)


ENGINE = BddEngine()
