"""The ``explicit`` engine: GR(1) synthesis on the enumerated game graph (the default).

Pipeline of :func:`synthesize`: a large game whose environment has one move
per state (the holistic C_S) is first tried as a one-player lasso search on
a SAT solver (:mod:`mcsynth.engines.oneplayer`), its machine verified like
any other; with gr1c's default init semantics the game is then solved
without the outputs only system clauses read (:mod:`mcsynth.engines.reduce`,
a cone-of-influence reduction, whose strategy lifts back); otherwise
:func:`mcsynth.engines.game.build_game` enumerates the reachable game and
:func:`solve_game` finishes.

:func:`solve_game` is what every engine that enumerates a game needs after
the enumeration, in one place: the nested fixpoint and the initial-state
check (:mod:`mcsynth.engines.explicit`), then for a winning system the
strategy (:mod:`mcsynth.synthesis.extract`), minimized
(:mod:`mcsynth.strategy.minimize`) and checked by
:func:`mcsynth.strategy.verify.verify` before it is returned; for a losing
one the environment's counterstrategy (:mod:`mcsynth.synthesis.counter`)
and, when asked, the unrealizable core (:mod:`mcsynth.synthesis.core`).
The ``sat`` and ``smt`` engines (:mod:`mcsynth.synthesis.sat`) enumerate
their games with a solver and call it the same way.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from mcsynth.engines.base import InitSemantics, Progress, Result, Status
from mcsynth.engines.arena import Arena
from mcsynth.engines.explicit import InitCheck, init_roots, initial_check, solve
from mcsynth.engines.game import Game, build_game
from mcsynth.engines.game_limits import GameLimits
from mcsynth.engines.reduce import reduce_spec
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.ast import TRUE, Const, Formula, Op, conj, eq
from mcsynth.logic.ast import Name as NameNode
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy
from mcsynth.synthesis.core import deletion_core
from mcsynth.synthesis.extract import extract_strategy

__all__ = ["ExplicitEngine", "ENGINE", "synthesize", "solve_game", "unrealizable_core",
           "ONE_PLAYER_BUDGET"]


def _state_formula(game: Game, sid: int) -> Formula:
    vals = game.state_matrix(np.array([sid]))[0]
    parts: list[Formula] = []
    for v, c in zip(game.variables, vals):
        if v.domain.is_bool:
            parts.append(NameNode(v.name) if c else Op("!", (NameNode(v.name),)))
        elif v.domain.is_enum:
            parts.append(eq(NameNode(v.name), Const(v.domain.values[int(c)])))
        else:
            parts.append(eq(NameNode(v.name), Const(int(c))))
    return conj(parts) if parts else TRUE


def _verify(mealy: Mealy, spec: GR1Spec, init: InitSemantics, game: Game,
            chk: InitCheck) -> dict[str, Any]:
    from mcsynth.strategy.verify import verify
    vspec, vinit = spec, init
    if init is InitSemantics.ONE_SIDE_INIT and spec.sys_init:
        # the strategy picked one state of sys_init: check it from exactly that state
        f = _state_formula(game, int(chk.starts[0]))
        vspec = spec.with_sections(sys_init=(Clause(f, None, "chosen initial state"),))
    t0 = time.perf_counter()
    res = verify(mealy, vspec, vinit)
    if not res.ok:
        raise McsynthError(f"internal error: the explicit engine's strategy fails verification "
                           f"({res.kind}: {res.message})")
    return {"verify_seconds": time.perf_counter() - t0, "verified": True}


# seconds the one-player lasso search may take when synthesis has no timeout
ONE_PLAYER_BUDGET = 120.0


def synthesize(spec: GR1Spec, *, init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
               strategy: bool = True, counterstrategy: bool = True, minimize: bool = True,
               timeout: float | None = None, progress: Progress | None = None,
               limits: GameLimits | None = None, verify: bool = True,
               core: bool = False, reduce: bool = True, one_player: bool = True) -> Result:
    """Decide realizability of ``spec`` explicitly; optionally a verified Mealy machine.

    Unrealizable: ``Result.counterstrategy`` (unless ``counterstrategy`` is
    False) and, with ``core``, ``Result.core`` from
    :func:`unrealizable_core` (one synthesis per clause).
    With ``reduce`` (gr1c's default init semantics only) the game is first
    solved without the outputs nobody reads (:mod:`mcsynth.engines.reduce`).
    With ``one_player`` a large game whose environment has one move per
    state is first tried as a lasso search (:mod:`mcsynth.engines.oneplayer`),
    given half the timeout (or :data:`ONE_PLAYER_BUDGET` seconds without one).
    """
    t0 = time.perf_counter()
    from mcsynth.engines.support import check_domains
    check_domains(spec, "explicit")
    if one_player:
        from mcsynth.engines.oneplayer_gate import worth_trying
        if worth_trying(spec, init):
            from mcsynth.engines.oneplayer import synthesize_one_player
            budget = ONE_PLAYER_BUDGET if timeout is None else timeout / 2
            got = synthesize_one_player(spec, timeout=budget, progress=progress)
            if got is not None:
                got.stats["seconds"] = time.perf_counter() - t0
                if not strategy:
                    got.strategy = None
                return got
    if reduce and init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        got = _synthesize_reduced(spec, init=init, strategy=strategy,
                                  counterstrategy=counterstrategy, minimize=minimize,
                                  timeout=timeout, progress=progress, limits=limits,
                                  verify=verify, core=core, t0=t0)
        if got is not None:
            return got
    deadline = None if timeout is None else t0 + timeout
    try:
        game = build_game(spec, init_roots=init_roots(spec, init), deadline=deadline,
                          progress=progress, limits=limits)
    except TimeoutExpired as e:
        return Result(Status.UNKNOWN, "explicit", reason=e.message,
                      stats={"seconds": time.perf_counter() - t0, "timeout": timeout})
    except MemoryError:
        raise McsynthError("the explicit game does not fit in memory; try --engine bdd") from None
    return solve_game(spec, game, engine="explicit", init=init, strategy=strategy,
                      counterstrategy=counterstrategy, minimize=minimize, verify=verify,
                      core=core, t0=t0, timeout=timeout, progress=progress)


def _synthesize_reduced(spec: GR1Spec, *, init: InitSemantics, strategy: bool,
                        counterstrategy: bool, minimize: bool, timeout: float | None,
                        progress: Progress | None, limits: GameLimits | None, verify: bool,
                        core: bool, t0: float) -> Result | None:
    """Synthesis through the cone-of-influence reduction, or None to solve the full game.

    The reduced game drops guarantees, so its UNREALIZABLE is final; but the
    counterstrategy and core of the full game are what users replay, so the
    full game is solved when they are asked for.  A realizable reduced game
    counts only once its strategy lifts back to the original variables; the
    lifted machine is minimized and verified against the original ``spec``.
    """
    red = reduce_spec(spec)
    if red is None:
        return None
    # realizability only: the lift is the witness, nobody reads the machine,
    # so it is neither minimized nor verified (as on the full game, where
    # no machine is built at all)
    minimize = minimize and strategy
    verify = verify and strategy
    res = synthesize(red.spec, init=init, strategy=True, counterstrategy=False,
                     minimize=minimize, timeout=timeout, progress=progress, limits=limits,
                     verify=False, core=False, reduce=False, one_player=False)
    if res.status is Status.UNKNOWN:
        return res
    stats = dict(res.stats, reduced_outputs=list(red.names))
    if res.status is Status.UNREALIZABLE:
        if counterstrategy or core:
            return None
        stats["seconds"] = time.perf_counter() - t0
        return Result(Status.UNREALIZABLE, "explicit", stats=stats, reason=res.reason)
    assert res.strategy is not None
    t1 = time.perf_counter()
    mealy = red.lift(res.strategy)
    if mealy is None:
        return None
    stats["lift_seconds"] = time.perf_counter() - t1
    stats["strategy_states_before"] = mealy.n_nodes
    if minimize:
        from mcsynth.strategy.minimize import minimize as _min
        mealy = _min(mealy)
    stats["strategy_states"] = mealy.n_nodes
    stats["strategy_transitions"] = mealy.n_transitions
    if verify:
        from mcsynth.strategy.verify import verify as _check
        t2 = time.perf_counter()
        vres = _check(mealy, spec, init)
        if not vres.ok:
            raise McsynthError(f"internal error: the lifted strategy fails verification "
                               f"({vres.kind}: {vres.message})")
        stats.update(verify_seconds=time.perf_counter() - t2, verified=True)
    stats["seconds"] = time.perf_counter() - t0
    return Result(Status.REALIZABLE, "explicit", strategy=mealy if strategy else None,
                  stats=stats, reason=res.reason)


def solve_game(spec: GR1Spec, game: Game, *, engine: str, init: InitSemantics,
               strategy: bool = True, counterstrategy: bool = True, minimize: bool = True,
               verify: bool = True, core: bool = False, t0: float | None = None,
               timeout: float | None = None, progress: Progress | None = None) -> Result:
    """Solve an enumerated game of ``spec`` and build the :class:`Result` of ``engine``.

    Shared by every engine that enumerates the game its own way (explicit
    clause joins, SAT or SMT successor enumeration): the fixpoint, the
    initial-state check, the counterstrategy, strategy extraction,
    minimization and verification are the same for all of them.  ``t0`` is
    when the engine started; ``timeout`` counts from it.
    """
    t0 = time.perf_counter() if t0 is None else t0
    deadline = None if timeout is None else t0 + timeout
    try:
        arena = Arena(game)
        sol = solve(game, arena, keep_ranks=strategy, deadline=deadline, progress=progress)
    except TimeoutExpired as e:
        return Result(Status.UNKNOWN, engine, reason=e.message,
                      stats={"seconds": time.perf_counter() - t0, "timeout": timeout})
    except MemoryError:
        raise McsynthError("the explicit game does not fit in memory; try --engine bdd") from None
    chk = initial_check(game, sol, init)
    stats: dict[str, Any] = dict(game.stats)
    stats.update(sol.stats)
    stats["init"] = init.value
    if chk.vacuous:
        stats["vacuous"] = True
    if not chk.ok:
        cs = None
        if counterstrategy:
            from mcsynth.synthesis.counter import counterstrategy as build_cs
            try:
                cs = build_cs(game, sol, chk, init, arena=arena, deadline=deadline)
            except TimeoutExpired:
                cs = None
        core_clauses = None
        if core:
            left = None if deadline is None else max(deadline - time.perf_counter(), 0.0)
            try:
                core_clauses = unrealizable_core(spec, init=init, timeout=left)
            except TimeoutExpired:
                core_clauses = None
        stats["seconds"] = time.perf_counter() - t0
        return Result(Status.UNREALIZABLE, engine, counterstrategy=cs, core=core_clauses,
                      stats=stats, reason=chk.reason)
    mealy = None
    if strategy:
        try:
            mealy = extract_strategy(game, sol, chk.starts, deadline=deadline, shrink=minimize)
        except TimeoutExpired as e:
            return Result(Status.UNKNOWN, engine, reason=e.message,
                          stats=dict(stats, seconds=time.perf_counter() - t0))
        stats["strategy_states_before"] = mealy.n_nodes
        if minimize:
            from mcsynth.strategy.minimize import minimize as _min
            mealy = _min(mealy)
        stats["strategy_states"] = mealy.n_nodes
        stats["strategy_transitions"] = mealy.n_transitions
        if verify:
            stats.update(_verify(mealy, spec, init, game, chk))
    stats["seconds"] = time.perf_counter() - t0
    return Result(Status.REALIZABLE, engine, strategy=mealy, stats=stats, reason=chk.reason)


def unrealizable_core(spec: GR1Spec, *, init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                      timeout: float | None = None, progress: Progress | None = None
                      ) -> tuple[Clause, ...]:
    """A minimal set of guarantee clauses of the unrealizable ``spec`` that is still
    unrealizable under ``init`` (:func:`mcsynth.synthesis.core.deletion_core`, each
    candidate decided by this engine without a strategy)."""
    def decide(candidate: GR1Spec, left: float | None) -> Status:
        return synthesize(candidate, init=init, strategy=False, counterstrategy=False,
                          timeout=left).status
    return deletion_core(spec, decide, timeout=timeout, progress=progress)


class ExplicitEngine:
    """Explicit-state GR(1) synthesis (see module docstring)."""

    name = "explicit"

    def __init__(self, limits: GameLimits | None = None) -> None:
        self.limits = limits

    def synthesize(self, spec: GR1Spec, *, init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                   strategy: bool = True, timeout: float | None = None,
                   progress: Progress | None = None) -> Result:
        return synthesize(spec, init=init, strategy=strategy, timeout=timeout,
                          progress=progress, limits=self.limits)


ENGINE = ExplicitEngine()
