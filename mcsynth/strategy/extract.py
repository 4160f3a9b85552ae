"""Strategy extraction from a solved GR(1) game: the memory-``mode`` Mealy machine.

Implements the strategy construction of Bloem, Jobstmann, Piterman, Pnueli
and Sa'ar, *Synthesis of Reactive(1) Designs*, JCSS 78(3) 2012, Sec. 5, over
the ranks the explicit fixpoint keeps (:class:`mcsynth.engines.explicit.Solution`):
a node is ``(mode, state)`` where ``mode`` is the system goal pursued.  At a
node whose state is not a goal of its mode, each env move is answered by a
successor of lower rank if there is one, else one that stays in
``X_j^{r,i}`` for the least ``i`` the state belongs to.  When a successor
satisfies the goal of its mode, the mode advances (possibly several times on
one state).  Ties are broken in favour of an answer whose node exists
already, then the lower rank, then the smaller output code, so the machine
reuses nodes; :mod:`mcsynth.strategy.minimize` then merges equivalent nodes.

Kept apart from the engine so extraction heuristics can change without
touching the fixpoint; every machine it returns is verified by the caller.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from mcsynth.engines.game import Game, unique, unique_inverse
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.strategy.mealy import Mealy

if TYPE_CHECKING:
    from mcsynth.engines.explicit import Solution

__all__ = ["extract_strategy", "advance_mode"]

_INF = np.int32(np.iinfo(np.int32).max)


def advance_mode(sol: Solution, mode: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """The goal pursued after visiting ``ids`` in ``mode``: skip goals met there (at most k)."""
    k = sol.js.shape[0]
    m = mode.copy()
    live = np.ones(ids.shape[0], dtype=bool)
    for _ in range(k):
        hit = live & sol.js[m, ids]
        if not hit.any():
            break
        m = np.where(hit, (m + 1) % k, m)
        live &= hit
    return m


def extract_strategy(game: Game, sol: Solution, starts: np.ndarray, *,
                     deadline: float | None = None) -> Mealy:
    """The reachable part of the JCSS 2012 strategy as a :class:`Mealy` (see module docstring)."""
    n = game.n_states
    k = sol.js.shape[0]
    assert sol.xr is not None
    xr = sol.xr
    rank = xr.min(axis=1).astype(np.int64)           # (k, n): rank - 1
    inner = xr.argmin(axis=1).astype(np.int64)       # (k, n): least i at that rank
    z = sol.z
    ysize = game.ysize
    ycode = game.codes % ysize if ysize > 1 else np.zeros(n, dtype=np.int64)
    node_mode: list[np.ndarray] = []
    node_state: list[np.ndarray] = []
    succ_parts: list[np.ndarray] = []
    cnt_parts: list[np.ndarray] = []
    key_space = k * n
    dense = key_space <= (1 << 26)
    ids_dense = np.full(key_space, -1, dtype=np.int64) if dense else None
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
                node_mode.append(uniq[new] // n)
                node_state.append(uniq[new] % n)
                total += cnt
            return uid[inv]
        out = np.empty(keys.shape[0], dtype=np.int64)
        for idx, kk in enumerate(keys.tolist()):
            got = known.get(kk)
            if got is None:
                got = known[kk] = total
                node_mode.append(np.array([kk // n]))
                node_state.append(np.array([kk % n]))
                total += 1
            out[idx] = got
        return out

    m0 = advance_mode(sol, np.zeros(starts.shape[0], dtype=np.int64), starts)
    initial = add(m0 * n + starts)
    done = 0
    modes_all = np.zeros(0, dtype=np.int64)
    states_all = np.zeros(0, dtype=np.int64)
    while done < total:
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutExpired("strategy extraction did not finish within the timeout")
        if modes_all.shape[0] < total:
            modes_all = np.concatenate(node_mode)
            states_all = np.concatenate(node_state)
            node_mode[:] = [modes_all]
            node_state[:] = [states_all]
        b = min(total - done, 1 << 18)
        nid = np.arange(done, done + b, dtype=np.int64)
        ms, ss = modes_all[nid], states_all[nid]
        # env moves of each node
        mstart, mend = game.mv_ptr[ss], game.mv_ptr[ss + 1]
        mc = mend - mstart
        mrow = np.repeat(np.arange(b, dtype=np.int64), mc)
        mv = np.repeat(mstart, mc) + (np.arange(int(mc.sum()), dtype=np.int64)
                                      - np.repeat(np.cumsum(mc) - mc, mc))
        # answers of each move
        astart, aend = game.ans_ptr[mv], game.ans_ptr[mv + 1]
        ac = aend - astart
        erow = np.repeat(np.arange(mv.shape[0], dtype=np.int64), ac)
        eid = np.repeat(astart, ac) + (np.arange(int(ac.sum()), dtype=np.int64)
                                       - np.repeat(np.cumsum(ac) - ac, ac))
        t = game.ans_to[eid]
        node_of_e = mrow[erow]
        mj = ms[node_of_e]
        sj = ss[node_of_e]
        goal_here = sol.js[mj, sj]
        r_here = rank[mj, sj]
        i_here = inner[mj, sj]
        r_t = rank[mj, t]
        x_t = xr[mj, i_here, t].astype(np.int64)
        # class 0: the goal holds here (any winning answer) or the rank drops;
        # class 1: stay inside X_j^{r,i}; class 2: not allowed
        cls = np.where(goal_here | (r_t < r_here), 0,
                       np.where((r_t == r_here) & (x_t <= r_here), 1, 2))
        cls = np.where(z[t], cls, 2)
        # within a class prefer an answer whose node exists already (a smaller
        # machine), then the lower rank, then the smaller output code
        if ids_dense is not None:
            cand = advance_mode(sol, mj, t) * n + t
            fresh = (ids_dense[cand] < 0).astype(np.int64)
        else:
            fresh = np.zeros(t.shape[0], dtype=np.int64)
        order = np.lexsort((ycode[t], r_t, fresh, cls, erow))
        es = erow[order]
        firsts = np.flatnonzero(np.r_[True, es[1:] != es[:-1]]) if es.size else es
        rows = order[firsts]
        if rows.shape[0] != mv.shape[0] or (cls[rows] >= 2).any():
            raise McsynthError("internal error: the explicit strategy has no answer for an "
                               "environment move from a winning state")
        chosen_t = t[rows]
        chosen_mode = advance_mode(sol, mj[rows], chosen_t)
        succ = add(chosen_mode * n + chosen_t)
        succ_parts.append(succ)
        cnt_parts.append(mc)
        done += b
    modes_all = np.concatenate(node_mode) if node_mode else np.zeros(0, dtype=np.int64)
    states_all = np.concatenate(node_state) if node_state else np.zeros(0, dtype=np.int64)
    ptr = np.zeros(total + 1, dtype=np.int64)
    if cnt_parts:
        np.cumsum(np.concatenate(cnt_parts), out=ptr[1:])
    to = np.concatenate(succ_parts) if succ_parts else np.zeros(0, dtype=np.int64)
    state = game.state_matrix(states_all) if total else np.zeros(
        (0, len(game.variables)), dtype=np.int64)
    rg = rank[modes_all, states_all] if total else np.zeros(0, dtype=np.int64)
    rg = np.where(rg >= int(_INF), -1, rg)
    return Mealy(game.inputs, game.outputs, state, modes_all.astype(np.int64),
                 unique(initial).astype(np.int64), ptr, to, rg.astype(np.int64),
                 {"engine": "explicit"})
