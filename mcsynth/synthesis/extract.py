"""Strategy extraction from a solved GR(1) game: the memory-``mode`` Mealy machine.

Implements the strategy construction of Bloem, Jobstmann, Piterman, Pnueli
and Sa'ar, *Synthesis of Reactive(1) Designs*, JCSS 78(3) 2012, Sec. 5, over
the ranks the explicit fixpoint keeps (:class:`mcsynth.engines.explicit.Solution`):
a node is ``(mode, state)`` where ``mode`` is the system goal pursued.  At a
node whose state is not a goal of its mode, an env move may be answered by
a successor of lower rank, or -- if the state is outside ``Je_i`` -- by one
that stays in ``X_j^{r,i}``, ``i`` the least assumption the state belongs
to at its rank (the *allowed* answers; from inside ``Je_i`` the state is in
``X_j^{r,i}`` only because it can force the rank down, so it must).  When a
successor satisfies the goal of its mode, the mode advances (possibly
several times on one state).  Any choice of allowed answers is winning: the
rank never rises within a mode, and a run stuck at one rank eventually
keeps one ``i`` and stays outside ``Je_i``.  So the choice is free to make
the machine small (peers' strategies are known to be bloated), and
:func:`candidate_strategies` makes it in several ways:

1. *greedy*: breadth-first from the initial nodes in batches, each env move
   takes an allowed answer whose node exists already if there is one --
   before preferring a lower rank, which would open new nodes -- then the
   lower rank, then the smaller output code;
2. *popular greedy*: the same, but among new nodes the one most moves of
   the batch could share wins (each move spreads one vote over its allowed
   answers);
3. *shrink* (over the nodes of machine 1, then of machine 2): each round
   every env move of a live node picks, among its allowed answers whose
   node is live, the one with the most votes of live moves, and the live
   set becomes what the initial nodes reach under those picks.  Live sets
   only shrink, so the rounds stop; nodes few moves can use starve out.

:func:`extract_strategy` returns the candidate that is smallest after
:mod:`mcsynth.strategy.minimize`, with its nodes of equal valuation merged
where liveness allows (:func:`mcsynth.strategy.minimize.merge_equal_labels`).
Candidates 2 and 3 only run for machines of at most :data:`VARIANT_NODES`
nodes, where they cost milliseconds; a larger machine gets one more greedy
pass (popular, preferring a rank drop to a known node) if its nodes have at
most :data:`LARGE_WORK` answers, and the fewer nodes win.

Kept apart from the solver (it is the synthesis layer's, over any engine that
solves an enumerated game) so extraction heuristics can change without
touching the fixpoint; every machine it returns is verified by the caller
(:func:`mcsynth.synthesis.explicit.solve_game`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from mcsynth.engines.explicit import Solution, advance_mode
from mcsynth.engines.arrays import expand, unique, unique_inverse
from mcsynth.engines.game import Game
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.strategy.mealy import Mealy, by_input

__all__ = ["extract_strategy", "candidate_strategies", "VARIANT_NODES",
           "LARGE_WORK", "MERGE_CHECKS"]

_INF = np.int32(np.iinfo(np.int32).max)

# the extra extractions (popular greedy, shrink rounds) run when the first
# greedy machine has at most this many nodes: there they cost a few ms, and
# larger machines are not worth several times the extraction time
VARIANT_NODES = 2048
# past VARIANT_NODES, one more greedy pass runs when the first machine's
# nodes have at most this many answers in all (jit_2trolls: 1.3 M, about
# 0.2 s a pass; gen_lift8: 23 M)
LARGE_WORK = 1 << 21
# liveness checks spent merging nodes of equal valuation (about 2 ms each)
MERGE_CHECKS = 128
# (mode, state) key spaces up to this size use dense id maps
_DENSE_KEYS = 1 << 26


@dataclass(frozen=True)
class _Ranks:
    """What the choice of answers reads from the solution, flattened over (mode, state)."""

    sol: Solution
    rank: np.ndarray    # (k * n,) int64: least r with s in Y_j^{r+1}
    inner: np.ndarray   # (k * n,) int64: least i at that rank
    stay_ok: np.ndarray  # (k * n,) bool: not a goal of j and outside Je_inner
    goal: np.ndarray    # (k * n,) bool: s is a goal of j
    ycode: np.ndarray   # (n,) int64 output code of each state
    n: int
    a: int


def _ranks(game: Game, sol: Solution) -> _Ranks:
    assert sol.xr is not None
    n = game.n_states
    k, a = sol.js.shape[0], sol.je.shape[0]
    ysize = game.ysize
    ycode = game.codes % ysize if ysize > 1 else np.zeros(n, dtype=np.int64)
    inner = sol.xr.argmin(axis=1).astype(np.int64)
    # Je_i of the inner i of each (mode, state)
    je_inner = sol.je[inner, np.arange(n, dtype=np.int64)[None, :]]
    goal = sol.js.reshape(-1)
    return _Ranks(sol, sol.xr.min(axis=1).astype(np.int64).reshape(-1), inner.reshape(-1),
                  ~je_inner.reshape(-1) & ~goal, goal, ycode, n, a)


@dataclass(frozen=True)
class _Answers:
    """The answers of every env move of a batch of nodes, flattened."""

    mc: np.ndarray      # (b,) env moves of each node
    erow: np.ndarray    # (e,) move of each answer (index into the batch's moves)
    t: np.ndarray       # (e,) successor state
    ok: np.ndarray      # (e,) the answer is allowed (module docstring)
    drop: np.ndarray    # (e,) allowed by a goal here or a lower rank (not by staying)
    r_t: np.ndarray     # (e,) rank of the successor in the node's mode
    key: np.ndarray     # (e,) node key ``mode * n + state`` of the successor


def _answers(game: Game, rk: _Ranks, keys: np.ndarray) -> _Answers:
    """Every answer of every env move of the nodes ``keys``, and whether it is allowed.

    Allowed: any winning answer at a goal of the mode, else one of lower
    rank, else -- from outside ``Je_i`` -- one that stays in ``X_j^{r,i}``
    (``i`` the least at the rank; a state of ``X_j^{r,i}`` inside ``Je_i``
    is there because it can force the rank down, so it must).
    """
    sol = rk.sol
    assert sol.xr is not None
    n = rk.n
    ms, ss = keys // n, keys % n
    mstart = game.mv_ptr[ss]
    mc = game.mv_ptr[ss + 1] - mstart
    mv = expand(mstart, mc)
    astart = game.ans_ptr[mv]
    ac = game.ans_ptr[mv + 1] - astart
    erow = np.repeat(np.arange(mv.shape[0], dtype=np.int64), ac)
    t = game.ans_to[expand(astart, ac)]
    node_ac = game.ans_ptr[game.mv_ptr[ss + 1]] - game.ans_ptr[mstart]
    base = np.repeat(ms * n, node_ac)
    here = np.repeat(keys, node_ac)
    r_here = rk.rank[here]
    r_t = rk.rank[base + t]
    ok = rk.goal[here] | (r_t < r_here)
    drop = ok & sol.z[t]
    st = np.repeat(rk.stay_ok[keys], node_ac)
    if st.any():
        w = np.flatnonzero(st & ~ok & (r_t == r_here))
        xi = ((base[w] // n) * rk.a + rk.inner[here[w]]) * n + t[w]
        ok[w] = sol.xr.reshape(-1)[xi] <= r_here[w]
    ok &= sol.z[t]
    return _Answers(mc, erow, t, ok, drop, r_t, advance_mode(sol, base // n, t) * n + t)


@dataclass(frozen=True)
class _Machine:
    """A machine over (mode, state) nodes: keys ``mode * n + state``, CSR successors."""

    keys: np.ndarray     # (nodes,) key of each node
    initial: np.ndarray  # node ids
    ptr: np.ndarray      # (nodes + 1,) one successor per env move of the node's state
    to: np.ndarray


def _first_per_group(group: np.ndarray, order: np.ndarray) -> np.ndarray:
    """Row of ``order`` that comes first in each run of equal ``group[order]``."""
    g = group[order]
    if g.size == 0:
        return order
    return order[np.flatnonzero(np.r_[True, g[1:] != g[:-1]])]


def _best_per_move(erow: np.ndarray, cols: list[np.ndarray]) -> np.ndarray:
    """For each run of equal ``erow`` (sorted), its first row least in ``cols`` (last key first).

    ``_first_per_group(erow, np.lexsort(cols + [erow]))``; when the keys are
    non-negative integers whose widths add up to at most 62 bits they are
    packed into one code and each run's least is found by a segmented
    minimum instead of a sort.
    """
    widths: list[int] = []
    for c in cols:
        if c.dtype == bool:
            widths.append(1)
        elif c.dtype.kind in "iu" and c.size and int(c.min()) >= 0:
            widths.append(int(c.max()).bit_length())
        elif c.dtype.kind in "iu" and not c.size:
            widths.append(0)
        else:
            widths = []
            break
    if not widths or sum(widths) > 62 or erow.size == 0 or bool((erow[1:] < erow[:-1]).any()):
        return _first_per_group(erow, np.lexsort(tuple(cols) + (erow,)))
    code = np.zeros(erow.shape[0], dtype=np.int64)
    shift = 0
    for c, w in zip(cols, widths):
        if w:
            code |= c.astype(np.int64) << shift
        shift += w
    starts = np.flatnonzero(np.r_[True, erow[1:] != erow[:-1]])
    least = np.minimum.reduceat(code, starts)
    seg = np.cumsum(np.r_[False, erow[1:] != erow[:-1]])
    hit = np.flatnonzero(code == least[seg])
    # the first least row of each run (hits come in row order)
    return hit[np.r_[True, seg[hit][1:] != seg[hit][:-1]]]


def _greedy(game: Game, rk: _Ranks, init_keys: np.ndarray, deadline: float | None, *,
            popular: bool = False, drop_first: bool = False,
            batch: int = 1 << 18) -> _Machine:
    """Breadth-first extraction preferring answers whose node exists (module docstring, 1, 2).

    Nodes of one batch do not see each other's new nodes; with ``popular``
    the moves of a batch tend to share them anyway.
    """
    n = rk.n
    k = rk.sol.js.shape[0]
    node_key: list[np.ndarray] = []
    succ_parts: list[np.ndarray] = []
    cnt_parts: list[np.ndarray] = []
    dense = k * n <= _DENSE_KEYS
    ids_dense = np.full(k * n, -1, dtype=np.int64) if dense else None
    known: dict[int, int] = {}
    total = 0

    def add(keys: np.ndarray) -> np.ndarray:
        nonlocal total
        if ids_dense is not None:
            uniq, inv, _ = unique_inverse(keys)
            uid = ids_dense[uniq]
            new = uid < 0
            cnt = int(new.sum())
            if cnt:
                uid[new] = np.arange(total, total + cnt)
                ids_dense[uniq[new]] = uid[new]
                node_key.append(uniq[new])
                total += cnt
            return uid[inv]
        out = np.empty(keys.shape[0], dtype=np.int64)
        for idx, kk in enumerate(keys.tolist()):
            got = known.get(kk)
            if got is None:
                got = known[kk] = total
                node_key.append(np.array([kk], dtype=np.int64))
                total += 1
            out[idx] = got
        return out

    initial = add(init_keys)
    done = 0
    keys_all = np.zeros(0, dtype=np.int64)
    while done < total:
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutExpired("strategy extraction did not finish within the timeout")
        if keys_all.shape[0] < total:
            keys_all = np.concatenate(node_key)
            node_key[:] = [keys_all]
        b = min(total - done, batch)
        ans = _answers(game, rk, keys_all[done:done + b])
        moves = int(ans.mc.sum())
        t, erow, cand = ans.t, ans.erow, ans.key
        # an answer whose node exists already first (a smaller machine), then
        # (popular) the new node most moves could share, then the lower rank,
        # then the smaller output code
        if ids_dense is not None:
            fresh = ids_dense[cand] < 0
        else:
            fresh = np.zeros(t.shape[0], dtype=bool)
        cols: list[np.ndarray] = [rk.ycode[t], ans.r_t]
        if popular:
            deg = np.bincount(erow[ans.ok], minlength=moves).astype(np.float64)
            inv = unique_inverse(cand)[1]
            vote = np.where(ans.ok, 1.0 / np.maximum(deg[erow], 1.0), 0.0)
            cols.append(-np.bincount(inv, weights=vote)[inv])
        cols.append(fresh)
        if drop_first:
            cols.append(~ans.drop)
        cols.append(~ans.ok)
        rows = _best_per_move(erow, cols)
        if rows.shape[0] != moves or not ans.ok[rows].all():
            raise McsynthError("internal error: the explicit strategy has no answer for an "
                               "environment move from a winning state")
        succ_parts.append(add(cand[rows]))
        cnt_parts.append(ans.mc)
        done += b
    keys_all = np.concatenate(node_key) if node_key else np.zeros(0, dtype=np.int64)
    ptr = np.zeros(total + 1, dtype=np.int64)
    if cnt_parts:
        np.cumsum(np.concatenate(cnt_parts), out=ptr[1:])
    to = np.concatenate(succ_parts) if succ_parts else np.zeros(0, dtype=np.int64)
    return _Machine(keys_all, unique(initial).astype(np.int64), ptr, to)


def _shrink(game: Game, rk: _Ranks, init_keys: np.ndarray, deadline: float | None,
            within: np.ndarray, rounds: int = 64) -> _Machine:
    """The shrink rounds of the module docstring (3) over the nodes ``within``.

    ``within`` holds the keys of a closed machine (every env move of each of
    its nodes has an allowed answer among them, as in a greedy machine).
    """
    init_keys = unique(init_keys)
    node_keys = unique(np.concatenate([init_keys, within]))
    index = np.full(int(node_keys[-1]) + 1, -1, dtype=np.int64)
    index[node_keys] = np.arange(node_keys.shape[0], dtype=np.int64)
    ans = _answers(game, rk, node_keys)
    inside = np.zeros(ans.key.shape[0], dtype=bool)
    fits = ans.key < index.shape[0]
    inside[fits] = index[ans.key[fits]] >= 0
    ok = ans.ok & inside
    mc, src = ans.mc, ans.erow[ok]
    tgt = index[ans.key[ok]]
    pref = ans.r_t[ok] * (int(rk.ycode.max(initial=0)) + 1) + rk.ycode[ans.t[ok]]
    moves = int(mc.sum())
    nn = node_keys.shape[0]
    mptr = np.zeros(nn + 1, dtype=np.int64)
    np.cumsum(mc, out=mptr[1:])
    src_node = np.repeat(np.arange(nn, dtype=np.int64), mc)[src]
    init_idx = index[init_keys]
    alive = np.ones(nn, dtype=bool)
    size = nn + 1
    best: tuple[np.ndarray, np.ndarray] | None = None
    for _ in range(rounds):
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutExpired("strategy extraction did not finish within the timeout")
        ok = alive[tgt] & alive[src_node]
        s_ok, t_ok = src[ok], tgt[ok]
        # each live move spreads one vote over the live answers it may take
        deg = np.bincount(s_ok, minlength=moves).astype(np.float64)
        score = np.bincount(t_ok, weights=1.0 / deg[s_ok], minlength=nn)
        rows = _first_per_group(s_ok, np.lexsort((pref[ok], -score[t_ok], s_ok)))
        choice = np.full(moves, -1, dtype=np.int64)
        choice[s_ok[rows]] = t_ok[rows]
        # what the initial nodes reach under these picks
        reach = np.zeros(nn, dtype=bool)
        reach[init_idx] = True
        front = init_idx
        while front.size:
            nxt = choice[expand(mptr[front], mc[front])]
            if (nxt < 0).any():
                raise McsynthError("internal error: a live strategy node lost every answer")
            nxt = unique(nxt)
            front = nxt[~reach[nxt]]
            reach[front] = True
        new_size = int(reach.sum())
        if new_size >= size:
            break
        best = (reach, choice)
        alive, size = reach, new_size
    assert best is not None
    reach, choice = best
    live = np.flatnonzero(reach)
    new_id = np.full(nn, -1, dtype=np.int64)
    new_id[live] = np.arange(live.shape[0], dtype=np.int64)
    cnt = mc[live]
    ptr = np.zeros(live.shape[0] + 1, dtype=np.int64)
    np.cumsum(cnt, out=ptr[1:])
    to = new_id[choice[expand(mptr[live], cnt)]]
    return _Machine(node_keys[live], unique(new_id[init_idx]), ptr, to)


def _to_mealy(game: Game, rk: _Ranks, mac: _Machine) -> Mealy:
    n = rk.n
    total = mac.keys.shape[0]
    modes = mac.keys // n
    states = mac.keys % n
    state = game.state_matrix(states) if total else np.zeros(
        (0, len(game.variables)), dtype=np.int64)
    rg = rk.rank[mac.keys] if total else np.zeros(0, dtype=np.int64)
    rg = np.where(rg >= int(_INF), -1, rg)
    # transitions in input order (mealy.by_input): sorted here, on the machine as
    # extracted, rather than by every consumer of its lifted or per-robot copies
    return by_input(Mealy(game.inputs, game.outputs, state, modes.astype(np.int64),
                          mac.initial.astype(np.int64), mac.ptr, mac.to, rg.astype(np.int64),
                          {"engine": "explicit"}))


def candidate_strategies(game: Game, sol: Solution, starts: np.ndarray, *,
                         deadline: float | None = None, variants: bool = True) -> list[Mealy]:
    """The machines extraction chooses from, the plain greedy one first (module docstring).

    Every one is a JCSS 2012 strategy over the same allowed answers, so each
    is winning on its own.  With ``variants=False``, or when the first
    machine has more than :data:`VARIANT_NODES` nodes, only the first.
    """
    rk = _ranks(game, sol)
    return [_to_mealy(game, rk, mac) for mac in _candidates(game, rk, starts, deadline, variants)]


def _candidates(game: Game, rk: _Ranks, starts: np.ndarray, deadline: float | None,
                variants: bool) -> list[_Machine]:
    init_keys = advance_mode(rk.sol, np.zeros(starts.shape[0], dtype=np.int64),
                             starts) * rk.n + starts
    first = _greedy(game, rk, init_keys, deadline)
    macs = [first]
    if not variants or first.keys.shape[0] == 0:
        return macs
    if first.keys.shape[0] <= VARIANT_NODES:
        second = _greedy(game, rk, init_keys, deadline, popular=True)
        macs += [second, _shrink(game, rk, init_keys, deadline, first.keys),
                 _shrink(game, rk, init_keys, deadline, second.keys)]
        return macs
    # a large machine: one more greedy pass when its work (the answers of
    # every node) stays moderate; preferring a rank drop to a known node
    # pays off on large games with moving obstacles (jit_2trolls)
    ss = first.keys % rk.n
    work = int((game.ans_ptr[game.mv_ptr[ss + 1]] - game.ans_ptr[game.mv_ptr[ss]]).sum())
    if work <= LARGE_WORK:
        macs.append(_greedy(game, rk, init_keys, deadline, popular=True, drop_first=True))
    return macs


def extract_strategy(game: Game, sol: Solution, starts: np.ndarray, *,
                     deadline: float | None = None, shrink: bool = True) -> Mealy:
    """The candidate (:func:`candidate_strategies`) smallest after minimization.

    Ties go to the earlier candidate; ``shrink=False`` returns the first
    greedy machine alone.  With the variants, the chosen machine is
    minimized and its nodes of equal valuation are merged where the
    liveness condition allows (:func:`mcsynth.strategy.minimize.merge_equal_labels`,
    at most :data:`MERGE_CHECKS` checks; ``meta['nodes_extracted']`` keeps
    its size before), otherwise it is returned unminimized.  The caller
    minimizes and verifies it.
    """
    rk = _ranks(game, sol)
    macs = _candidates(game, rk, starts, deadline, shrink)
    if len(macs) == 1:
        return _to_mealy(game, rk, macs[0])
    if macs[0].keys.shape[0] > VARIANT_NODES:
        # large machines are compared as extracted (minimizing each costs more
        # than it tells)
        return _to_mealy(game, rk, min(macs, key=lambda mac: mac.keys.shape[0]))
    from mcsynth.strategy.minimize import merge_equal_labels, quotient
    small = [quotient(_to_mealy(game, rk, mac)) for mac in macs]
    sizes = [q.n_nodes for q, _ in small]
    at = sizes.index(min(sizes))
    best, reps = small[at]
    sid = macs[at].keys[reps] % rk.n
    merged = merge_equal_labels(best, sol.js[:, sid], sol.je[:, sid], max_checks=MERGE_CHECKS)
    # meta: the size of the chosen machine as extracted, before any merging
    return Mealy(merged.inputs, merged.outputs, merged.state, merged.mode, merged.initial,
                 merged.trans_ptr, merged.trans_to, merged.rgrad,
                 {"engine": "explicit", "nodes_extracted": int(macs[at].keys.shape[0])})
