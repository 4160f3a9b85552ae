"""The explicit GR(1) solver: the nested fixpoint on an enumerated game graph.

The game comes from :func:`mcsynth.engines.game.build_game` (or a solver's
successor enumeration, :mod:`mcsynth.engines.satsucc`); :func:`solve` runs
the nested fixpoint of Piterman, Pnueli and Sa'ar in the form of Bloem,
Jobstmann, Piterman, Pnueli and Sa'ar, *Synthesis of Reactive(1) Designs*,
JCSS 78(3) 2012, eq. (3)::

    Z = nu Z. /\\_j mu Y. \\/_i nu X. (Js_j & cpre(Z)) | cpre(Y) | (!Je_i & cpre(X))

on boolean numpy arrays over the states, with the controllable predecessor
``cpre(S) = {s : every env move of s has an answer in S}``, the attractors
and their ranks computed on the game's arena
(:class:`mcsynth.engines.arena.Arena`: states with equal env-move sets
share one core).  ``Z`` is updated as ``Z & Y_j`` after each goal, as omega does, so it
decreases monotonically and each state leaves ``Z`` at exactly one
*removal event* (outer iteration, goal) -- the environment's counterstrategy
is read off those events (:mod:`mcsynth.synthesis.counter`).  Empty
sys_justice is one goal ``true``; empty env_justice one assumption ``true``.

Strategy (JCSS 2012, Sec. 5): memory is the goal ``j`` pursued (gr1c's
``mode``; :func:`advance_mode`); a Mealy node is ``(mode, state)``.  For the
last outer iteration the solver keeps, per goal ``j`` and assumption ``i``, a rank ``r`` of each
``s`` in the ``X_j^i`` of the ``mu Y`` (in the order states joined it, see
:func:`_y_fixpoint`), as int32 arrays.  At a node in mode ``j`` whose state is not a ``j``-goal, each env
move is answered by a successor of lower rank if there is one, else one
that stays in ``X_j^{r,i}`` for the least ``i`` the state belongs to (so
``i`` never increases while the rank stays, and a run stuck at one rank
stays out of ``Je_i`` forever).  When a successor satisfies the goal of its
mode, the mode advances (possibly several times on one state).  Ties are
broken first in favour of an answer whose node exists already, then by the
lower rank and the smaller output code, so the machine reuses nodes and
stays small (:mod:`mcsynth.synthesis.extract` builds that machine;
:mod:`mcsynth.strategy.minimize` then merges equivalent nodes).  This
module solves the game and checks the initial condition
(:func:`initial_check`); extraction, the counterstrategy, the core and
verification are the synthesis layer's (:mod:`mcsynth.synthesis.explicit`).

Initial states (:class:`~mcsynth.engines.base.InitSemantics`), and what
mcsynth answers on the edge cases where peers differ:

* ``ALL_ENV_EXIST_SYS_INIT``: every input valuation of env_init has an output
  valuation with env_init & sys_init in ``Z``.  A false (unsatisfiable)
  ENVINIT makes the spec *realizable, vacuously*: no run satisfies the
  assumptions, so the GR(1) implication holds on every run; the strategy has
  no initial node and ``Result.reason`` says so.  An unsatisfiable SYSINIT
  with a satisfiable ENVINIT is *unrealizable*: the environment starts
  anywhere in ENVINIT and the system has no initial output at all (the core
  then consists of sys_init clauses), as slugs and omega (``\\A \\E``) answer;
  gr1c's default answers *realizable* there, since it only counts the inputs
  that have a sys_init completion (``--init GR1C_DEFAULT``,
  :mod:`mcsynth.engines.gr1c_init`).
* ``ALL_INIT`` and ``ROBOTICS`` (slugs' robotics semantics: the world, not
  the robot, picks the start): every state of env_init & sys_init is in ``Z``.
  Taken literally, as slugs' ``--sysInitRoboticsSemantics`` does: if
  env_init & sys_init is empty there is no initial state and the spec is
  realizable *vacuously*; the reason says so.  gr1c's ``-n ALL_INIT``
  differs: it answers *unrealizable* when env_init & sys_init is empty.
  Each mode against each peer, with a spec per disagreement:
  ``encodings/specs/semantics/README.md``.
* ``ONE_SIDE_INIT`` (gr1c's definition): at most one of env_init / sys_init
  is nonempty (both nonempty is an error); a nonempty ENVINIT is quantified
  universally (every state satisfying it is initial), a nonempty SYSINIT
  existentially (the strategy picks one winning state satisfying it; an
  unsatisfiable one is unrealizable); both empty means ``ENVINIT: True``.
  The strategy is verified against the spec restricted to the state it
  picked.

Vacuity is reported, never hidden: :attr:`InitCheck.vacuous` becomes
``Result.stats['vacuous']`` and ``mcsynth explain`` prints why.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mcsynth.engines.arena import UNRANKED, Arena, Growing
from mcsynth.engines.base import InitSemantics, Progress
from mcsynth.engines.arrays import unique, unique_inverse
from mcsynth.engines.game import Game
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["Solution", "solve", "advance_mode", "initial_check", "InitCheck", "init_roots"]


@dataclass
class Solution:
    """The fixpoint: winning set, last-iteration ranks, removal events."""

    z: np.ndarray                  # (n,) bool, the system's winning states
    js: np.ndarray                 # (k, n) bool, system goals
    je: np.ndarray                 # (a, n) bool, environment assumptions
    xr: np.ndarray | None          # (k, a, n) int32, first r with s in X_j^{r,i} (last iteration)
    event: np.ndarray              # (n,) int32 removal event, UNRANKED for states in z
    event_goal: list[int]          # goal of each event
    stats: dict[str, Any] = field(default_factory=dict)


def _justice(game: Game, clauses: tuple[Clause, ...]) -> np.ndarray:
    n = game.n_states
    if not clauses:
        return np.ones((1, n), dtype=bool)
    if n > 1 << 20:
        return np.stack([game.mask(c.formula) for c in clauses])
    # the states decoded once for every goal, not once per goal (Game.mask)
    vmap = {v.name: v for v in game.variables}
    vals = game.decode(np.arange(n, dtype=np.int64))
    out = np.empty((len(clauses), n), dtype=bool)
    for i, c in enumerate(clauses):
        out[i] = np.broadcast_to(np.asarray(compile_formula(c.formula, vmap)(vals), dtype=bool),
                                 (n,))
    return out


def _y_fixpoint(ar: Arena, z: np.ndarray, start_goal: np.ndarray, je: np.ndarray,
                xr_j: np.ndarray | None, deadline: float | None, count: list[int]) -> np.ndarray:
    """``mu Y. \\/_i nu X. start_goal | cpre(Y) | (!Je_i & cpre(X))``; fills ``xr_j[i]``.

    With a single trivial assumption (``Je = true``) the ``nu X`` is empty
    and ``mu Y`` is the system's attractor of ``start_goal``, computed in
    one incremental pass; otherwise each ``nu X`` is the complement of an
    environment attractor (:meth:`Arena.stay_or_reach`).

    Each round starts the ``nu X`` from ``S = Attr(start_goal | Y)``, the
    system's attractor, instead of ``start_goal | cpre(Y)``: a round then
    gains everything the system can force without waiting, and the number
    of rounds is the number of waits a play may need (on the corpus grid
    worlds 88 attractor computations become 12), not the length of the
    longest path.  The least fixpoint is the same: the attractor of a set
    inside it stays inside it (the fixpoint contains its own ``cpre``), and
    ``nu X. L | (!Je_i & cpre(X))`` lies inside ``L``, the fixpoint, since
    that ``X`` is a post-fixpoint of ``L``'s own ``nu X``.  The attractor
    is grown, not recomputed (:class:`Growing`).

    Ranks (``xr_j[i, s]``, the least over ``i`` is the strategy's): a state
    the attractor adds gets the attractor round it joined in, for every
    ``i``; a state only some ``X_i`` adds gets, for those ``i``, one rank per
    round above the round's attractor ranks.  From a state of attractor rank
    every env move has an answer of lower rank; from the others, which lie
    outside ``Je_i``, every move has one in ``X_i``: of lower rank, or of the
    same rank and ``xr_j[i] <=`` it -- what :mod:`mcsynth.synthesis.extract`
    asks of ranks.
    """
    n = z.shape[0]
    a = je.shape[0]
    if deadline is not None and time.perf_counter() > deadline:
        raise TimeoutExpired("the GR(1) fixpoint did not finish within the timeout")
    trivial = [bool(je[i].all()) for i in range(a)]
    if a == 1 and trivial[0]:
        y, layer = ar.attractor(start_goal)
        count[0] += 1
        if xr_j is not None:
            xr_j[0] = layer
        return y
    y = np.zeros(n, dtype=bool)
    att = Growing(ar)
    while True:
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutExpired("the GR(1) fixpoint did not finish within the timeout")
        att.grow(start_goal | y)
        count[0] += 1
        s = att.iny.copy()
        stay = att.next          # the rank of this round's waiting states
        att.next += 1
        y_new = s.copy()
        for i in range(a):
            if trivial[i]:
                x = s
            else:
                x = ar.stay_or_reach(s, je[i])
                count[0] += 1
            if xr_j is not None:
                fresh = np.flatnonzero(x & (xr_j[i] == UNRANKED))
                xr_j[i][fresh] = np.where(s[fresh], att.rank[fresh], stay)
            y_new |= x
        if np.array_equal(y_new, y):
            return y
        y = y_new


def solve(game: Game, arena: Arena | None = None, *, keep_ranks: bool = True,
          deadline: float | None = None, progress: Progress | None = None) -> Solution:
    """The GR(1) fixpoint of JCSS 2012 eq. (3) over ``game`` (see module docstring).

    With ``keep_ranks`` the ranks the strategy needs (``Solution.xr``) are
    recorded during the last outer iteration, which runs on the final ``Z``.
    """
    t0 = time.perf_counter()
    ar = arena or Arena(game)
    n = game.n_states
    js = _justice(game, game.spec.sys_justice)
    je = _justice(game, game.spec.env_justice)
    k, a = js.shape[0], je.shape[0]
    z = np.ones(n, dtype=bool)
    event = np.full(n, UNRANKED, dtype=np.int32)
    event_goal: list[int] = []
    outer = 0
    count = [0]
    xr: np.ndarray | None = None
    while True:
        outer += 1
        changed = False
        # The last outer iteration changes nothing, so every goal of it runs
        # on the final Z: ranks recorded there are the strategy's, without a
        # separate pass (a changed iteration's ranks are simply discarded).
        ranks = np.full((k, a, n), UNRANKED, dtype=np.int32) if keep_ranks else None
        for j in range(k):
            start_goal = js[j] & ar.cpre(z)
            count[0] += 1
            y = _y_fixpoint(ar, z, start_goal, je, None if ranks is None else ranks[j],
                            deadline, count)
            removed = z & ~y
            if removed.any():
                event[removed] = len(event_goal)
                event_goal.append(j)
                z = z & y
                changed = True
        if progress is not None:
            progress(outer, None, "fixpoint iterations")
        if not changed:
            xr = ranks
            break
    t1 = time.perf_counter()
    stats = {
        "fixpoint_seconds": t1 - t0, "outer_iterations": outer, "cpre_calls": count[0],
        "winning_states": int(z.sum()),
        "fixpoint_states_per_second": n * count[0] / max(t1 - t0, 1e-9),
    }
    return Solution(z, js, je, xr, event, event_goal, stats)


@dataclass(frozen=True)
class InitCheck:
    """Whether the initial condition holds, and the states a strategy starts from."""

    ok: bool
    starts: np.ndarray          # state ids the strategy starts from (ok) / env's losing picks
    vacuous: bool = False
    reason: str = ""
    bad_x: int | None = None    # ALL_ENV_EXIST_SYS_INIT: an input code with no winning start


def _one_side(spec: GR1Spec) -> str:
    if spec.env_init and spec.sys_init:
        raise McsynthError("ONE_SIDE_INIT needs env_init or sys_init to be empty; both are given")
    return "sys" if spec.sys_init else "env"


def init_roots(spec: GR1Spec, init: InitSemantics) -> str:
    """Which init sections select the root states of the game for ``init``."""
    if init is InitSemantics.ONE_SIDE_INIT:
        side = _one_side(spec)
        return side if (spec.sys_init or spec.env_init) else "all"
    return "both"


def advance_mode(sol: Solution, mode: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """The goal pursued after visiting ``ids`` in ``mode``: skip goals met there (at most k)."""
    k, n = sol.js.shape
    flat = sol.js.reshape(-1)
    m = np.array(mode, dtype=np.int64, copy=True)
    ids = np.asarray(ids, dtype=np.int64)
    act = np.flatnonzero(flat[m * n + ids])
    for _ in range(k):
        if act.size == 0:
            break
        m[act] = (m[act] + 1) % k
        act = act[flat[m[act] * n + ids[act]]]
    return m


def _rank_of(sol: Solution, mode: np.ndarray, ids: np.ndarray) -> np.ndarray:
    if sol.xr is None:
        return np.zeros(ids.shape[0], dtype=np.int64)
    return sol.xr[mode, :, ids].min(axis=1).astype(np.int64)


def _member(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether each element of ``a`` occurs in ``b``, by a sorted search (np.isin sorts
    with a plain np.unique, which makes numpy import its masked arrays, ~20 ms)."""
    s = np.sort(np.asarray(b).reshape(-1))
    if not s.size:
        return np.zeros(np.shape(a), dtype=bool)
    i = np.minimum(np.searchsorted(s, a), s.shape[0] - 1)
    return s[i] == a


def initial_check(game: Game, sol: Solution, init: InitSemantics) -> InitCheck:
    """Realizability of the initial condition under ``init`` (see module docstring)."""
    spec = game.spec
    z = sol.z
    roots = game.roots
    if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        ex = game.env_init_x
        if ex.size == 0:
            return InitCheck(True, roots[:0], True,
                             "vacuous: env_init is unsatisfiable, so no run satisfies the "
                             "assumptions and the GR(1) implication holds on every run")
        rx = game.root_x()
        win = roots[z[roots]]
        wx = rx[z[roots]]
        covered = _member(ex, wx)
        if not covered.all():
            bx = int(ex[~covered][0])
            has = _member(ex[~covered][:1], rx)
            why = ("for some initial input valuation no output valuation satisfies sys_init"
                   if not has[0] else
                   "for some initial input valuation every initial output valuation is losing")
            return InitCheck(False, roots[rx == bx], False, why, bx)
        # one start per input valuation: the winning root of least rank, then least code
        modes = advance_mode(sol, np.zeros(win.shape[0], dtype=np.int64), win)
        rank = _rank_of(sol, modes, win)
        order = np.lexsort((game.codes[win], rank, wx))
        w_sorted, x_sorted = win[order], wx[order]
        first = unique_inverse(x_sorted)[2]
        return InitCheck(True, w_sorted[first])
    if init is InitSemantics.ONE_SIDE_INIT and _one_side(spec) == "sys" and spec.sys_init:
        if roots.size == 0:
            return InitCheck(False, roots, False, "sys_init is unsatisfiable")
        win = roots[z[roots]]
        if win.size == 0:
            return InitCheck(False, roots, False, "no state satisfying sys_init is winning")
        modes = advance_mode(sol, np.zeros(win.shape[0], dtype=np.int64), win)
        best = int(np.lexsort((game.codes[win], _rank_of(sol, modes, win)))[0])
        return InitCheck(True, win[best:best + 1])
    if roots.size == 0:
        what = ("env_init & sys_init" if init is not InitSemantics.ONE_SIDE_INIT else "env_init")
        return InitCheck(True, roots, True,
                         f"vacuous: {what} is unsatisfiable, so there is no initial state and "
                         f"every strategy satisfies the spec")
    bad = roots[~z[roots]]
    if bad.size:
        return InitCheck(False, bad[:1], False, "some initial state is losing for the system")
    return InitCheck(True, roots)
