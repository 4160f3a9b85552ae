"""Explicit game graphs of GR(1) specs: reachable states, env moves, sys answers.

A state is a full valuation ``(x, y)`` of the inputs and outputs, stored as
one ``int64`` mixed-radix code (inputs first, most significant first, so
``code = xcode * ysize + ycode``).  From a state the environment moves first
(``x'`` allowed by env_safety), then the system answers (``y'`` allowed by
sys_safety, seeing ``x'``: Mealy semantics).  :func:`build_game` enumerates
the part of this graph reachable from the initial states breadth-first, in
batches of states evaluated as numpy arrays, and keeps the intermediate
env-move layer explicitly, because the GR(1) controllable predecessor
quantifies over it (``forall x' exists y'``):

* ``mv_ptr``/``mv_x``: CSR from a state to its env moves (the code of ``x'``);
* ``ans_ptr``/``ans_to``: CSR from an env move to the states the system may
  answer with.

A state without env moves is a dead end of the environment (it cannot keep
its safety assumption); an env move without answers is a dead end of the
system.  The solver decides who wins there; the graph just records it.

How the successors are found is owned by the modules below this one, each
one concept: :mod:`mcsynth.engines.clause_tables` evaluates single clauses
(truth tables, point lists, literal families, three-valued checks),
:mod:`mcsynth.engines.join` binds the primed variables one at a time by an
index join over them, :mod:`mcsynth.engines.move_tables` answers small and
one-hot games from whole tables and keeps joins between builds, and
:mod:`mcsynth.engines.codec` codes states and maps codes to ids.  The same
join enumerates the initial states (binding unprimed variables against the
init sections).  A batch whose join would exceed ``GameLimits.max_rows``
rows is split; a single state that would is reported as too large for
explicit enumeration.

The game does not depend on which of these paths ran, nor on how the BFS
cut its layers into batches: a state's moves are kept in ascending ``x'``
code and a move's answers in ascending ``y'`` code, the roots in ascending
``(x, y)`` code, and ids go to states in order of first discovery.

State codes are ``x * ysize + y`` while that fits in 63 bits; wider specs
code their inputs by discovery index (``Game.xtable``, see
:mod:`mcsynth.engines.codec`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from mcsynth import limits as mcs_limits
from mcsynth.engines import move_tables
from mcsynth.engines.arrays import expand, unique
from mcsynth.engines.clause_tables import clause_keys, truth_mask
from mcsynth.engines.codec import (IdMap, Radix, StateCodec, canonical_order, decode_codes,
                                   encode_cols, space_size)
from mcsynth.engines.game_limits import GameLimits
from mcsynth.engines.join import Join, JoinTooLarge
from mcsynth.engines.move_tables import (DenseJoin, DenseMoves, ListedMoves, moves_from_lists,
                                         roots_from_lists, search_small, shared_join)
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.ast import Formula
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import GR1Spec

__all__ = ["Progress", "Game", "build_game"]


Progress = Callable[[int, "int | None", str], None]


@dataclass(frozen=True, eq=False)
class Game:
    """The reachable explicit game graph of a spec (see module docstring)."""

    spec: GR1Spec
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    codes: np.ndarray       # (n,) int64 state codes, in discovery (BFS) order
    mv_ptr: np.ndarray      # (n+1,) env moves of each state
    mv_x: np.ndarray        # (m,) code of x' of each env move
    ans_ptr: np.ndarray     # (m+1,) answers of each env move
    ans_to: np.ndarray      # (e,) successor state ids
    roots: np.ndarray       # ids of the states satisfying env_init & sys_init
    env_init_x: np.ndarray  # sorted x codes of the input projection of env_init
    stats: dict[str, Any] = field(default_factory=dict)
    # x codes by x id when state codes are ``xid * ysize + ycode`` (the full
    # ``xcode * ysize + ycode`` would overflow int64); None: codes are direct
    xtable: np.ndarray | None = None

    @property
    def n_states(self) -> int:
        return int(self.codes.shape[0])

    @property
    def n_moves(self) -> int:
        return int(self.mv_x.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.ans_to.shape[0])

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.inputs + self.outputs

    @property
    def ysize(self) -> int:
        return space_size(self.outputs)

    @property
    def xsize(self) -> int:
        return space_size(self.inputs)

    def decode(self, ids: np.ndarray, primed: bool = False) -> dict[str, np.ndarray]:
        """Columns of encoded values (``x`` or ``x'`` keys) of the states ``ids``."""
        if self.xtable is None:
            return decode_codes(self.variables, self.codes[ids], primed)
        codes = self.codes[ids]
        ysize = self.ysize
        out = decode_codes(self.inputs, self.xtable[codes // ysize], primed)
        out.update(decode_codes(self.outputs, codes % ysize, primed))
        return out

    def state_matrix(self, ids: np.ndarray) -> np.ndarray:
        cols = self.decode(ids)
        out = np.empty((len(ids), len(self.variables)), dtype=np.int64)
        for i, v in enumerate(self.variables):
            out[:, i] = cols[v.name]
        return out

    def mask(self, formula: Formula) -> np.ndarray:
        """Truth of a state formula (no primes) on every state."""
        vmap = {v.name: v for v in self.variables}
        n = self.n_states
        out = np.empty(n, dtype=bool)
        fn = compile_formula(formula, vmap)
        step = 1 << 20
        for a in range(0, n, step):
            ids = np.arange(a, min(n, a + step), dtype=np.int64)
            out[a:a + len(ids)] = truth_mask(fn(self.decode(ids)), len(ids))
        return out

    def move_src(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_states, dtype=np.int64), np.diff(self.mv_ptr))

    def edge_move(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_moves, dtype=np.int64), np.diff(self.ans_ptr))

    def root_x(self) -> np.ndarray:
        """The x codes (input valuations) of the initial states."""
        xs = self.codes[self.roots] // self.ysize
        return xs if self.xtable is None else self.xtable[xs]


def build_game(spec: GR1Spec, *, init_roots: str = "both", timeout: float | None = None,
               progress: Progress | None = None, limits: GameLimits | None = None,
               deadline: float | None = None) -> Game:
    """Enumerate the reachable game graph of ``spec``.

    ``init_roots`` chooses the initial states the search starts from:
    ``both`` (env_init & sys_init), ``env`` (env_init only), ``sys``
    (sys_init only) or ``all`` (every valuation).  Raises
    :class:`TimeoutExpired` past ``timeout`` seconds (or the absolute
    ``deadline`` of :func:`time.perf_counter`).
    """
    limits = limits or GameLimits()
    t0 = time.perf_counter()
    if deadline is None and timeout is not None:
        deadline = t0 + timeout

    def check() -> None:
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutExpired("game construction did not finish within the timeout")
        mcs_limits.check("game construction")

    inputs, outputs = spec.inputs, spec.outputs
    variables = inputs + outputs
    if not variables:
        raise McsynthError("the spec declares no variables")
    vmap = {v.name: v for v in variables}
    domains: dict[str, tuple[int, int]] = {}
    for v in variables:
        domains[v.name] = (v.domain.lo, v.domain.size)
        domains[key(v.name, True)] = (v.domain.lo, v.domain.size)
    cur = [v.name for v in variables]
    xp = [key(v.name, True) for v in inputs]
    yp = [key(v.name, True) for v in outputs]
    xsize, ysize = space_size(inputs), space_size(outputs)
    space = xsize * ysize

    codec = StateCodec(xsize, ysize)
    full = not codec.mapped and space <= limits.full_space
    small = min(move_tables.DENSE_CELLS, limits.table_cells)
    few = min(move_tables.LISTED_CELLS, limits.table_cells)

    # initial states
    if init_roots == "both":
        init_clauses = tuple(spec.env_init) + tuple(spec.sys_init)
    elif init_roots == "env":
        init_clauses = tuple(spec.env_init)
    elif init_roots == "sys":
        init_clauses = tuple(spec.sys_init)
    else:
        init_clauses = ()
    listed_roots = roots_from_lists(init_clauses, inputs, outputs, domains, vmap, few) \
        if few and not codec.mapped else None
    if listed_roots is not None:
        rx, ry = listed_roots
        root_codes = codec.encode(rx, ry)
    else:
        root_join = shared_join(init_clauses, (), cur, variables, limits)
        _, rcols = root_join.run({}, 1)
        nroot = len(rcols[cur[0]])
        rx = encode_cols(inputs, rcols) if inputs else np.zeros(nroot, dtype=np.int64)
        ry = encode_cols(outputs, rcols) if outputs else np.zeros(nroot, dtype=np.int64)
        # roots in ascending (x, y) code, whatever order the join found them in
        order = canonical_order(rx, ry)
        if order is not None:
            rx, ry = rx[order], ry[order]
        root_codes = codec.encode(rx, ry)

    # the safety sections: dense tables (small domains), tables over listed
    # valuations (one-hot encodings), or planned joins
    env_join = shared_join(spec.env_safety, cur, xp, variables, limits)
    sys_join: Join | DenseJoin | None = None
    moves: DenseMoves | ListedMoves | None = None
    if isinstance(env_join, DenseJoin) and ysize <= small:
        sys_join = shared_join(spec.sys_safety, cur + xp, yp, variables, limits)
        if isinstance(sys_join, DenseJoin) and not codec.mapped and not full:
            moves = DenseMoves(env_join, sys_join, inputs, outputs, domains)
    elif few and not codec.mapped and not full:
        moves = moves_from_lists(spec, root_codes, domains, vmap, few)
    if moves is None and sys_join is None:
        sys_join = shared_join(spec.sys_safety, cur + xp, yp, variables, limits)
    env_xcols = env_join.columns(xp)
    sys_ycols = sys_join.columns(yp) if sys_join is not None else []
    # the input projection of env_init (outputs it reads are bound too, then dropped)
    in_names = [v.name for v in inputs]
    env_keys = sorted({k for c in spec.env_init for k in clause_keys(c.formula)} - set(in_names))
    ex_join = shared_join(spec.env_init, (), in_names + env_keys, variables, limits)
    esrc, ecols = ex_join.run({}, 1)
    if inputs:
        env_x = unique(encode_cols(inputs, ecols))
    else:
        env_x = np.zeros(1 if esrc.shape[0] else 0, dtype=np.int64)

    check()
    searched = search_small(moves, space, root_codes, limits.max_rows) \
        if moves is not None and not full else None
    codes_parts: list[np.ndarray]
    mv_counts: list[np.ndarray]
    mv_x_parts: list[np.ndarray]
    ans_counts: list[np.ndarray]
    ans_parts: list[np.ndarray]
    all_codes: np.ndarray
    roots: np.ndarray
    if searched is not None:
        all_codes, mv_c, mx_all, ans_c, ans_all, roots = searched
        codes_parts, mv_counts, mv_x_parts = [all_codes], [mv_c], [mx_all]
        ans_counts, ans_parts = [ans_c], [ans_all]
        n = int(all_codes.shape[0])
        dense_index = True
    else:
        xr, yr = Radix(inputs), Radix(outputs)
        # whole-state codes only when they fit: mapped codes decode inputs and outputs apart
        vr = xr if codec.mapped else Radix(variables)
        idmap = IdMap(space, 0 if codec.mapped else limits.dense_codes)
        # a small state space is enumerated whole, in a few large batches, then cut down
        # to its reachable part: cheaper than many tiny BFS layers
        if full:
            idmap.lookup_or_add(np.arange(space, dtype=np.int64))
        root_ids, root_new = idmap.lookup_or_add(root_codes)
        # codes in id order: ids are handed out in the order lookup_or_add returns them
        codes_parts = [np.arange(space, dtype=np.int64) if full else root_new]
        roots = unique(root_ids)
        mv_counts, mv_x_parts, ans_counts, ans_parts = [], [], [], []
        done = 0
        all_codes = codes_parts[0]
        answers_so_far = 0
        cap = float(limits.batch_rows)

        def join_batch(codes: np.ndarray, b: int
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            """One batch's moves and answers by the clause joins (raises JoinTooLarge)."""
            vals = codec.decode_rows(xr, yr, vr, codes)
            cols = dict(zip(cur, vals))
            msrc, emat = env_join.run_matrix(cols, b)
            xrows = np.ascontiguousarray(emat[:, env_xcols].T, dtype=np.int64)
            mx = xr.encode(xrows) if inputs else np.zeros(msrc.shape[0], dtype=np.int64)
            # a state's moves in ascending x' code: the game does not depend on the
            # order a join plan binds the keys in (nor on which join ran)
            perm = canonical_order(msrc, mx)
            if perm is not None:
                msrc, mx, xrows = msrc[perm], mx[perm], xrows[:, perm]
            # take, not vals[:, msrc]: that result is Fortran-ordered, its rows strided
            mfix = dict(zip(cur, np.take(vals, msrc, axis=1)))
            mfix.update(zip(xp, xrows))
            assert sys_join is not None
            asrc, smat = sys_join.run_matrix(mfix, msrc.shape[0])
            # moves: (state, x') rows; sorted by state since the join preserves source order
            nmv = np.bincount(msrc, minlength=b)
            nans = np.bincount(asrc, minlength=msrc.shape[0])
            ay = yr.encode(smat[:, sys_ycols].T) if outputs else np.zeros(asrc.shape[0],
                                                                          dtype=np.int64)
            perm = canonical_order(asrc, ay)
            if perm is not None:
                asrc, ay = asrc[perm], ay[perm]
            return nmv, mx, nans, codec.encode(mx[asrc], ay)

        def record(nmv: np.ndarray, mx: np.ndarray, nans: np.ndarray, succ: np.ndarray) -> int:
            """Keep one batch's moves and answers (successor codes); its answer count."""
            succ_ids, new_codes = idmap.lookup_or_add(succ)
            if new_codes.size:
                codes_parts.append(new_codes)
            mv_counts.append(nmv)
            mv_x_parts.append(mx)
            ans_counts.append(nans)
            ans_parts.append(succ_ids)
            return int(succ_ids.shape[0])

        while done < idmap.n:
            check()
            if all_codes.shape[0] < idmap.n:
                all_codes = np.concatenate(codes_parts)
                codes_parts = [all_codes]
            # pick a batch whose answer table should stay near ``batch_rows``
            avg = answers_so_far / done if done else 8.0
            b = int(max(1, min(idmap.n - done, cap / max(avg, 1.0))))
            try:
                if moves is not None:
                    nmv, mx, nans, succ = moves.batch(all_codes[done:done + b], limits.max_rows)
                else:
                    nmv, mx, nans, succ = join_batch(all_codes[done:done + b], b)
            except JoinTooLarge as e:
                if b == 1:
                    raise mcs_limits.LimitExceeded(
                        f"the explicit engine would need {e.rows} intermediate rows for the moves "
                        f"of one state: the spec is too large for explicit enumeration "
                        f"(try --engine bdd)") from None
                cap = max(1.0, (b // 2) * max(avg, 1.0))
                continue
            answers_so_far += record(nmv, mx, nans, succ)
            done += b
            if progress is not None:
                progress(done, idmap.n, "game states")
        n = idmap.n
        dense_index = idmap.dense
    all_codes = np.concatenate(codes_parts) if len(codes_parts) > 1 else all_codes
    mv_ptr = np.zeros(n + 1, dtype=np.int64)
    if mv_counts:
        np.cumsum(np.concatenate(mv_counts), out=mv_ptr[1:])
    mv_x = np.concatenate(mv_x_parts) if mv_x_parts else np.zeros(0, dtype=np.int64)
    m = mv_x.shape[0]
    ans_ptr = np.zeros(m + 1, dtype=np.int64)
    if ans_counts:
        np.cumsum(np.concatenate(ans_counts), out=ans_ptr[1:])
    ans_to = np.concatenate(ans_parts) if ans_parts else np.zeros(0, dtype=np.int64)
    if full:
        keep = _reachable(roots, mv_ptr, ans_ptr, ans_to, n)
        all_codes, mv_ptr, mv_x, ans_ptr, ans_to, roots = _subgraph(
            keep, all_codes, mv_ptr, mv_x, ans_ptr, ans_to, roots)
        n = int(all_codes.shape[0])
        m = int(mv_x.shape[0])
    t1 = time.perf_counter()
    stats: dict[str, Any] = {
        "states": n, "env_moves": int(m), "edges": int(ans_to.shape[0]),
        "construction_seconds": t1 - t0,
        "construction_states_per_second": n / max(t1 - t0, 1e-9),
        "initial_states": int(roots.shape[0]),
        "dense_index": dense_index,
        # how the moves were found: dense tables, listed valuations, or joins
        "tables": "dense" if isinstance(moves, DenseMoves) else
                  "listed" if moves is not None else "join",
    }
    if codec.xmap is not None:
        stats["input_valuations"] = codec.xmap.n
    return Game(spec, inputs, outputs, all_codes[:n], mv_ptr, mv_x, ans_ptr, ans_to,
                roots, env_x, stats, codec.xtable())


def _reachable(roots: np.ndarray, mv_ptr: np.ndarray, ans_ptr: np.ndarray,
               ans_to: np.ndarray, n: int) -> np.ndarray:
    seen = np.zeros(n, dtype=bool)
    seen[roots] = True
    frontier = unique(roots)
    while frontier.size:
        mv = expand(mv_ptr[frontier], mv_ptr[frontier + 1] - mv_ptr[frontier])
        e = expand(ans_ptr[mv], ans_ptr[mv + 1] - ans_ptr[mv])
        t = unique(ans_to[e])
        frontier = t[~seen[t]]
        seen[frontier] = True
    return seen


def _subgraph(keep: np.ndarray, codes: np.ndarray, mv_ptr: np.ndarray, mv_x: np.ndarray,
              ans_ptr: np.ndarray, ans_to: np.ndarray, roots: np.ndarray
              ) -> tuple[np.ndarray, ...]:
    new_id = np.cumsum(keep) - 1
    states = np.flatnonzero(keep)
    mc = mv_ptr[states + 1] - mv_ptr[states]
    mv = expand(mv_ptr[states], mc)
    new_mv_ptr = np.zeros(states.shape[0] + 1, dtype=np.int64)
    np.cumsum(mc, out=new_mv_ptr[1:])
    ac = ans_ptr[mv + 1] - ans_ptr[mv]
    e = expand(ans_ptr[mv], ac)
    new_ans_ptr = np.zeros(mv.shape[0] + 1, dtype=np.int64)
    np.cumsum(ac, out=new_ans_ptr[1:])
    return (codes[states], new_mv_ptr, mv_x[mv], new_ans_ptr, new_id[ans_to[e]],
            new_id[roots])
