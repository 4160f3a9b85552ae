"""Counterstrategies of the environment for unrealizable GR(1) specs, and their replay.

When the system loses, the explicit fixpoint (:mod:`mcsynth.engines.explicit`)
removed every losing state from ``Z`` at one *removal event* ``e``, while
processing a goal ``j(e)``: the state is outside ``Y_j(Z_prev)``, the set
from which the system can reach ``Js_j & cpre(Z_prev)`` or keep some ``Je_i``
false forever.  Dualizing that fixpoint (Bloem et al., JCSS 2012, Sec. 7;
Koenighofer, Hofferek and Bloem, *Debugging formal specifications using
simple counterstrategies*, FMCAD 2009) gives the environment a strategy:

* from a state of event ``e`` it only moves so that *every* system answer
  lands in a state of an event ``<= e`` (possible because the state is not in
  ``cpre(Y)``); events never increase along a play, so they stabilize;
* at a state satisfying the blocked goal ``Js_j(e)`` it forces every answer
  into an *earlier* event (the state is not in ``cpre(Z_prev)``), so once the
  event is stable the system never visits ``Js_j`` again;
* otherwise it walks, by an attractor inside the states of events ``<= e``,
  towards ``Je_i`` for the assumption ``i`` in its memory, then advances
  ``i``: every assumption is visited infinitely often;
* a move the system cannot answer at all (a system dead end) is taken first.

Memory: which assumption ``i`` is pursued; the blocked goal is a function
of the state's event.  :class:`CounterStrategy` stores the reachable part
as nodes ``(state, i)`` with the move chosen there and a successor for every
legal system answer, so :func:`replay` can play it against *any* system
choice function and return how the system loses: at the start (no initial
output), by a dead end, by breaking a safety guarantee, or by a lasso on
which the environment meets all its assumptions and some goal is never met.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Mapping, Sequence

import numpy as np

from mcsynth.engines.base import InitSemantics
from mcsynth.engines.arena import Arena
from mcsynth.engines.explicit import InitCheck, Solution
from mcsynth.engines.game import Game
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import Clause, GR1Spec


__all__ = ["CounterStrategy", "Play", "counterstrategy", "replay", "play_table",
           "first_legal", "SystemChoice", "Value"]

Value = bool | int | str
# (current valuation or None at the start, the environment's inputs, the legal answers)
#   -> the system's output valuation (user-level values), or None to give up
SystemChoice = Callable[[Mapping[str, Value] | None, Mapping[str, Value],
                         Sequence[Mapping[str, Value]]], Mapping[str, Value] | None]

_INF = np.iinfo(np.int32).max


@dataclass(frozen=True, eq=False)
class CounterStrategy:
    """The environment's winning strategy on the reachable losing states."""

    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    state: np.ndarray        # (k, nvars) codes of each node's state, inputs first
    memory: np.ndarray       # (k,) assumption pursued at the node
    goal: np.ndarray         # (k,) system goal the environment blocks from the node
    move: np.ndarray         # (k, ninputs) codes of the environment's move at the node
    succ_ptr: np.ndarray     # (k+1,) successors: one per legal system answer
    succ_to: np.ndarray
    initial: np.ndarray      # nodes a play may start from
    init_fixed: tuple[str, ...]           # variables the environment fixes at the start
    init_values: tuple[int, ...]          # their codes
    semantics: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT
    reason: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.inputs + self.outputs

    @property
    def n_nodes(self) -> int:
        return int(self.state.shape[0])

    def successors(self, node: int) -> np.ndarray:
        return self.succ_to[self.succ_ptr[node]:self.succ_ptr[node + 1]]

    def valuation(self, node: int) -> dict[str, Value]:
        return {v.name: v.domain.decode(c) for v, c in zip(self.variables, self.state[node])}

    def move_valuation(self, node: int) -> dict[str, Value]:
        return {v.name: v.domain.decode(c) for v, c in zip(self.inputs, self.move[node])}


@dataclass(frozen=True)
class Play:
    """How the system lost one play against a counterstrategy.

    ``kind``: ``init`` (no acceptable initial output), ``deadlock`` (no legal
    answer to the environment's move, or the system gave up), ``safety`` (the
    answer broke ``clause``), ``liveness`` (a lasso: ``trace[loop:]`` repeats
    forever; ``blocked`` are the goals it never meets while every assumption
    holds infinitely often) or ``max_steps``.
    """

    kind: Literal["init", "deadlock", "safety", "liveness", "max_steps"]
    trace: tuple[dict[str, Value], ...]
    loop: int | None = None
    clause: Clause | None = None
    blocked: tuple[Clause, ...] = ()
    message: str = ""


