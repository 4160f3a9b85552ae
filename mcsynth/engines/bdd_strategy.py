"""The GR(1) strategy on BDDs, and its reachable part enumerated into a Mealy machine.

The strategy is the standard one of Bloem et al., *Synthesis of Reactive(1)
Designs*, JCSS 78(3) 2012, Sec. 5, built as one relation
``T_j(x, y, x', y')`` per goal ``j`` (the *mode*, the strategy's memory)
from the sets the fixpoint kept (:mod:`mcsynth.engines.bdd_fixpoint`):

* a state of ``Js_j`` (goal ``j`` met) answers anywhere in ``Z`` and the
  mode becomes ``j + 1``;
* a state of rank ``r`` (least ``r`` with the state in ``Y_j^r``) answers
  into ``Y_j^{r-1}`` where the environment's move allows it, else stays in
  ``X_j^{r,i}`` for the least ``i`` holding the state (the environment then
  violates its justice ``i`` or the rank falls).

``T_j`` is made deterministic symbolically: output bit by output bit, the
most significant first, an answer with the bit clear is taken where one
exists, so every ``(x, y, x')`` keeps exactly its least output code (the
small codes keep answers alike, which helps minimization).  The machine's
nodes are the pairs (state, mode) reachable from the initial states; they
are found by forward images over the ``T_j`` first, *counted* on the BDDs,
and listed (in bulk, :mod:`mcsynth.engines.bdd_enum`) only when the count
fits in the memory budget (:mod:`mcsynth.limits`); the listing itself
answers to the deadline.  So neither the initial states nor anything
unreachable is ever listed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mcsynth import limits
from mcsynth.engines.bdd_enum import Packer, unique_rows
from mcsynth.engines.bdd_fixpoint import Fixpoint
from mcsynth.engines.bdd_game import SymbolicGame
from mcsynth.engines.support import Deadline
from mcsynth.limits import LimitExceeded
from mcsynth.logic.domains import Variable
from mcsynth.strategy.mealy import Mealy

__all__ = ["strategy_relations", "determinize", "enumerate_strategy", "MAX_NODES"]

#: more nodes than this are never enumerated, whatever the budget (Python lists index them)
MAX_NODES = 1 << 27
# bytes one packed row costs while listing (the row, its copy in the sort, the inverse)


def _msb_first(g: SymbolicGame, vs: tuple[Variable, ...], primed: bool) -> list[str]:
    """The bits of ``vs``, variable by variable, each from its most significant bit."""
    return [n for v in vs for n in reversed(g.bit_names[(v.name, primed)])]


def determinize(g: SymbolicGame, t: Any, bits: list[str], deadline: Deadline) -> Any:
    """``t`` keeping, for each valuation of its other variables, its least valuation of ``bits``.

    ``bits`` go from the most significant: at each one, where some model of
    ``t`` has it clear, the models with it set are dropped.
    """
    for b in bits:
        deadline.check()
        v = g.bdd.var(b)
        can0 = g.and_exists(t, ~v, bits)
        t = t & ~(can0 & v)
    return t


def strategy_relations(g: SymbolicGame, fix: Fixpoint, deadline: Deadline) -> list[Any]:
    """The deterministic ``T_j`` of the module docstring, one per goal."""
    z = fix.z
    rho_s = g.rho_s
    zp = g.prime(z)
    out = []
    for j, js in enumerate(g.js):
        deadline.check()
        goal = js & z
        t = goal & rho_s & zp
        covered = goal
        for r, y in enumerate(fix.ys[j]):
            deadline.check()
            band = y & ~covered
            covered = covered | y
            if band == g.bdd.false:
                continue
            low = g.bdd.false
            if r > 0:
                low = band & rho_s & g.prime(fix.ys[j][r - 1])
            can_low = g.exist(g.yp, low)
            stay = g.bdd.false
            xcov = g.bdd.false
            for x in fix.xs[j][r]:
                part = band & x & ~xcov
                xcov = xcov | x
                if part != g.bdd.false:
                    stay = stay | (part & rho_s & g.prime(x))
            t = t | low | (stay & ~can_low)
        out.append(determinize(g, t, _msb_first(g, g.outputs, True), deadline))
    return out


def enumerate_strategy(g: SymbolicGame, fix: Fixpoint, init: Any, deadline: Deadline,
                       stats: dict[str, Any]) -> Mealy:
    """The reachable part of the strategy from the initial states ``init`` (mode 0).

    Raises :class:`~mcsynth.limits.LimitExceeded` (before listing anything)
    when its nodes and transitions would not fit in the memory budget.
    """
    bdd = g.bdd
    n = len(g.js)
    ts = strategy_relations(g, fix, deadline)
    rho_e = g.rho_e
    cur = g.x + g.y
    # edges leaving mode j from a goal state (to mode j + 1) and from the others (mode j)
    moves = []
    for j, t in enumerate(ts):
        e = t & rho_e
        moves.append(((e & g.js[j], (j + 1) % n), (e & ~g.js[j], j)))
    reach = [bdd.false] * n
    front = [bdd.false] * n
    reach[0] = front[0] = init
    rounds = 0
    while any(f != bdd.false for f in front):
        rounds += 1
        new = [bdd.false] * n
        for j in range(n):
            if front[j] == bdd.false:
                continue
            for e, k in moves[j]:
                deadline.check()
                new[k] = new[k] | g.unprime(g.and_exists(e, front[j], cur))
        front = [new[k] & ~reach[k] for k in range(n)]
        reach = [reach[k] | front[k] for k in range(n)]
    nvars = len(cur)
    nodes = sum(g.count(r) for r in reach)
    edges = sum(g.count(e & reach[j], 2 * nvars) for j in range(n) for e, _ in moves[j])
    stats["strategy_reachable_nodes"] = nodes
    stats["strategy_reachable_transitions"] = edges
    stats["strategy_image_rounds"] = rounds
    width = len(g.inputs) + len(g.outputs)
    row = 8 * (2 + -(-nvars // 62))
    need = (2 * nodes + 2 * edges) * 3 * row + nodes * 8 * width + edges * 32
    what = f"the strategy's reachable part ({nodes:,} nodes, {edges:,} transitions"
    if g.inputs:
        # the environment's values multiply the machine: name the widest input
        widest = max(g.inputs, key=lambda v: v.domain.size)
        what += f"; input {widest.name} has {widest.domain.size:,} values"
    what += ")"
    if nodes > MAX_NODES:
        raise LimitExceeded(f"{what} is more than the {MAX_NODES:,} nodes a strategy can list")
    limits.require(need, what)
    pk = Packer(g)
    tick_n = [0]

    def tick() -> None:
        tick_n[0] += 1
        if not tick_n[0] & 255:
            deadline.check()

    parts: list[np.ndarray] = [pk.states(init, 0, tick)]
    parts += [pk.states(reach[j], j, tick) for j in range(n)]
    src_rows, dst_rows = [], []
    for j in range(n):
        for e, k in moves[j]:
            u = e & reach[j]
            if u != bdd.false:
                a, b = pk.moves(u, j, k, tick)
                src_rows.append(a)
                dst_rows.append(b)
    n_init = parts[0].shape[0]
    n_listed = sum(p.shape[0] for p in parts)
    rows = np.concatenate(parts + src_rows + dst_rows)
    uniq, inv = unique_rows(rows)
    n_edges = (rows.shape[0] - n_listed) // 2
    src = inv[n_listed:n_listed + n_edges]
    dst = inv[n_listed + n_edges:]
    order = np.argsort(src, kind="stable")
    ptr = np.zeros(uniq.shape[0] + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=uniq.shape[0]), out=ptr[1:])
    return Mealy(g.inputs, g.outputs, pk.decode(uniq), uniq[:, 0].copy(),
                 np.asarray(inv[:n_init], dtype=np.int64), ptr,
                 np.asarray(dst[order], dtype=np.int64), None, {"engine": "bdd"})
