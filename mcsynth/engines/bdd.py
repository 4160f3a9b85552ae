"""The ``bdd`` engine: the symbolic GR(1) fixpoint on binary decision diagrams.

Follows gr1c and slugs: every variable is bit-blasted (``name.k`` and its
next copy ``name.k'``, interleaved), unused codes of a domain are excluded
by a domain constraint, and the winning region is the triple fixpoint of
Piterman, Pnueli and Sa'ar as written by Bloem, Jobstmann, Piterman,
Pnueli and Sa'ar, *Synthesis of Reactive(1) Designs*, JCSS 78(3) 2012,
eq. (3)::

    Z = nu Z. /\\_j mu Y. \\/_i nu X. (Js_j & cpre(Z)) | cpre(Y) | (!Je_i & cpre(X))

with ``cpre(S) = forall x'. rho_e -> exists y'. rho_s & S'``.  The
intermediate ``Y_j^r`` and ``X_j^{r,i}`` of the last outer iteration are
kept so that a strategy can be read off (JCSS 2012, Sec. 5): in mode ``j``
a state in ``Js_j`` moves anywhere in ``Z`` and the mode advances; otherwise
it moves to a lower rank ``r`` if it can, else stays inside ``X_j^{r,i}``
for the least ``i``.  The strategy's reachable states are enumerated
concretely from the BDDs into a :class:`~mcsynth.strategy.mealy.Mealy`.

Backend: ``dd.cudd`` when importable, else the pure-Python ``dd.autoref``.
This engine is kept for comparison with the explicit default.
"""

from __future__ import annotations

import importlib
import time
from typing import Any, Sequence

from mcsynth.engines.base import InitSemantics, Progress, Result, Status
from mcsynth.engines.bitblast import Compiler, Term, VarBits, bits_needed, make_var_bits
from mcsynth import limits as mcs_limits
from mcsynth.engines.support import (ENUMERATED_VALUES, Deadline, available_backends,
                                     check_domains, verified_for_init)
from mcsynth.limits import LimitExceeded
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["BddEngine", "ENGINE", "SymbolicGame", "bdd_backend"]


def bdd_backend(prefer: str | None = None) -> Any:
    """The ``dd`` BDD class: CUDD when importable, else ``dd.autoref``."""
    order = [prefer] if prefer else ["cudd", "autoref"]
    for name in order:
        try:
            if name == "cudd":
                import dd.cudd as mod
            elif name == "autoref":
                import dd.autoref as mod  # type: ignore[no-redef]
            else:
                break
            return mod.BDD
        except ImportError:
            continue
    have = ", ".join(available_backends()) or "none"
    raise McsynthError(f'engine "bdd" needs the package dd (dd.cudd or dd.autoref), which is not '
                       f"installed; the available backends are: {have}")


class _BddAlg:
    """:class:`~mcsynth.engines.bitblast.BoolAlg` on ``dd`` nodes."""

    def __init__(self, bdd: Any) -> None:
        self.bdd = bdd

    @property
    def true(self) -> Any:
        return self.bdd.true

    @property
    def false(self) -> Any:
        return self.bdd.false

    def and_(self, xs: Sequence[Any]) -> Any:
        out = self.bdd.true
        for x in xs:
            out = out & x
        return out

    def or_(self, xs: Sequence[Any]) -> Any:
        out = self.bdd.false
        for x in xs:
            out = out | x
        return out

    def not_(self, a: Any) -> Any:
        return ~a

    def iff(self, a: Any, b: Any) -> Any:
        return (a & b) | (~a & ~b)

    def ite(self, c: Any, a: Any, b: Any) -> Any:
        return self.bdd.ite(c, a, b)


