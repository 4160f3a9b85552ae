"""Bounded synthesis: the smallest Mealy machine with at most ``k`` nodes.

Following Finkbeiner and Schewe, *Bounded synthesis*, STTT 15(5-6) 2013,
the existence of an implementation of bounded size is a satisfiability
problem: the machine and a *valid annotation* of its closed loop are
guessed together.  The machine is sought directly in the gr1c layout of
:class:`~mcsynth.strategy.mealy.Mealy`: ``n`` nodes, each carrying a full
valuation ``s_v``; for each node ``v`` and each input valuation ``a`` that
env_safety allows from ``s_v``, exactly one successor ``w`` (a one-hot
selector) whose input part is ``a`` and whose move satisfies sys_safety.
The input valuations are tabulated, as bounded synthesis tabulates the
implementation's transition function.

The GR(1) condition ``/\\_i GF Je_i -> /\\_j GF Js_j`` on the closed loop
becomes, per system goal ``j``, a bounded counter (rank) ``r_j(v) in 0..n``
and an assumption index ``e_j(v)``: on every edge ``v -> w`` leaving a node
outside ``Js_j`` the pair ``(r_j, e_j)`` decreases lexicographically, or
stays equal while ``v`` is outside ``Je_{e_j(v)}``.  A cycle that avoids
``Js_j`` then keeps the pair constant and avoids one ``Je_i`` (soundness);
conversely ranking the strongly connected components of the closed loop
minus ``Js_j`` in topological order, each labelled with an assumption it
misses, is a valid annotation with ranks ``<= n`` (completeness) -- the
ranking argument of the GR(1) fixpoint (Bloem et al., JCSS 2012, Sec. 5)
turned into a certificate.

:func:`bounded_synthesis` tries ``n = 1, 2, ...`` up to a bound; the first
satisfiable ``n`` gives the smallest machine.  Reaching the bound is
UNKNOWN: bounded synthesis cannot prove unrealizability.
"""

from __future__ import annotations

import itertools
import time
from typing import Any, Sequence

from mcsynth.engines.base import InitSemantics, Progress, Result, Status
from mcsynth.engines.backends import make_encoder
from mcsynth.engines.encoding import Codes, Encoder, Terms, all_models
from mcsynth.engines.support import Deadline, check_domains, verified_for_init
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.ast import Name, Op, conj
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.evaluate import key
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["bounded_synthesis", "machine_of_size", "MAX_INPUT_VALUATIONS"]

# the transition function is tabulated over input valuations
MAX_INPUT_VALUATIONS = 1 << 12


def _one_hot(e: Encoder, n: int, guard: Any) -> list[Any]:
    """``n`` selector flags, exactly one true when ``guard`` holds."""
    sel = [e.flag() for _ in range(n)]
    e.assert_under(guard, e.or_(sel))
    for a, b in itertools.combinations(sel, 2):
        e.assert_under(e.true, e.or_([e.not_(a), e.not_(b)]))
    return sel


def _lex_step(e: Encoder, rv: Any, ev: Any, rw: Any, ew: Any, out_of_je: Any) -> Any:
    """``(rw, ew) < (rv, ev)``, or equal while the source is outside its assumption."""
    names = {"rv": rv, "ev": ev, "rw": rw, "ew": ew}
    r_v, e_v, r_w, e_w = (Name(n) for n in ("rv", "ev", "rw", "ew"))
    strict = Op("|", (Op("<", (r_w, r_v)), Op("&", (Op("=", (r_w, r_v)), Op("<", (e_w, e_v))))))
    equal = Op("&", (Op("=", (r_w, r_v)), Op("=", (e_w, e_v))))
    return e.or_([e.formula(strict, names), e.and_([e.formula(equal, names), out_of_je])])