# ---------------------------------------------------------------------------
# construction


def _env_advance(je: np.ndarray, mem: np.ndarray, ids: np.ndarray) -> np.ndarray:
    a = je.shape[0]
    m = mem.copy()
    live = np.ones(ids.shape[0], dtype=bool)
    for _ in range(a):
        hit = live & je[m, ids]
        if not hit.any():
            break
        m = np.where(hit, (m + 1) % a, m)
        live &= hit
    return m


class _EventPlan:
    """The environment's choices for the states of one removal event."""

    def __init__(self, ar: "Arena", sol: Solution, e: int) -> None:
        game = ar.game
        ev = sol.event
        region = ev <= e
        lower = ev < e
        here = ev == e
        goal = sol.event_goal[e]
        self.goal = goal
        all_r = ar.move_all(region)
        all_lower = ar.move_all(lower)
        dead = ~ar.move_has
        src = game.move_src()
        a = sol.je.shape[0]
        js_here = sol.js[goal]
        nm = np.diff(game.mv_ptr)
        maxdeg = int(nm.max()) if nm.size else 0
        local = np.arange(ar.m, dtype=np.int64) - np.repeat(game.mv_ptr[:-1], nm)
        self.choice = np.full((a, ar.n), -1, dtype=np.int64)
        for i in range(a):
            rank = np.full(ar.n, _INF, dtype=np.int64)
            rank[lower | (here & sol.je[i])] = 0
            level = 0
            while True:
                level += 1
                reach = ar.epre(rank < _INF) & here & (rank == _INF)
                if not reach.any():
                    break
                rank[reach] = level
            if (rank[here] == _INF).any():
                raise McsynthError("internal error: counterstrategy attractor misses a losing state")
            maxr = np.zeros(ar.m, dtype=np.int64)
            if ar.move_starts.size:
                maxr[ar.move_has] = np.maximum.reduceat(rank[ar.ans_to], ar.move_starts)
            rs = rank[src]
            prio = np.where(dead, 0, np.where(all_lower, 1, np.where(
                all_r & (maxr < rs), 2, np.where(all_r & (rs == 0), 3, 9))))
            prio = np.where(js_here[src] & (prio >= 2), 9, prio)
            keyv = prio * (maxdeg + 1) + local
            best = np.full(ar.n, -1, dtype=np.int64)
            if ar.state_starts.size:
                mins = np.minimum.reduceat(keyv, ar.state_starts)
                st = np.flatnonzero(ar.state_has)
                ok = mins < 9 * (maxdeg + 1)
                best[st[ok]] = game.mv_ptr[st[ok]] + mins[ok] % (maxdeg + 1)
            if (best[here] < 0).any():
                raise McsynthError("internal error: counterstrategy has no move at a losing state")
            self.choice[i] = best