class SymbolicGame:
    """A GR(1) spec as BDDs: initial sets, transition relations, goals, cpre."""

    def __init__(self, spec: GR1Spec, backend: str | None = None) -> None:
        self.spec = spec
        cls = bdd_backend(backend)
        self.bdd = cls()
        self._mod = importlib.import_module(cls.__module__)
        self._rho: Any = None
        self.inputs = spec.inputs
        self.outputs = spec.outputs
        self.vmap = {v.name: v for v in spec.variables}
        names: list[str] = []
        self.bit_names: dict[tuple[str, bool], list[str]] = {}
        for v in spec.variables:
            w = max(bits_needed(v.domain), 1) if v.domain.is_bool else bits_needed(v.domain)
            cur = [f"{v.name}.{k}" for k in range(w)]
            nxt = [f"{v.name}.{k}'" for k in range(w)]
            self.bit_names[(v.name, False)] = cur
            self.bit_names[(v.name, True)] = nxt
            for a, b in zip(cur, nxt):
                names += [a, b]
        if names:
            self.bdd.declare(*names)
        alg = _BddAlg(self.bdd)
        self.alg = alg
        self.vb: dict[tuple[str, bool], VarBits[Any]] = {}
        env: dict[str, Term] = {}
        for v in spec.variables:
            for primed in (False, True):
                bits = [self.bdd.var(n) for n in self.bit_names[(v.name, primed)]]
                vb = make_var_bits(alg, v, bits)
                self.vb[(v.name, primed)] = vb
                env[v.name + ("'" if primed else "")] = vb.term()
        comp = Compiler(alg, self.vmap)

        def conj(clauses: tuple[Clause, ...]) -> Any:
            return alg.and_([comp.formula(c.formula, env) for c in clauses])

        def dom(vs: tuple[Variable, ...], primed: bool) -> Any:
            return alg.and_([self.vb[(v.name, primed)].domain_ok for v in vs])

        self.dom_x, self.dom_y = dom(self.inputs, False), dom(self.outputs, False)
        self.dom = self.dom_x & self.dom_y
        self.dom_xp, self.dom_yp = dom(self.inputs, True), dom(self.outputs, True)
        self.env_init = conj(spec.env_init) & self.dom_x
        self.sys_init = conj(spec.sys_init) & self.dom
        self.rho_e = conj(spec.env_safety) & self.dom_xp & self.dom
        self.rho_s = conj(spec.sys_safety) & self.dom_yp & self.dom
        self.je = [comp.formula(c.formula, env) & self.dom for c in spec.env_justice] or [self.dom]
        self.js = [comp.formula(c.formula, env) & self.dom for c in spec.sys_justice] or [self.dom]
        self.xp = [n for v in self.inputs for n in self.bit_names[(v.name, True)]]
        self.yp = [n for v in self.outputs for n in self.bit_names[(v.name, True)]]
        self.x = [n for v in self.inputs for n in self.bit_names[(v.name, False)]]
        self.y = [n for v in self.outputs for n in self.bit_names[(v.name, False)]]
        self.to_next = {n: n + "'" for n in self.x + self.y}
        self.to_cur = {n + "'": n for n in self.x + self.y}

    def and_exists(self, u: Any, v: Any, qvars: Sequence[str]) -> Any:
        """``exists qvars. u & v`` -- CUDD's relational product, which quantifies
        while it conjoins and never builds ``u & v`` whole."""
        if not qvars:
            return u & v
        fn = getattr(self._mod, "and_exists", None)
        if fn is not None:
            return fn(u, v, set(qvars))
        return self.bdd.exist(list(qvars), u & v)

    def reachable(self, start: Any, deadline: Deadline, budget: float | None = None) -> Any:
        """States reachable from ``start`` by env-move-then-sys-answer steps (forward image).

        ``None`` when ``budget`` seconds (if given) run out first.
        """
        qvars = self.x + self.y
        t0 = time.perf_counter()
        if self._rho is None:
            self._rho = self.rho_e & self.rho_s
        reach = frontier = start
        while frontier != self.bdd.false:
            deadline.check()
            if budget is not None and time.perf_counter() - t0 > budget:
                return None
            post = self.unprime(self.and_exists(self._rho, frontier, qvars))
            frontier = post & ~reach
            reach = reach | frontier
        return reach

    def count(self, u: Any) -> int:
        n = len(self.x) + len(self.y)
        return int(self.bdd.count(u, nvars=n)) if n else int(u == self.bdd.true)

    def prime(self, u: Any) -> Any:
        return self.bdd.let(self.to_next, u) if self.to_next else u

    def unprime(self, u: Any) -> Any:
        return self.bdd.let(self.to_cur, u) if self.to_cur else u

    def cpre(self, z: Any) -> Any:
        """States from which, for every env move, some sys answer lands in ``z``."""
        sys_ok = self.and_exists(self.rho_s, self.prime(z), self.yp)
        stuck = self.and_exists(self.rho_e, ~sys_ok, self.xp)
        return self.dom & ~stuck

    # -- concrete states <-> bits
    def cube(self, vs: tuple[Variable, ...], codes: Sequence[int], primed: bool) -> dict[str, bool]:
        out: dict[str, bool] = {}
        for v, c in zip(vs, codes):
            off = int(c) - v.domain.lo
            for k, n in enumerate(self.bit_names[(v.name, primed)]):
                out[n] = bool((off >> k) & 1)
        return out

    def decode(self, vs: tuple[Variable, ...], model: dict[str, bool],
               primed: bool) -> tuple[int, ...]:
        codes = []
        for v in vs:
            off = 0
            for k, n in enumerate(self.bit_names[(v.name, primed)]):
                if model.get(n, False):
                    off |= 1 << k
            codes.append(v.domain.lo + off)
        return tuple(codes)

    def restrict(self, u: Any, assignment: dict[str, bool]) -> Any:
        return self.bdd.let(assignment, u) if assignment else u


