"""The arena of an explicit game: predecessor operators and attractors over its states.

:class:`Arena` holds the index arrays the GR(1) fixpoint
(:mod:`mcsynth.engines.explicit`) runs on: the controllable predecessor
``cpre(S) = {s : every env move of s has an answer in S}`` by segment
reductions (``logical_or.reduceat`` over each move's answers, then
``logical_and.reduceat`` over each state's moves), its dual ``epre``, the
system's attractor ``mu Y. target | cpre(Y)`` with the round each state
joins (:meth:`Arena.attractor`, grown incrementally by :class:`Growing`),
and ``nu X`` of staying outside an assumption or reaching a target
(:meth:`Arena.stay_or_reach`).  A state without env moves is winning for
the system (the environment cannot keep its safety assumption); an env
move without answers is a dead end the system loses.

The operators run on a compressed arena: states with equal env-move sets
share one *core* (see :class:`Arena`); state-level results are identical
to those of the uncompressed operators.  The counterstrategy
(:mod:`mcsynth.synthesis.counter`) reads the full-game views.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mcsynth.engines.arrays import expand
from mcsynth.engines.game import Game

__all__ = ["Arena", "Growing", "UNRANKED", "DENSE_EDGES", "LIST_EDGES", "COMPRESS_EDGES"]

# the rank of a state that has not joined (int32, so rank arrays stay small)
UNRANKED = np.int32(np.iinfo(np.int32).max)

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
        One call of :class:`Growing`, which keeps the counters for targets
        that grow.
        """
        grown = Growing(self)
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
    # system's attractor has the same two modes, in Growing)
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


class Growing:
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
        self.rank = np.full(ar.n, UNRANKED, dtype=np.int32)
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