def counterstrategy(game: Game, sol: Solution, chk: InitCheck, init: InitSemantics, *,
                    arena: Arena | None = None, deadline: float | None = None
                    ) -> CounterStrategy:
    """The environment's strategy from the losing initial choice ``chk`` (module docstring)."""
    ar = arena or Arena(game)
    n = game.n_states
    a = sol.je.shape[0]
    starts = np.asarray(chk.starts, dtype=np.int64)
    spec = game.spec
    if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        fixed = tuple(v.name for v in game.inputs)
        bx = chk.bad_x if chk.bad_x is not None else 0
        vals = tuple(int(c) for c in _decode_code(game.inputs, bx))
    elif init is InitSemantics.ONE_SIDE_INIT and spec.sys_init:
        fixed, vals = (), ()
    else:
        fixed = tuple(v.name for v in game.variables)
        vals = tuple(int(c) for c in game.state_matrix(starts[:1])[0]) if starts.size else ()
    plans: dict[int, _EventPlan] = {}
    ids: dict[int, int] = {}
    n_state: list[int] = []
    n_mem: list[int] = []
    n_move: list[int] = []
    succ: list[list[int]] = []
    todo: list[int] = []

    def node(i: int, s: int) -> int:
        kk = i * n + s
        got = ids.get(kk)
        if got is None:
            got = ids[kk] = len(n_state)
            n_state.append(s)
            n_mem.append(i)
            n_move.append(-1)
            succ.append([])
            todo.append(got)
        return got

    m0 = _env_advance(sol.je, np.zeros(starts.shape[0], dtype=np.int64), starts)
    initial = [node(int(i), int(s)) for i, s in zip(m0, starts)]
    while todo:
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeoutExpired("counterstrategy construction did not finish within the timeout")
        u = todo.pop()
        s, i = n_state[u], n_mem[u]
        e = int(sol.event[s])
        if e == _INF:
            raise McsynthError("internal error: counterstrategy reached a winning state")
        plan = plans.get(e)
        if plan is None:
            plan = plans[e] = _EventPlan(ar, sol, e)
        mv = int(plan.choice[i, s])
        n_move[u] = mv
        ts = game.ans_to[game.ans_ptr[mv]:game.ans_ptr[mv + 1]]
        if ts.size:
            mem = _env_advance(sol.je, np.full(ts.shape[0], i, dtype=np.int64), ts)
            succ[u] = [node(int(mi), int(t)) for mi, t in zip(mem, ts)]
    k = len(n_state)
    st = np.asarray(n_state, dtype=np.int64)
    state = game.state_matrix(st) if k else np.zeros((0, len(game.variables)), dtype=np.int64)
    moves = np.asarray(n_move, dtype=np.int64)
    move_cols = _decode_codes(game.inputs, game.mv_x[moves]) if k else np.zeros(
        (0, len(game.inputs)), dtype=np.int64)
    ptr = np.zeros(k + 1, dtype=np.int64)
    np.cumsum([len(x) for x in succ], out=ptr[1:])
    to = np.asarray([t for x in succ for t in x], dtype=np.int64)
    goal = np.asarray([sol.event_goal[int(sol.event[s])] for s in n_state], dtype=np.int64)
    return CounterStrategy(game.inputs, game.outputs, state, np.asarray(n_mem, dtype=np.int64),
                           goal, move_cols, ptr, to, np.asarray(initial, dtype=np.int64),
                           fixed, vals, init, chk.reason, {"events": len(plans)})


def _decode_code(vs: Sequence[Variable], code: int) -> list[int]:
    out = []
    for v in reversed(vs):
        out.append(code % v.domain.size + v.domain.lo)
        code //= v.domain.size
    return out[::-1]


def _decode_codes(vs: Sequence[Variable], codes: np.ndarray) -> np.ndarray:
    out = np.zeros((codes.shape[0], len(vs)), dtype=np.int64)
    rest = codes.copy()
    for idx in range(len(vs) - 1, -1, -1):
        s = vs[idx].domain.size
        out[:, idx] = rest % s + vs[idx].domain.lo
        rest //= s
    return out


# ---------------------------------------------------------------------------
# replay


def first_legal(current: Mapping[str, Value] | None, inputs: Mapping[str, Value],
                legal: Sequence[Mapping[str, Value]]) -> Mapping[str, Value] | None:
    """A system that always takes the first legal answer (None when there is none)."""
    return legal[0] if legal else None