def _few_starts(g: SymbolicGame) -> None:
    """Refuse a strategy with more initial input valuations than can be listed.

    gr1c's semantics give the strategy one initial node per initial input
    valuation; their number is counted on the BDD before any is listed.
    """
    n = int(g.bdd.count(g.env_init, nvars=len(g.x))) if g.x else 1
    if n > ENUMERATED_VALUES:
        widest = max(g.inputs, key=lambda v: v.domain.size)
        raise LimitExceeded(
            f"the strategy would need one initial node for each of {n:,} initial input "
            f"valuations (input {widest.name} has {widest.domain.size:,} values), more than "
            f"the {ENUMERATED_VALUES:,} a strategy can list; an env_init assumption that "
            f"fixes the inputs avoids it")


def solve_gr1(g: SymbolicGame, deadline: Deadline,
              progress: Progress | None = None
              ) -> tuple[Any, list[list[Any]], list[list[list[Any]]]]:
    """``Z``, ``Y[j][r]`` and ``X[j][r][i]`` of JCSS 2012 eq. (3), last outer iteration."""
    z = g.dom
    it = 0
    while True:
        it += 1
        z_old = z
        ys: list[list[Any]] = []
        xs: list[list[list[Any]]] = []
        for j, js in enumerate(g.js):
            start_goal = js & g.cpre(z)
            y = g.bdd.false
            ylist: list[Any] = []
            xlist: list[list[Any]] = []
            while True:
                deadline.check()
                start = start_goal | g.cpre(y)
                y_new = g.bdd.false
                xr: list[Any] = []
                for je in g.je:
                    x = z
                    while True:
                        x_new = start | (~je & g.cpre(x))
                        if x_new == x:
                            break
                        x = x_new
                    xr.append(x)
                    y_new = y_new | x
                if y_new == y:
                    break
                y = y_new
                ylist.append(y)
                xlist.append(xr)
            ys.append(ylist)
            xs.append(xlist)
            z = y
        if progress is not None:
            progress(it, None, "bdd fixpoint iterations")
        if z == z_old:
            return z, ys, xs


def _initial_states(g: SymbolicGame, z: Any, init: InitSemantics
                    ) -> tuple[bool, list[tuple[int, ...]], str]:
    """Realizability under ``init`` and the initial full states the strategy starts from."""
    bdd = g.bdd
    ins, outs = g.inputs, g.outputs
    if init is InitSemantics.ONE_SIDE_INIT and g.spec.env_init and g.spec.sys_init:
        raise McsynthError("ONE_SIDE_INIT needs env_init or sys_init to be empty; "
                           "both are given")
    if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        good = g.sys_init & z
        good_x = bdd.exist(g.y, good) if g.y else good
        bad = g.env_init & ~good_x
        if bad != bdd.false:
            return False, [], "some initial input valuation has no winning initial output"
        _few_starts(g)
        states = []
        for i, m in enumerate(bdd.pick_iter(g.env_init, care_vars=g.x)):
            if not i & 1023:
                mcs_limits.check("bdd synthesis: initial states")
            xs = g.decode(ins, m, False)
            choice = g.restrict(good, g.cube(ins, xs, False))
            pick = bdd.pick(choice, care_vars=g.y) if g.y else {}
            states.append(xs + g.decode(outs, pick, False))
        return True, states, ""
    if init is InitSemantics.ONE_SIDE_INIT and g.spec.sys_init:
        # gr1c: a nonempty SYSINIT alone is quantified existentially
        good = g.sys_init & z
        if good == bdd.false:
            return False, [], ("sys_init is unsatisfiable" if g.sys_init == bdd.false else
                               "no state satisfying sys_init is winning")
        m = bdd.pick(good, care_vars=g.x + g.y)
        return True, [g.decode(ins, m, False) + g.decode(outs, m, False)], ""
    both = g.env_init & g.dom if init is InitSemantics.ONE_SIDE_INIT else g.env_init & g.sys_init
    if (both & ~z) != bdd.false:
        return False, [], "some initial state is losing for the system"
    states = [g.decode(ins, m, False) + g.decode(outs, m, False)
              for m in bdd.pick_iter(both, care_vars=g.x + g.y)]
    return True, states, ""