def machine_of_size(spec: GR1Spec, n: int, *, init: InitSemantics, backend: str = "sat",
                    deadline: Deadline | None = None) -> Mealy | None:
    """A Mealy machine with ``n`` nodes satisfying ``spec`` (module docstring), or None."""
    deadline = deadline or Deadline(None)
    ins, outs, vs = spec.inputs, spec.outputs, spec.variables
    grid = list(itertools.product(*[list(v.domain.codes()) for v in ins]))
    if len(grid) > MAX_INPUT_VALUATIONS:
        raise McsynthError(f"bounded synthesis tabulates the input valuations; {spec.name} has "
                           f"{len(grid)} (more than {MAX_INPUT_VALUATIONS})")
    env_init = conj([c.formula for c in spec.env_init])
    sys_init = conj([c.formula for c in spec.sys_init])
    scratch = make_encoder(spec, backend)
    one_side_sys = init is InitSemantics.ONE_SIDE_INIT and bool(spec.sys_init)
    if init is InitSemantics.ONE_SIDE_INIT and spec.env_init and spec.sys_init:
        raise McsynthError("ONE_SIDE_INIT needs env_init or sys_init to be empty; both are given")
    if one_side_sys:
        starts: list[Codes] = []
    elif init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        starts = all_models(scratch, ins, lambda t: scratch.formula(env_init, t), deadline)
    else:
        f = env_init if init is InitSemantics.ONE_SIDE_INIT else conj([env_init, sys_init])
        starts = all_models(scratch, vs, lambda t: scratch.formula(f, t), deadline)
    if not one_side_sys and not starts:
        # vacuous: no run starts, the machine without nodes satisfies the spec
        return Mealy.from_lists(ins, outs, [], [], [], [],
                                meta={"engine": f"bounded-synthesis-{backend}", "bound": 0})
    e = make_encoder(spec, backend)
    rho_e = conj([c.formula for c in spec.env_safety])
    rho_s = conj([c.formula for c in spec.sys_safety])
    je = [c.formula for c in spec.env_justice]
    js = [c.formula for c in spec.sys_justice]
    nodes: list[Terms] = []
    for _ in range(n):
        t, ok = e.fresh(vs)
        e.assert_under(e.true, ok)
        nodes.append(t)
    rvar = Variable("_rank", Domain.int_range(0, n), "sys")
    evar = Variable("_assumption", Domain.int_range(0, max(len(je), 1) - 1), "sys")
    ranks: list[list[Any]] = []      # [goal][node]
    eidx: list[list[Any]] = []
    js_at: list[list[Any]] = []
    out_je: list[list[Any]] = []     # [goal][node]: node outside Je_{e_j(node)}
    for g in js:
        rs, es, jl, oj = [], [], [], []
        for v in range(n):
            r_t, r_ok = e.fresh([rvar])
            e_t, e_ok = e.fresh([evar])
            e.assert_under(e.true, e.and_([r_ok, e_ok]))
            rs.append(r_t[rvar.name])
            es.append(e_t[evar.name])
            jl.append(e.formula(g, dict(nodes[v])))
            if je:
                oj.append(e.or_([e.and_([e.equals(evar, e_t[evar.name], i),
                                         e.not_(e.formula(f, dict(nodes[v])))])
                                 for i, f in enumerate(je)]))
            else:
                oj.append(e.false)
        ranks.append(rs)
        eidx.append(es)
        js_at.append(jl)
        out_je.append(oj)
    selectors: dict[tuple[int, int], list[Any]] = {}
    allowed_at: dict[tuple[int, int], Any] = {}
    for v in range(n):
        deadline.check()
        for ai, a in enumerate(grid):
            xa = e.const(ins, a)
            env_va = dict(nodes[v])
            env_va.update({key(x.name, True): xa[x.name] for x in ins})
            allowed = e.formula(rho_e, env_va)
            sel = _one_hot(e, n, allowed)
            selectors[(v, ai)] = sel
            allowed_at[(v, ai)] = allowed
            for w in range(n):
                edge = e.and_([allowed, sel[w]])
                env_vw = dict(nodes[v])
                env_vw.update({key(x.name, True): nodes[w][x.name] for x in vs})
                need = [e.and_([e.equals(x, nodes[w][x.name], c) for x, c in zip(ins, a)]),
                        e.formula(rho_s, env_vw)]
                for gi in range(len(js)):
                    need.append(e.or_([js_at[gi][v], _lex_step(
                        e, ranks[gi][v], eidx[gi][v], ranks[gi][w], eidx[gi][w],
                        out_je[gi][v])]))
                e.assert_under(edge, e.and_(need))
    # initial nodes
    initial: list[list[Any]] = []

    def same(v: int, s: Codes, over: Sequence[Variable]) -> Any:
        return e.and_([e.equals(x, nodes[v][x.name], c) for x, c in zip(over, s)])

    if one_side_sys:
        e.assert_under(e.true, e.formula(sys_init, dict(nodes[0])))
        initial.append([e.true] + [e.false] * (n - 1))
    for s0 in starts:
        sel = _one_hot(e, n, e.true)
        for v in range(n):
            if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
                e.assert_under(sel[v], e.and_([same(v, s0, ins),
                                               e.formula(sys_init, dict(nodes[v]))]))
            else:
                e.assert_under(sel[v], same(v, s0, vs))
        initial.append(sel)
    _break_symmetry(e, n, len(grid), selectors, initial, allowed_at)
    deadline.check()
    if not e.solve([]):
        return None
    states = [[e.value(x, nodes[v][x.name]) for x in vs] for v in range(n)]
    def on(lit: Any) -> bool:
        return _truth(e, lit)

    start = sorted({next(v for v in range(n) if on(sel[v])) for sel in initial})
    succ: list[list[int]] = []
    for v in range(n):
        row = []
        for ai, a in enumerate(grid):
            for w, lit in enumerate(selectors[(v, ai)]):
                if on(lit) and _allowed(spec, states[v], a):
                    row.append(w)
                    break
        succ.append(row)
    # keep the reachable part only
    seen: dict[int, int] = {}
    order: list[int] = []
    stack = list(start)
    while stack:
        v = stack.pop()
        if v in seen:
            continue
        seen[v] = len(order)
        order.append(v)
        stack.extend(succ[v])
    return Mealy.from_lists(
        ins, outs, [states[v] for v in order], [0] * len(order), [seen[v] for v in start],
        [[seen[w] for w in succ[v]] for v in order],
        meta={"engine": f"bounded-synthesis-{backend}", "bound": n})


