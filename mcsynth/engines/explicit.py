"""The explicit GR(1) solver: the nested fixpoint on an enumerated game graph.

The game comes from :func:`mcsynth.engines.game.build_game` (or a solver's
successor enumeration, :mod:`mcsynth.engines.satsucc`); :func:`solve` runs
the nested fixpoint of Piterman, Pnueli and Sa'ar
in the form of Bloem, Jobstmann, Piterman, Pnueli and Sa'ar, *Synthesis of
Reactive(1) Designs*, JCSS 78(3) 2012, eq. (3)::

    Z = nu Z. /\\_j mu Y. \\/_i nu X. (Js_j & cpre(Z)) | cpre(Y) | (!Je_i & cpre(X))

on boolean numpy arrays over the states, with the controllable predecessor
``cpre(S) = {s : every env move of s has an answer in S}`` computed by
segment reductions (``logical_or.reduceat`` over each move's answers, then
``logical_and.reduceat`` over each state's moves).  A state without env
moves is winning for the system (the environment cannot keep its safety
assumption); an env move without answers is a dead end the system loses.
The operators run on a compressed arena (:class:`Arena`: states with equal
env-move sets share one core).
``Z`` is updated as ``Z & Y_j`` after each goal, as omega does, so it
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

from mcsynth.engines.base import InitSemantics, Progress
from mcsynth.engines.arrays import expand, unique, unique_inverse
from mcsynth.engines.game import Game
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["Arena", "Solution", "solve", "advance_mode", "initial_check", "InitCheck",
           "init_roots"]

_INF = np.int32(np.iinfo(np.int32).max)

# arenas with at most this many (compressed) edges run the fixpoints' inner
# loops layer-synchronously (see Arena._stay_or_reach_dense)
DENSE_EDGES = 8192
# ... and arenas of at most this many edges grow the system's attractor on Python lists
LIST_EDGES = 512
# arenas of at most this many edges are not compressed into cores (Arena)
COMPRESS_EDGES = 4096


_MIX = np.uint64(0x9E3779B97F4A7C15)


def _mix(h: np.ndarray) -> np.ndarray:
    """A nonlinear 64-bit mixer (xor-shift-multiply), so sums of mixed values hash sets."""
    h = h ^ (h >> np.uint64(31))
    h = h * _MIX
    return h ^ (h >> np.uint64(29))


def _weights(n: int) -> np.ndarray:
    """``n`` pseudo-random 64-bit weights, the same on every call: splitmix64 of ``0..n-1``.

    (Vigna's SplitMix64 finalizer; numpy.random would do, but importing it costs
    more than a small solve.)
    """
    with np.errstate(over="ignore"):
        z = (np.arange(1, n + 1, dtype=np.uint64) + np.uint64(0x6D63)) * _MIX
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def _segments(op: np.ufunc, values: np.ndarray, starts: np.ndarray, has: np.ndarray,
              empty: Any) -> np.ndarray:
    """``op`` reduced over each segment of ``values``; ``has`` marks the nonempty
    segments, ``starts`` their first indices, and empty segments get ``empty``."""
    out = np.full(has.shape[0], empty, dtype=values.dtype)
    if starts.size:
        out[has] = op.reduceat(values, starts)
    return out


class Arena:
    """Index arrays for the predecessor operators over a :class:`Game`.

    The operators of the fixpoint run on a *compressed* arena: states whose
    sets of env moves are equal (each move a set of answer states) have
    equal predecessors' views, so they share one *core* and its moves are
    stored once.  An env input the safety clauses read only primed (the
    robot's sensors, which the environment picks afresh every step) makes
    many states differ in nothing but that input; the robust robot
    contract's arena shrinks 16-fold in moves and edges.  Cores are found by
    a 64-bit set hash of the move lists (random weights per answer state,
    then mixed per move) and the move counts, checked against the states'
    edge counts; where fewer than half the edges would go, or the game has
    at most :data:`COMPRESS_EDGES` edges, the game's own arrays are used.  The state-level results are identical to the
    uncompressed operators'.

    The full-game views (``move_any``, ``move_all``, ``move_has``, ...) stay
    for the counterstrategy, which picks concrete env moves.
    """

    def __init__(self, game: Game, *, compress_above: int | None = None) -> None:
        """``compress_above``: the fewest edges compressed (default :data:`COMPRESS_EDGES`)."""
        self.game = game
        self._compress_above = COMPRESS_EDGES if compress_above is None else compress_above
        self.n, self.m = game.n_states, game.n_moves
        self.ans_to = game.ans_to
        na = np.diff(game.ans_ptr)
        self.move_has = na > 0
        self.move_starts = game.ans_ptr[:-1][self.move_has]
        nm = np.diff(game.mv_ptr)
        self.state_has = nm > 0
        self.state_starts = game.mv_ptr[:-1][self.state_has]
        self._compress(na, nm)

    # -- compression into cores
    def _compress(self, na: np.ndarray, nm: np.ndarray) -> None:
        g = self.game
        n, m = self.n, self.m
        if g.ans_to.shape[0] <= self._compress_above:
            # hashing and sorting the cores costs more than it could save
            self._identity(na, nm)
            return
        w = _weights(n)
        # set hashes: wrapping sums of random weights, per move then per state
        hm = _segments(np.add, w[g.ans_to], self.move_starts, self.move_has, np.uint64(0x51ED))
        key = _segments(np.add, _mix(hm), self.state_starts, self.state_has, np.uint64(0))
        cs = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(na, out=cs[1:])
        edges = cs[g.mv_ptr[1:]] - cs[g.mv_ptr[:-1]]          # per state
        order = np.lexsort((key, nm))
        ks, knm = key[order], nm[order]
        brk = np.ones(n, dtype=bool)
        if n > 1:
            brk[1:] = (ks[1:] != ks[:-1]) | (knm[1:] != knm[:-1])
        core_of = np.empty(n, dtype=np.int64)
        core_of[order] = np.cumsum(brk) - 1
        rep = order[brk]
        # compress only where it pays: fewer than half the edges left, and
        # no sign of a hash collision (states of a core with unequal edges)
        if (int(edges[rep].sum()) * 2 > int(g.ans_to.shape[0])
                or not np.array_equal(edges, edges[rep][core_of])):
            self._identity(na, nm)
            return
        k = rep.shape[0]
        self.k = k
        self.core_of = core_of
        sizes = np.bincount(core_of, minlength=k)
        self.cstate_ptr = np.zeros(k + 1, dtype=np.int64)
        np.cumsum(sizes, out=self.cstate_ptr[1:])
        self.cstate_idx = np.argsort(core_of, kind="stable")
        cnm = nm[rep]
        self.cnm = cnm
        self.cmv = expand(g.mv_ptr[rep], cnm)                 # global move ids
        self.cmv_core = np.repeat(np.arange(k, dtype=np.int64), cnm)
        self.cmv_ptr = np.zeros(k + 1, dtype=np.int64)
        np.cumsum(cnm, out=self.cmv_ptr[1:])
        self.cna = na[self.cmv]
        self.ce_to = g.ans_to[expand(g.ans_ptr[self.cmv], self.cna)]
        self.ce_ptr = np.zeros(self.cmv.shape[0] + 1, dtype=np.int64)
        np.cumsum(self.cna, out=self.ce_ptr[1:])
        self._finish()

    def _identity(self, na: np.ndarray, nm: np.ndarray) -> None:
        """Every state its own core: the game's own arrays, no copies."""
        g = self.game
        self.k = self.n
        self.core_of = np.arange(self.n, dtype=np.int64)
        self.cstate_ptr = np.arange(self.n + 1, dtype=np.int64)
        self.cstate_idx = self.core_of
        self.cnm = nm
        self.cmv = np.arange(self.m, dtype=np.int64)
        self.cmv_core = g.move_src()
        self.cmv_ptr = np.asarray(g.mv_ptr, dtype=np.int64)
        self.cna = na
        self.ce_to = g.ans_to
        self.ce_ptr = np.asarray(g.ans_ptr, dtype=np.int64)
        self._finish()

    def _finish(self) -> None:
        self.cmove_has = self.cna > 0
        self.cmove_starts = self.ce_ptr[:-1][self.cmove_has]
        self.core_has = self.cnm > 0
        self.core_starts = self.cmv_ptr[:-1][self.core_has]
        ce_move = np.repeat(np.arange(self.cmv.shape[0], dtype=np.int64), self.cna)
        self.ce_move = ce_move                  # the compressed move of each edge
        # any order within one target's bucket will do: no stable sort
        tgt = self.ce_to.astype(np.int32) if self.n < (1 << 31) else self.ce_to
        self.rev_move = ce_move[np.argsort(tgt)]
        self.rev_ptr = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(self.ce_to, minlength=self.n), out=self.rev_ptr[1:])
        self.stats = {"arena_cores": int(self.k), "arena_edges": int(self.ce_to.shape[0])}
        self.dense = self.ce_to.shape[0] <= DENSE_EDGES
        # cores with an env move the system cannot answer, and their states
        self._dead_core = np.zeros(self.k, dtype=bool)
        self._dead_core[self.cmv_core[self.cna == 0]] = True
        self._dead_state = self._dead_core[self.core_of]
        self._plain_moves = bool(self.cmove_has.all()) and self.cmove_starts.size > 0
        self._plain_cores = bool(self.core_has.all()) and self.core_starts.size > 0
        self._own_cores = self.k == self.n and bool(
            np.array_equal(self.core_of, np.arange(self.n, dtype=self.core_of.dtype)))

    @staticmethod
    def _dedupe(a: np.ndarray, scratch: np.ndarray) -> np.ndarray:
        """The distinct values of ``a`` (ids below ``len(scratch)``), without sorting."""
        if a.size < 2:
            return a
        idx = np.arange(a.shape[0], dtype=scratch.dtype)
        scratch[a] = idx
        return a[scratch[a] == idx]

    def _in_moves(self, states: np.ndarray) -> np.ndarray:
        """Compressed moves with an answer in ``states`` (once per such edge)."""
        return self.rev_move[expand(self.rev_ptr[states],
                                    self.rev_ptr[states + 1] - self.rev_ptr[states])]

    def _states_of(self, cores: np.ndarray) -> np.ndarray:
        return self.cstate_idx[expand(self.cstate_ptr[cores],
                                      self.cstate_ptr[cores + 1] - self.cstate_ptr[cores])]

    @staticmethod
    def _decrement(cnt: np.ndarray, idx: np.ndarray) -> None:
        if idx.size * 8 < cnt.shape[0]:
            np.subtract.at(cnt, idx, 1)
        else:
            cnt -= np.bincount(idx, minlength=cnt.shape[0]).astype(cnt.dtype)

    def attractor(self, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``mu Y. target | cpre(Y)`` and the round each state joins (0 = target).

        Incremental, in time linear in the (compressed) edges: a move turns
        good when one answer joins, a core when all its moves are good, and
        then every state of the core joins.  States without env moves join
        in round 0, as ``cpre`` of the empty set.  A small arena
        (:data:`DENSE_EDGES`) iterates ``cpre`` over whole arrays instead.
        One call of :class:`_Growing`, which keeps the counters for targets
        that grow.
        """
        grown = _Growing(self)
        grown.grow(target)
        return grown.iny, grown.rank

    def stay_or_reach(self, start: np.ndarray, je: np.ndarray) -> np.ndarray:
        """``nu X. start | (!je & cpre(X))``, as the complement of the environment's
        attractor ``mu W. !start & (je | epre(W))`` (linear in the compressed edges;
        a small arena iterates ``epre`` over whole arrays instead)."""
        if self.dense:
            return self._stay_or_reach_dense(start, je)
        cnt = self.cna.copy()               # answers of each move not yet in W
        forcing = self._dead_core.copy()
        out = ~start
        inw = out & (je | self._dead_state)
        s_k = np.empty(self.k, dtype=np.int64)
        m = cnt.shape[0]
        # A large layer (the first, often half the arena, or any over 1/8 of
        # the states) is handled as masks over all edges, moves and states:
        # a few passes over whole arrays beat gathering its reverse edges
        # state by state and deduplicating cores (take of flatnonzero, since a
        # boolean index with half the mask set is some 4x slower).
        layer: np.ndarray | None = inw           # the last layer as a mask, or None
        frontier = np.zeros(0, dtype=np.int64)   # ... as indices
        while True:
            if layer is not None:
                hit = np.bincount(self.ce_move.take(np.flatnonzero(layer[self.ce_to])),
                                  minlength=m)
                cnt -= hit
                cores = np.zeros(self.k, dtype=bool)
                cores[self.cmv_core.take(np.flatnonzero((cnt == 0) & (hit > 0)))] = True
                cores &= ~forcing
                forcing |= cores
                new_mask = cores[self.core_of]
                new_mask &= ~inw
                new_mask &= out
                new = np.flatnonzero(new_mask)
            else:
                u = self._in_moves(frontier)
                self._decrement(cnt, u)
                c = self.cmv_core[u[cnt[u] == 0]]
                c = self._dedupe(c[~forcing[c]], s_k)
                forcing[c] = True
                st = self._states_of(c)
                new = st[~inw[st] & out[st]]
                new_mask = None
            if not new.size:
                return ~inw
            inw[new] = True
            if new.size * 8 > self.n:
                if new_mask is None:
                    new_mask = np.zeros(self.n, dtype=bool)
                    new_mask[new] = True
                layer = new_mask
            else:
                layer, frontier = None, new

    # -- the environment attractor, layer-synchronous, for small arenas (the
    # system's attractor has the same two modes, in _Growing)
    #
    # Each round of the incremental version above costs some twenty numpy
    # calls on arrays of a few elements, whatever the arena's size; on a
    # game of a few hundred states, one round of cpre/epre over the whole
    # arena (five calls) is cheaper, although it looks at every edge each
    # round: the corpus grid worlds solve about twice as fast.

    def _stay_or_reach_dense(self, start: np.ndarray, je: np.ndarray) -> np.ndarray:
        out = ~start
        inw = out & je
        while True:
            new = out & (je | self.epre(inw))
            if np.array_equal(new, inw):
                return ~inw
            inw = new

    def move_any(self, z: np.ndarray) -> np.ndarray:
        """Per env move: some answer lies in ``z``."""
        return _segments(np.logical_or, z[self.ans_to], self.move_starts, self.move_has, False)

    def move_all(self, z: np.ndarray) -> np.ndarray:
        """Per env move: every answer lies in ``z`` (true for a system dead end)."""
        return _segments(np.logical_and, z[self.ans_to], self.move_starts, self.move_has, True)

    def cpre(self, z: np.ndarray) -> np.ndarray:
        """``forall x' exists y'``: the system can force the next state into ``z``."""
        return self._pre(z, np.logical_or, np.logical_and, False, True)

    def epre(self, z: np.ndarray) -> np.ndarray:
        """``exists x' forall y'``: the environment can force the next state into ``z``."""
        return self._pre(z, np.logical_and, np.logical_or, True, False)

    def _pre(self, z: np.ndarray, over_answers: np.ufunc, over_moves: np.ufunc,
             no_answer: bool, no_move: bool) -> np.ndarray:
        # the fixpoints call this hundreds of times on small games: where no
        # segment is empty and every state is its own core, skip the masks
        vals = z[self.ce_to]
        if self._plain_moves:
            per_move = over_answers.reduceat(vals, self.cmove_starts)
        else:
            per_move = _segments(over_answers, vals, self.cmove_starts, self.cmove_has,
                                 no_answer)
        if self._plain_cores:
            per_core = over_moves.reduceat(per_move, self.core_starts)
        else:
            per_core = _segments(over_moves, per_move, self.core_starts, self.core_has, no_move)
        return per_core if self._own_cores else per_core[self.core_of]


@dataclass
class Solution:
    """The fixpoint: winning set, last-iteration ranks, removal events."""

    z: np.ndarray                  # (n,) bool, the system's winning states
    js: np.ndarray                 # (k, n) bool, system goals
    je: np.ndarray                 # (a, n) bool, environment assumptions
    xr: np.ndarray | None          # (k, a, n) int32, first r with s in X_j^{r,i} (last iteration)
    event: np.ndarray              # (n,) int32 removal event, _INF for states in z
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


class _Growing:
    """``mu V. T | cpre(V)`` for a target ``T`` that only grows, kept between calls.

    The incremental attractor (layer-synchronous on a dense arena) behind
    :meth:`Arena.attractor`, whose counters survive from one target to the next, so
    that a whole sequence of growing targets costs one pass over the edges.
    ``rank`` numbers the rounds in which states joined, counted across calls
    (states without env moves join in the first); ``next`` is the next free
    rank, which :func:`_y_fixpoint` also hands out.
    """

    def __init__(self, ar: Arena, *, lists: bool | None = None) -> None:
        """``lists``: grow with Python lists (default: on arenas of at most
        :data:`LIST_EDGES` edges), else with numpy as the arena's mode says."""
        self.ar = ar
        self.iny = np.zeros(ar.n, dtype=bool)
        self.rank = np.full(ar.n, _INF, dtype=np.int32)
        self.next = 0
        self._first = True
        self._lists = ar.ce_to.shape[0] <= LIST_EDGES if lists is None else lists
        if self._lists:
            # the incremental attractor on Python lists: on a few dozen edges a
            # numpy call costs more than the Python work it would replace
            self._l_rev_ptr = ar.rev_ptr.tolist()
            self._l_rev_move = ar.rev_move.tolist()
            self._l_core = ar.cmv_core.tolist()
            self._l_remaining = ar.cnm.tolist()
            self._l_good = [False] * ar.cmv.shape[0]
            self._l_cptr = ar.cstate_ptr.tolist()
            self._l_cidx = ar.cstate_idx.tolist()
            self._l_in = [False] * ar.n
        elif not ar.dense:
            self._remaining = ar.cnm.copy()          # moves of each core not yet good
            self._good = np.zeros(ar.cmv.shape[0], dtype=bool)
            self._s_m = np.empty(ar.cmv.shape[0], dtype=np.int64)
            self._s_k = np.empty(ar.k, dtype=np.int64)

    def _join(self, idx: np.ndarray) -> None:
        self.iny[idx] = True
        self.rank[idx] = self.next
        self.next += 1

    def grow(self, target: np.ndarray) -> None:
        ar = self.ar
        add = target & ~self.iny
        if self._first:
            add |= ~ar.state_has
            self._first = False
        frontier = np.flatnonzero(add)
        if not frontier.size:
            return
        self._join(frontier)
        if self._lists:
            self._grow_lists(frontier.tolist())
            return
        if ar.dense:
            while True:
                new = np.flatnonzero(ar.cpre(self.iny) & ~self.iny)
                if not new.size:
                    return
                self._join(new)
        good, remaining = self._good, self._remaining
        while frontier.size:
            mv = ar._in_moves(frontier)
            mv = ar._dedupe(mv[~good[mv]], self._s_m)
            good[mv] = True
            c = ar.cmv_core[mv]
            ar._decrement(remaining, c)
            done = ar._dedupe(c[remaining[c] == 0], self._s_k)
            st = ar._states_of(done)
            frontier = st[~self.iny[st]]
            if frontier.size:
                self._join(frontier)

    def _grow_lists(self, frontier: list[int]) -> None:
        """:meth:`grow` after its first round, on lists (the same rounds as with numpy)."""
        rev_ptr, rev_move, core = self._l_rev_ptr, self._l_rev_move, self._l_core
        remaining, good, cptr, cidx, iny = (self._l_remaining, self._l_good, self._l_cptr,
                                            self._l_cidx, self._l_in)
        for s in frontier:
            iny[s] = True
        while frontier:
            nxt: list[int] = []
            for s in frontier:
                for e in range(rev_ptr[s], rev_ptr[s + 1]):
                    mv = rev_move[e]
                    if good[mv]:
                        continue
                    good[mv] = True
                    c = core[mv]
                    remaining[c] -= 1
                    if remaining[c] == 0:
                        for t in cidx[cptr[c]:cptr[c + 1]]:
                            if not iny[t]:
                                iny[t] = True
                                nxt.append(t)
            if nxt:
                self._join(np.asarray(nxt, dtype=np.int64))
            frontier = nxt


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
    is grown, not recomputed (:class:`_Growing`).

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
    att = _Growing(ar)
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
                fresh = np.flatnonzero(x & (xr_j[i] == _INF))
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
    event = np.full(n, _INF, dtype=np.int32)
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
        ranks = np.full((k, a, n), _INF, dtype=np.int32) if keep_ranks else None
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