def extract(g: SymbolicGame, z: Any, ys: list[list[Any]], xs: list[list[list[Any]]],
            starts: list[tuple[int, ...]], deadline: Deadline) -> Mealy:
    """Enumerate the reachable part of the JCSS 2012 Sec. 5 strategy into a Mealy machine."""
    bdd = g.bdd
    ins, outs = g.inputs, g.outputs
    k = len(ins)
    n_goals = len(g.js)
    ids: dict[tuple[tuple[int, ...], int], int] = {}
    states: list[tuple[int, ...]] = []
    modes: list[int] = []
    succ: list[list[int]] = []
    ranks: list[int] = []

    def node(s: tuple[int, ...], j: int) -> int:
        # goals met on arrival advance the mode at once (at most one round of goals), so
        # (s, j) and (s, j + 1) are not both created for a state that meets goal j
        cube = g.cube(ins, s[:k], False) | g.cube(outs, s[k:], False)
        for _ in range(n_goals - 1):
            if g.restrict(g.js[j], cube) != bdd.true:
                break
            j = (j + 1) % n_goals
        key = (s, j)
        i = ids.get(key)
        if i is None:
            i = ids[key] = len(states)
            states.append(s)
            modes.append(j)
            succ.append([])
            ranks.append(-1)
            todo.append(i)
        return i

    todo: list[int] = []
    initial = [node(s, 0) for s in starts]
    zp = g.prime(z)
    while todo:
        deadline.check()
        i = todo.pop()
        s, j = states[i], modes[i]
        cube = g.cube(ins, s[:k], False) | g.cube(outs, s[k:], False)
        if g.restrict(g.js[j], cube) == bdd.true:
            targets = [zp]
            nxt = (j + 1) % n_goals
        else:
            r = next(r for r, y in enumerate(ys[j]) if g.restrict(y, cube) == bdd.true)
            ranks[i] = r
            xi = next(x for x in xs[j][r] if g.restrict(x, cube) == bdd.true)
            targets = ([g.prime(ys[j][r - 1])] if r > 0 else []) + [g.prime(xi)]
            nxt = j
        env_moves = g.restrict(g.rho_e, cube)
        sys_here = g.restrict(g.rho_s, cube)
        for m in bdd.pick_iter(env_moves, care_vars=g.xp):
            xnext = g.decode(ins, m, True)
            mx = g.cube(ins, xnext, True)
            answers = g.restrict(sys_here, mx)
            for t in targets:
                choice = answers & g.restrict(t, mx)
                if choice != bdd.false:
                    succ[i].append(node(xnext + _least_answer(g, choice), nxt))
                    break
            else:
                raise McsynthError("internal error: bdd strategy has no move from a winning state")
    return Mealy.from_lists(ins, outs, [list(s) for s in states], modes, initial, succ, ranks,
                            meta={"engine": "bdd"})


def _least_answer(g: SymbolicGame, choice: Any, limit: int = 256) -> tuple[int, ...]:
    """The smallest output codes among the allowed answers: reusing the same answers keeps
    the machine small for minimization (as the explicit engine's tie-break does)."""
    if not g.yp:
        return ()
    if g.bdd.count(choice, nvars=len(g.yp)) > limit:
        return g.decode(g.outputs, g.bdd.pick(choice, care_vars=g.yp), True)
    return min(g.decode(g.outputs, m, True) for m in g.bdd.pick_iter(choice, care_vars=g.yp))


# construction + fixpoint seconds under which the reachable states are counted by default
_COUNT_BELOW = 0.5


