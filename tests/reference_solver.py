"""A brute-force GR(1) solver for tiny specs, written from the definition.

Shares nothing with the engines: formulas are evaluated by a small
recursive interpreter of the AST, the game is the *full* product of all
valuations (not the reachable part), and the GR(1) objective

    (G env_safety & GF Je_1 & ... & GF Je_a) -> (G sys_safety & GF Js_1 & ... & GF Js_k)

is degeneralized with two round-robin counters into a parity game with
priorities 0/1/2 (2 when the system's counter wraps, 1 when the
environment's wraps), solved by Zielonka's recursive algorithm (Zielonka,
TCS 200, 1998).  Dead ends go to sinks: an environment without a legal move
loses, a system without a legal answer loses.  Initial states are then
quantified as each :class:`InitSemantics` says.  Meant for at most five
Boolean variables.
"""

from __future__ import annotations

import itertools
from typing import Any, Mapping

from mcsynth.engines.base import InitSemantics
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["ev", "holds", "realizable", "winning_positions", "valuations"]


def ev(f: Formula, val: Mapping[str, int], enums: Mapping[str, tuple[str, ...]] = {}) -> Any:
    """Value of ``f`` under ``val`` (keys ``x`` and ``x'``; Booleans as 0/1)."""
    if isinstance(f, Const):
        return f.value
    if isinstance(f, Name):
        return val[f.name + ("'" if f.primed else "")]
    a = f.args
    o = f.op
    if o == "!":
        return not ev(a[0], val, enums)
    if o == "&":
        return all(ev(x, val, enums) for x in a)
    if o == "|":
        return any(ev(x, val, enums) for x in a)
    if o == "->":
        return (not ev(a[0], val, enums)) or bool(ev(a[1], val, enums))
    if o == "<->":
        return bool(ev(a[0], val, enums)) == bool(ev(a[1], val, enums))
    if o == "^":
        return bool(ev(a[0], val, enums)) != bool(ev(a[1], val, enums))
    if o == "ite":
        return ev(a[1], val, enums) if ev(a[0], val, enums) else ev(a[2], val, enums)
    l, r = ev(a[0], val, enums), (ev(a[1], val, enums) if len(a) > 1 else None)
    # an enum literal compared with an enum variable: compare by index
    for side, other in ((a[0], a[1] if len(a) > 1 else None), (a[1] if len(a) > 1 else None, a[0])):
        if isinstance(side, Const) and isinstance(side.value, str) and isinstance(other, Name):
            idx = enums[other.name].index(side.value)
            if side is a[0]:
                l = idx
            else:
                r = idx
    table = {"=": lambda: l == r, "!=": lambda: l != r, "<": lambda: l < r,
             "<=": lambda: l <= r, ">": lambda: l > r, ">=": lambda: l >= r,
             "+": lambda: l + r, "-": lambda: l - r, "*": lambda: l * r,
             "/": lambda: l // r if r else 0, "%": lambda: l % r if r else 0,
             "neg": lambda: -l}
    return table[o]()


def holds(clauses: tuple[Clause, ...], val: Mapping[str, int],
          enums: Mapping[str, tuple[str, ...]] = {}) -> bool:
    return all(bool(ev(c.formula, val, enums)) for c in clauses)


def valuations(vs: Any) -> list[dict[str, int]]:
    names = [v.name for v in vs]
    doms = [list(v.domain.codes()) for v in vs]
    return [dict(zip(names, combo)) for combo in itertools.product(*doms)]


def _primed(val: Mapping[str, int]) -> dict[str, int]:
    return {k + "'": v for k, v in val.items()}


def _zielonka(nodes: frozenset[Any], owner: dict[Any, int], prio: dict[Any, int],
              succ: dict[Any, list[Any]]) -> tuple[set[Any], set[Any]]:
    """Winning regions (player 0 = system, even; player 1 = environment, odd)."""
    if not nodes:
        return set(), set()
    p = max(prio[v] for v in nodes)
    player = p % 2
    target = {v for v in nodes if prio[v] == p}
    attr = _attractor(nodes, target, player, owner, succ)
    w = _zielonka(frozenset(nodes - attr), owner, prio, succ)
    if not w[1 - player]:
        res: list[set[Any]] = [set(), set()]
        res[player] = set(nodes)
        return res[0], res[1]
    battr = _attractor(nodes, w[1 - player], 1 - player, owner, succ)
    w2 = _zielonka(frozenset(nodes - battr), owner, prio, succ)
    res = [set(w2[0]), set(w2[1])]
    res[1 - player] |= battr
    return res[0], res[1]


