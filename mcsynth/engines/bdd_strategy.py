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
and enumerated only when the count fits in the memory budget
(:mod:`mcsynth.limits`); the enumeration itself answers to the deadline.
So neither the initial states nor anything unreachable is ever listed.
"""

from __future__ import annotations

from typing import Any

from mcsynth import limits
from mcsynth.engines.bdd_fixpoint import Fixpoint
from mcsynth.engines.bdd_game import SymbolicGame
from mcsynth.engines.support import Deadline
from mcsynth.limits import LimitExceeded
from mcsynth.logic.domains import Variable
from mcsynth.strategy.mealy import Mealy

__all__ = ["strategy_relations", "determinize", "enumerate_strategy", "MAX_NODES"]

#: more nodes than this are never enumerated, whatever the budget (Python lists index them)
MAX_NODES = 1 << 27
# bytes one node / one transition costs while enumerating (Python objects), per state bit
_NODE_BYTES = 240
_NODE_BYTES_PER_VAR = 48
_EDGE_BYTES = 72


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


def _decoder(g: SymbolicGame, primed: bool) -> list[tuple[list[str], int]]:
    return [(g.bit_names[(v.name, primed)], v.domain.lo) for v in g.inputs + g.outputs]


def _codes(dec: list[tuple[list[str], int]], m: dict[str, bool]) -> tuple[int, ...]:
    out = []
    for names, lo in dec:
        off = 0
        for k, n in enumerate(names):
            if m[n]:
                off |= 1 << k
        out.append(lo + off)
    return tuple(out)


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
    need = nodes * (_NODE_BYTES + _NODE_BYTES_PER_VAR * width) + edges * _EDGE_BYTES
    if nodes > MAX_NODES:
        raise LimitExceeded(f"the strategy's reachable part has {nodes:,} nodes, more than "
                            f"the {MAX_NODES:,} a strategy can list")
    limits.require(need, f"the strategy's reachable part ({nodes:,} nodes, {edges:,} "
                         f"transitions)")
    dec, dec_next = _decoder(g, False), _decoder(g, True)
    cur_set = set(cur)
    all_set = cur_set | set(g.xp) | set(g.yp)
    ids: dict[tuple[tuple[int, ...], int], int] = {}
    states: list[tuple[int, ...]] = []
    modes: list[int] = []
    ranks: list[int] = []
    tick = 0
    for j in range(n):
        bands = [(reach[j] & g.js[j], -1)]
        seen = g.js[j]
        for r, y in enumerate(fix.ys[j]):
            bands.append((reach[j] & y & ~seen, r))
            seen = seen | y
        for u, rank in bands:
            if u == bdd.false:
                continue
            for m in bdd.pick_iter(u, care_vars=cur_set):
                tick += 1
                if not tick & 4095:
                    deadline.check()
                s = _codes(dec, m)
                ids[(s, j)] = len(states)
                states.append(s)
                modes.append(j)
                ranks.append(rank)
    succ: list[list[int]] = [[] for _ in states]
    for j in range(n):
        for e, k in moves[j]:
            u = e & reach[j]
            if u == bdd.false:
                continue
            for m in bdd.pick_iter(u, care_vars=all_set):
                tick += 1
                if not tick & 4095:
                    deadline.check()
                succ[ids[(_codes(dec, m), j)]].append(ids[(_codes(dec_next, m), k)])
    initial = [ids[(_codes(dec, m), 0)] for m in bdd.pick_iter(init, care_vars=cur_set)]
    return Mealy.from_lists(g.inputs, g.outputs, [list(s) for s in states], modes, initial,
                            succ, ranks, meta={"engine": "bdd"})