class BddEngine:
    """Symbolic GR(1) synthesis with ``dd`` (see module docstring)."""

    name = "bdd"

    def __init__(self, backend: str | None = None, count_states: bool | None = None,
                 reduce: bool = True) -> None:
        self.backend = backend
        # solve without the outputs nobody reads (mcsynth.engines.reduce), then lift
        self.reduce = reduce
        # the reachable-state count is a statistic: None counts it for small specs only
        self.count_states = count_states

    def synthesize(self, spec: GR1Spec, *,
                   init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                   strategy: bool = True, timeout: float | None = None,
                   progress: Progress | None = None) -> Result:
        t0 = time.perf_counter()
        check_domains(spec, self.name)
        try:
            return self._synthesize(spec, init, strategy, Deadline(timeout, "bdd synthesis"),
                                    progress)
        except TimeoutExpired as e:
            return Result(Status.UNKNOWN, self.name, reason=e.message,
                          stats={"seconds": time.perf_counter() - t0, "timeout": timeout})

    def _synthesize(self, spec: GR1Spec, init: InitSemantics, strategy: bool, deadline: Deadline,
                    progress: Progress | None) -> Result:
        if self.reduce and init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
            from mcsynth.engines.reduce import reduce_spec
            red = reduce_spec(spec)
            if red is not None:
                got = self._solve(red.spec, spec, init, strategy, deadline, progress, red)
                if got is not None:
                    return got
        got = self._solve(spec, spec, init, strategy, deadline, progress, None)
        assert got is not None
        return got

    def _solve(self, spec: GR1Spec, original: GR1Spec, init: InitSemantics, strategy: bool,
               deadline: Deadline, progress: Progress | None, red: Any) -> Result | None:
        """Solve ``spec``; with ``red`` (a :class:`~mcsynth.engines.reduce.Reduction` of
        ``original``) lift the strategy back, or return None when it does not lift.

        The reduced spec only drops guarantees, so its UNREALIZABLE is final; a
        lifted strategy is verified against ``original``, never trusted.
        """
        t0 = deadline.start
        g = SymbolicGame(spec, self.backend)
        t1 = time.perf_counter()
        z, ys, xs = solve_gr1(g, deadline, progress)
        t2 = time.perf_counter()
        ok, starts, why = _initial_states(g, z, init)
        if ok and not starts:
            why = "vacuous: there is no initial state, so every strategy satisfies the spec"
        stats: dict[str, Any] = {
            "backend": type(g.bdd).__module__,
            "bdd_nodes": len(g.bdd),
            "winning_states": g.count(z),
            "construction_seconds": t1 - t0,
            "fixpoint_seconds": t2 - t1,
        }
        roots = g.env_init & g.sys_init
        if init is InitSemantics.ONE_SIDE_INIT:
            roots = g.sys_init if spec.sys_init else g.env_init & g.dom
        # the states explicit enumeration would visit, for comparison of sizes
        # (a statistic only: the forward images of a holistic spec can cost far more
        # than its fixpoint, so they get a budget of their own and are dropped past it)
        count = self.count_states if self.count_states is not None else t2 - t0 < _COUNT_BELOW
        reach = g.reachable(roots, deadline, budget=max(1.0, 2.0 * (t2 - t0))) if count else None
        if reach is not None:
            stats["states"] = g.count(reach)
        if not ok:
            stats["seconds"] = time.perf_counter() - t0
            return Result(Status.UNREALIZABLE, self.name, stats=stats, reason=why)
        mealy = None
        # a reduced spec's REALIZABLE holds only once its strategy lifts and verifies
        if strategy or red is not None:
            from mcsynth.strategy.minimize import minimize
            t3 = time.perf_counter()
            raw = extract(g, z, ys, xs, starts, deadline)
            if red is not None:
                raw = red.lift(raw)
                if raw is None:
                    return None
                stats["reduced_outputs"] = list(red.names)
            t4 = time.perf_counter()
            stats["extraction_seconds"] = t4 - t3
            stats["strategy_states_before"] = raw.n_nodes
            mealy = verified_for_init(minimize(raw), original, init, self.name)
            stats["verify_seconds"] = time.perf_counter() - t4
            stats["strategy_states"] = mealy.n_nodes
        stats["seconds"] = time.perf_counter() - t0
        if why:
            stats["vacuous"] = True
        return Result(Status.REALIZABLE, self.name, strategy=mealy if strategy else None,
                      stats=stats, reason=why)


ENGINE = BddEngine()