def _attractor(nodes: frozenset[Any], target: set[Any], player: int, owner: dict[Any, int],
               succ: dict[Any, list[Any]]) -> set[Any]:
    attr = set(target)
    changed = True
    while changed:
        changed = False
        for v in nodes:
            if v in attr:
                continue
            out = [w for w in succ[v] if w in nodes]
            if (owner[v] == player and any(w in attr for w in out)) or \
                    (owner[v] != player and out and all(w in attr for w in out)):
                attr.add(v)
                changed = True
    return attr


def winning_positions(spec: GR1Spec) -> set[tuple[int, ...]]:
    """Full states (codes, inputs then outputs) from which the system wins, counters at 0."""
    ins, outs = spec.inputs, spec.outputs
    enums = {v.name: v.domain.values for v in spec.variables if v.domain.is_enum}
    names = [v.name for v in ins + outs]
    states = [tuple(s[n] for n in names) for s in valuations(ins + outs)]
    xs = valuations(ins)
    ys = valuations(outs)
    je = [c.formula for c in spec.env_justice] or [Const(True)]
    js = [c.formula for c in spec.sys_justice] or [Const(True)]
    a, k = len(je), len(js)
    owner: dict[Any, int] = {"SYS_WINS": 0, "ENV_WINS": 1}
    prio: dict[Any, int] = {"SYS_WINS": 0, "ENV_WINS": 1}
    succ: dict[Any, list[Any]] = {"SYS_WINS": ["SYS_WINS"], "ENV_WINS": ["ENV_WINS"]}
    for s in states:
        val = dict(zip(names, s))
        e_hit = [bool(ev(f, val, enums)) for f in je]
        s_hit = [bool(ev(f, val, enums)) for f in js]
        env_moves = [x for x in xs if holds(spec.env_safety, {**val, **_primed(x)}, enums)]
        answers = {}
        for x in env_moves:
            answers[tuple(x.values())] = [
                tuple({**x, **y}[n] for n in names) for y in ys
                if holds(spec.sys_safety, {**val, **_primed(x), **_primed(y)}, enums)]
        for ce in range(a):
            for cs in range(k):
                pos = ("E", s, ce, cs)
                owner[pos] = 1
                if s_hit[cs] and cs == k - 1:
                    prio[pos] = 2
                elif e_hit[ce] and ce == a - 1:
                    prio[pos] = 1
                else:
                    prio[pos] = 0
                ce2 = (ce + 1) % a if e_hit[ce] else ce
                cs2 = (cs + 1) % k if s_hit[cs] else cs
                if not env_moves:
                    succ[pos] = ["SYS_WINS"]
                    continue
                succ[pos] = []
                for x in env_moves:
                    xk = tuple(x.values())
                    spos = ("S", s, ce2, cs2, xk)
                    succ[pos].append(spos)
                    owner[spos] = 0
                    prio[spos] = 0
                    tgt = answers[xk]
                    succ[spos] = [("E", t, ce2, cs2) for t in tgt] or ["ENV_WINS"]
    w0, _ = _zielonka(frozenset(succ), owner, prio, succ)
    return {s for s in states if ("E", s, 0, 0) in w0}


def realizable(spec: GR1Spec, init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT) -> bool:
    """Realizability of ``spec`` under ``init``, by brute force."""
    win = winning_positions(spec)
    enums = {v.name: v.domain.values for v in spec.variables if v.domain.is_enum}
    ins, outs = spec.inputs, spec.outputs
    names = [v.name for v in ins + outs]
    full = valuations(ins + outs)

    def code(val: Mapping[str, int]) -> tuple[int, ...]:
        return tuple(val[n] for n in names)

    if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        for x in valuations(ins):
            cands = [{**x, **y} for y in valuations(outs)]
            if not any(holds(spec.env_init, c, enums) for c in cands):
                continue
            if not any(holds(spec.env_init, c, enums) and holds(spec.sys_init, c, enums)
                       and code(c) in win for c in cands):
                return False
        return True
    if init is InitSemantics.ONE_SIDE_INIT:
        if spec.env_init and spec.sys_init:
            raise McsynthError("ONE_SIDE_INIT with both sides")
        if spec.sys_init:
            return any(holds(spec.sys_init, s, enums) and code(s) in win for s in full)
        return all(code(s) in win for s in full if holds(spec.env_init, s, enums))
    return all(code(s) in win for s in full
               if holds(spec.env_init, s, enums) and holds(spec.sys_init, s, enums))