def _break_symmetry(e: Encoder, n: int, na: int, selectors: dict[tuple[int, int], list[Any]],
                    initial: list[list[Any]], allowed_at: dict[tuple[int, int], Any]) -> None:
    """Number the nodes in breadth-first order (Heule and Verwer, *Exact DFA identification
    using SAT solvers*, ICGI 2010): each node's least predecessor -- ``-1`` for an initial
    node -- comes before it, and least predecessors never decrease.  Renaming nodes
    preserves every other constraint, so this removes ``n!`` symmetric copies only."""
    # t[u][v]: an edge u -> v, u = -1 standing for "initial"
    t: dict[tuple[int, int], Any] = {}
    for v in range(n):
        t[(-1, v)] = e.or_([sel[v] for sel in initial])
        for u in range(n):
            t[(u, v)] = e.or_([e.and_([allowed_at[(u, a)], selectors[(u, a)][v]])
                               for a in range(na)])
    parent: dict[tuple[int, int], Any] = {}
    for v in range(n):
        earlier: list[Any] = []
        for u in range(-1, n):
            parent[(u, v)] = e.and_([t[(u, v)]] + [e.not_(x) for x in earlier])
            earlier.append(t[(u, v)])
        # unreachable nodes are useless; a reachable node's least predecessor precedes it
        e.assert_under(e.true, e.or_([parent[(u, v)] for u in range(-1, v)]))
    for v in range(n - 1):
        for u in range(-1, n):
            for u2 in range(-1, u):
                e.assert_under(parent[(u, v)], e.not_(parent[(u2, v + 1)]))


def _truth(e: Encoder, lit: Any) -> bool:
    flag = Variable("_flag", Domain.boolean(), "sys")
    return bool(e.value(flag, lit))


def _allowed(spec: GR1Spec, state: list[int], a: Codes) -> bool:
    from mcsynth.logic.evaluate import compile_formula
    vmap = {v.name: v for v in spec.variables}
    env = {v.name: c for v, c in zip(spec.variables, state)}
    env.update({key(x.name, True): c for x, c in zip(spec.inputs, a)})
    return bool(compile_formula(conj([c.formula for c in spec.env_safety]), vmap)(env))


def bounded_synthesis(spec: GR1Spec, max_states: int, *,
                      init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                      backend: str = "sat", timeout: float | None = None,
                      progress: Progress | None = None, engine: str = "sat",
                      min_states: int = 1) -> Result:
    """The smallest verified machine with ``min_states..max_states`` nodes, else UNKNOWN."""
    t0 = time.perf_counter()
    check_domains(spec, engine)
    deadline = Deadline(timeout, "bounded synthesis")
    try:
        for n in range(max(min_states, 1), max_states + 1):
            if progress is not None:
                progress(n, max_states, "bounded synthesis: machine size")
            m = machine_of_size(spec, n, init=init, backend=backend, deadline=deadline)
            if m is not None:
                m = verified_for_init(m, spec, init, engine)
                return Result(Status.REALIZABLE, engine, strategy=m,
                              stats={"strategy_states": m.n_nodes, "bound": n,
                                     "seconds": time.perf_counter() - t0,
                                     "method": "bounded synthesis"})
    except TimeoutExpired as ex:
        return Result(Status.UNKNOWN, engine, reason=ex.message,
                      stats={"seconds": time.perf_counter() - t0, "timeout": timeout})
    return Result(Status.UNKNOWN, engine,
                  reason=f"no Mealy machine with at most {max_states} states satisfies the spec "
                         f"(bounded synthesis cannot prove unrealizability)",
                  stats={"seconds": time.perf_counter() - t0, "bound": max_states,
                         "method": "bounded synthesis"})