def replay(cs: CounterStrategy, spec: GR1Spec, system_choice: SystemChoice = first_legal,
           *, max_steps: int = 10_000) -> Play:
    """Play ``cs`` against ``system_choice`` and return how the system loses.

    The choice function receives the current valuation (None at the start),
    the environment's inputs and the legal answers (those that satisfy the
    guarantees; it may answer anything, and an illegal answer is reported as
    a safety or init violation).  It should be memoryless -- a function of
    its arguments -- for a repeated node to prove a lasso.
    """
    vmap = {v.name: v for v in spec.variables}
    variables = cs.variables
    names = [v.name for v in variables]
    outs = cs.outputs

    def dec(row: np.ndarray) -> dict[str, Value]:
        return {v.name: v.domain.decode(c) for v, c in zip(variables, row)}

    def enc(val: Mapping[str, Value], vs: Sequence[Variable]) -> tuple[int, ...]:
        try:
            return tuple(v.domain.encode(val[v.name]) for v in vs)
        except (KeyError, ValueError) as e:
            raise McsynthError(f"replay: the system's choice {dict(val)} is not a valuation of "
                               f"{', '.join(v.name for v in vs)} ({e})") from None

    def violated(clauses: Sequence[Clause], a: Mapping[str, Any]) -> Clause | None:
        for c in clauses:
            if not bool(np.asarray(compile_formula(c.formula, vmap)(a))):
                return c
        return None

    # the start
    fixed = dict(zip(cs.init_fixed, cs.init_values))
    fixed_user = {nm: vmap[nm].domain.decode(c) for nm, c in fixed.items()}
    free = [v for v in variables if v.name not in fixed]
    legal0 = [cs.initial[i] for i in range(cs.initial.shape[0])]
    legal0_vals = [{v.name: dec(cs.state[u])[v.name] for v in free} for u in legal0]
    if free:
        pick = system_choice(None, fixed_user, legal0_vals)
        if pick is None:
            why = ("no valuation of " + ", ".join(v.name for v in free) + " satisfies sys_init"
                   if not legal0 else "the system chose no initial valuation")
            return Play("init", (dict(fixed_user),), message=why)
        start = dict(fixed_user)
        start.update({v.name: pick[v.name] for v in free if v.name in pick})
    else:
        start = dict(fixed_user)
    codes = dict(zip(names, enc(start, variables)))
    bad = violated(spec.sys_init, codes)
    if bad is not None:
        return Play("init", (start,), clause=bad,
                    message=f"the initial state breaks the initial guarantee {bad.describe()}")
    target = tuple(codes[nm] for nm in names)
    node = next((int(u) for u in legal0 if tuple(int(c) for c in cs.state[u]) == target), None)
    if node is None:
        raise McsynthError("replay: the initial state is not covered by the counterstrategy")
    trace: list[dict[str, Value]] = []
    seen: dict[int, int] = {}
    for step in range(max_steps):
        if node in seen:
            loop = seen[node]
            blocked = tuple(c for c in spec.sys_justice
                            if not any(_holds(c, spec, trace[t]) for t in range(loop, len(trace))))
            goals = ", ".join(c.describe() for c in blocked) or "(none)"
            return Play("liveness", tuple(trace), loop, blocked[0] if blocked else None, blocked,
                        f"the play repeats from step {loop}; the goals never met on the loop: "
                        f"{goals}")
        seen[node] = step
        cur = dec(cs.state[node])
        trace.append(cur)
        xin = cs.move_valuation(node)
        succ = cs.successors(node)
        legal = [{v.name: cs.valuation(int(t))[v.name] for v in outs} for t in succ]
        answer = system_choice(cur, xin, legal)
        if answer is None:
            trace.append(dict(xin))
            why = ("the system has no legal answer to the environment's move" if not legal
                   else "the system gave up")
            return Play("deadlock", tuple(trace), message=why)
        nxt = dict(xin)
        nxt.update({v.name: answer[v.name] for v in outs if v.name in answer})
        ncodes = dict(zip(names, enc(nxt, variables)))
        a: dict[str, Any] = {nm: codes_of(cur, vmap)[nm] for nm in names}
        a.update({key(nm, True): c for nm, c in ncodes.items()})
        bad = violated(spec.sys_safety, a)
        if bad is not None:
            trace.append(nxt)
            return Play("safety", tuple(trace), clause=bad,
                        message=f"the answer at step {step} breaks the safety guarantee "
                                f"{bad.describe()}")
        target = tuple(ncodes[nm] for nm in names)
        node = next((int(t) for t in succ if tuple(int(c) for c in cs.state[t]) == target), -1)
        if node < 0:
            raise McsynthError("replay: a legal answer the counterstrategy does not cover")
    return Play("max_steps", tuple(trace), message=f"no loss within {max_steps} steps")


def codes_of(val: Mapping[str, Value], vmap: Mapping[str, Variable]) -> dict[str, int]:
    return {nm: vmap[nm].domain.encode(v) for nm, v in val.items()}


def _holds(c: Clause, spec: GR1Spec, val: Mapping[str, Value]) -> bool:
    vmap = {v.name: v for v in spec.variables}
    return bool(np.asarray(compile_formula(c.formula, vmap)(codes_of(val, vmap))))


def play_table(play: Play, variables: Sequence[Variable]) -> str:
    """The play as a step-aligned text table; ``*`` marks the first step of the loop."""
    names = [v.name for v in variables]
    head = ["step"] + names
    rows = []
    for t, val in enumerate(play.trace):
        mark = "*" if play.loop is not None and t == play.loop else ""
        rows.append([f"{t}{mark}"] + [_show(val.get(nm, "")) for nm in names])
    width = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h)
             for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, width))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, width)) for r in rows]
    if play.loop is not None:
        lines.append(f"(* the play loops back to step {play.loop} forever)")
    return "\n".join(lines)


def _show(v: Any) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)
