"""One-player GR(1) games: a SAT lasso search when the environment has one move.

When env_safety fixes the next inputs as a function of the current state --
the holistic system contract C_S of a scenario is such a game: positions
move as commanded, occupancy and sensors follow the positions -- the
environment has no choice left after the initial state, and the GR(1) game
collapses into a question about paths.  For gr1c's default semantics
(ALL_ENV_EXIST_SYS_INIT) the system wins iff, for every initial input
valuation, some run from an admissible initial state keeps sys_safety and
satisfies ``/\\_i GF Je_i -> /\\_j GF Js_j``: the nonemptiness of a
one-player generalized Büchi/co-Büchi condition, which a single lasso
``p L^omega`` witnesses (Emerson and Lei, *Modalities for model checking*,
1987).  Such a lasso is found by SAT bounded model checking (Biere, Cimatti,
Clarke and Zhu, TACAS 1999) with the loop-selector encoding of Biere,
Heljanko, Junttila, Latvala and Schuppan (LMCS 2006): states ``s_0 .. s_k``
with ``s_k = s_l`` for one selected ``l < k``; every ``Js_j`` holds at some
state of the loop ``s_l .. s_{k-1}``, or some ``Je_i`` holds nowhere on it.
A lasso with at most ``k`` states unwinds to one of exactly ``k`` (move the
loop's first state into the prefix), so the bound may grow geometrically.

The search runs on one incremental solver: each step's transition clauses
are added once, each bound's loop condition hangs off an activation literal
(Eén and Sörensson's assumption scheme).  Where it applies, this replaces an
enumeration of ``|states| x |moves|`` by a handful of SAT calls over ``k``
copies of the variables; Table 1's holistic 16/3/6, out of reach for the
enumerated game, is one such call.

States on a lasso are winning, so a later initial valuation first looks
for a short path onto one (on 25 cells and 5 robots, 3 steps instead of a
lasso of 12).

The search proves nothing by itself.  Before it, a SAT query checks that
the environment's first move is determined (asked of every state in the
domains, it fails spuriously on C_S, which is nondeterministic where two
robots share a cell); after it, the lassos become a Mealy machine with one
node per state on them, which :func:`mcsynth.strategy.verify.verify`
model-checks against the spec with every environment move it admits,
independently of the solver -- a node where the environment has a choice
fails there.  A search that finds no lasso within its bound or budget
returns ``None`` and the caller solves the full game: the search never
answers UNREALIZABLE.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from mcsynth.engines.base import InitSemantics, Progress, Result, Status
from mcsynth.engines.bitblast import CnfAlg, Compiler, bits_needed, make_var_bits
from mcsynth.engines.encoding import all_models
from mcsynth.engines.sat_encoder import SatEncoder
from mcsynth.engines.oneplayer_gate import worth_trying
from mcsynth.engines.support import Deadline
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.ast import Formula, conj
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import key
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["LassoSearch", "Templates", "env_deterministic", "synthesize_one_player", "worth_trying",
           "BOUNDS"]

# bounds tried in turn: geometric growth, since a lasso of <= k states is one of exactly k
BOUNDS = (2, 4, 8, 12, 16, 24, 32, 48, 64, 96, 128)


# initial input valuations beyond this many are left to the full game
_MAX_STARTS = 64


class _Copy:
    """One copy of every variable of the spec on the solver: bits and terms."""

    def __init__(self, enc: SatEncoder | CnfAlg, variables: Sequence[Variable],
                 new_var: Any = None) -> None:
        alg = enc.alg if isinstance(enc, SatEncoder) else enc
        fresh = enc.flag if isinstance(enc, SatEncoder) else new_var
        self.bits: dict[str, tuple[int, ...]] = {}
        self.terms: dict[str, Any] = {}
        # the bits, then every value-table literal, in a fixed order (see _Template)
        self.links: list[int] = []
        oks = []
        for v in variables:
            vb = make_var_bits(alg, v, [fresh() for _ in range(bits_needed(v.domain))])
            self.bits[v.name] = vb.bits
            self.terms[v.name] = vb.term()
            self.links.extend(vb.bits)
            self.links.extend(vb.values[c] for c in sorted(vb.values))
            if vb.vector is not None:
                self.links.extend(vb.vector.bits)
            oks.append(vb.domain_ok)
        self.domain_ok = alg.and_(oks)


def _env(cur: _Copy, nxt: _Copy | None) -> dict[str, Any]:
    env = dict(cur.terms)
    if nxt is not None:
        env.update({key(n, True): t for n, t in nxt.terms.items()})
    return env


class _Template:
    """The Tseitin CNF of formulas over one or two copies of the variables, built once.

    Bit-blasting a formula costs Python work per operator; the lasso
    search needs the same transition relation at every step.  So it is
    encoded once over abstract copies and *instantiated* per step by
    renumbering literals with one array lookup: the copies' bits and value
    tables map to those of the step's solver copies (so each state has one
    literal per value, shared by the steps into and out of it), every other
    Tseitin variable to a fresh block.
    """

    def __init__(self, spec: GR1Spec, formulas: Sequence[Formula], copies: int,
                 domain_ok_of_last: bool) -> None:
        clauses: list[list[int]] = []
        top = [0]

        def new_var() -> int:
            top[0] += 1
            return top[0]

        alg = CnfAlg(clauses.append, new_var)
        comp = Compiler(alg, {v.name: v for v in spec.variables})
        cps = [_Copy(alg, spec.variables, new_var) for _ in range(copies)]
        env = _env(cps[0], cps[1] if copies > 1 else None)
        roots = [comp.formula(f, env) for f in formulas]
        if domain_ok_of_last:
            roots = [alg.and_([cps[-1].domain_ok, r]) for r in roots]
        self.links = [lit for c in cps for lit in c.links]
        self.nvars = top[0]
        self.true_var = alg.true
        self.lits = np.fromiter((x for c in clauses for x in c), dtype=np.int64)
        self.ends = np.cumsum([len(c) for c in clauses])
        self.roots = np.asarray(roots, dtype=np.int64)

    def instantiate(self, enc: SatEncoder, copies: Sequence[_Copy]) -> list[int]:
        """Add the clauses over the solver ``copies`` (in order); the roots' literals."""
        m = np.arange(self.nvars + 1, dtype=np.int64) + (enc.fresh_block(self.nvars) - 1)
        m[0] = 0
        t = enc.true
        m[abs(self.true_var)] = t if self.true_var > 0 else -t
        mine = [lit for c in copies for lit in c.links]
        for tl, sl in zip(self.links, mine):
            if abs(tl) != abs(self.true_var):
                m[abs(tl)] = sl if tl > 0 else -sl
        mapped = (np.sign(self.lits) * m[np.abs(self.lits)]).tolist()
        starts = [0] + self.ends[:-1].tolist()
        enc.add_clauses([mapped[a:b] for a, b in zip(starts, self.ends.tolist())])
        return (np.sign(self.roots) * m[np.abs(self.roots)]).tolist()


def _two_moves(enc: SatEncoder, spec: GR1Spec, cur: dict[str, Any], guard: int) -> bool:
    """Whether env_safety allows two different next inputs from ``cur`` (terms), under ``guard``."""
    rho_e = conj([c.formula for c in spec.env_safety])
    a, b = _Copy(enc, spec.inputs), _Copy(enc, spec.inputs)
    differ = enc.or_([-enc.alg.iff(p, q) for v in spec.inputs
                      for p, q in zip(a.bits[v.name], b.bits[v.name])])
    env_a = dict(cur, **{key(n, True): t for n, t in a.terms.items()})
    env_b = dict(cur, **{key(n, True): t for n, t in b.terms.items()})
    enc.assert_under(guard, enc.and_([a.domain_ok, b.domain_ok, differ,
                                      enc.formula(rho_e, env_a), enc.formula(rho_e, env_b)]))
    two = enc.solve([guard])
    enc.end(guard)
    return two


def env_deterministic(spec: GR1Spec, enc: SatEncoder | None = None,
                      initial: bool = False) -> bool:
    """True iff env_safety allows at most one next input valuation.

    From every state of the domains (reachable or not, so a False may be
    spurious: C_S is nondeterministic in states where two robots share a
    cell, which its guarantees never reach), or, with ``initial``, from
    every state that env_init and sys_init admit.
    """
    enc = SatEncoder(spec) if enc is None else enc
    guard = enc.begin()
    c = _Copy(enc, spec.variables)
    parts = [c.domain_ok]
    if initial:
        parts.append(enc.formula(conj([k.formula for k in spec.env_init + spec.sys_init]),
                                 c.terms))
    enc.assert_under(guard, enc.and_(parts))
    return not _two_moves(enc, spec, c.terms, guard)


@dataclass(frozen=True)
class Lasso:
    """States ``s_0 .. s_{k-1}`` (codes, inputs first) with the back edge ``s_{k-1} -> s_loop``."""

    states: tuple[tuple[int, ...], ...]
    loop: int


@dataclass(frozen=True)
class Templates:
    """The spec's transition relation and justice formulas, bit-blasted once for every search."""

    step: _Template
    goals: _Template
    n_sys: int

    @staticmethod
    def of(spec: GR1Spec) -> "Templates":
        rho = conj([c.formula for c in spec.env_safety] + [c.formula for c in spec.sys_safety])
        return Templates(_Template(spec, [rho], 2, domain_ok_of_last=True),
                         _Template(spec, [c.formula for c in spec.sys_justice]
                                   + [c.formula for c in spec.env_justice], 1, False),
                         len(spec.sys_justice))


class LassoSearch:
    """Incremental SAT search for a lasso from the initial inputs ``x0``.

    The steps' transition clauses are permanent and each bound's loop
    condition hangs off an activation literal.  ``x0`` is fixed by unit
    clauses, not assumptions: the solver simplifies with them at level 0,
    which made the bound-8 refutation on 25/3/9's C_S ten times faster.
    """

    def __init__(self, spec: GR1Spec, x0: Sequence[int], deadline: Deadline,
                 templates: Templates | None = None, solver: str = "cadical153") -> None:
        self.spec = spec
        self.deadline = deadline
        self.enc = SatEncoder(spec, solver)
        enc = self.enc
        tpl = Templates.of(spec) if templates is None else templates
        self._step, self._goals, self._n_sys = tpl.step, tpl.goals, tpl.n_sys
        s0 = _Copy(enc, spec.variables)
        sys_init = conj([c.formula for c in spec.sys_init])
        enc.assert_clause(enc.true, [enc.and_([s0.domain_ok,
                                               enc.formula(sys_init, _env(s0, None))])])
        for v, c in zip(spec.inputs, x0):
            enc.assert_clause(enc.true, [enc.equals(v, s0.terms[v.name], int(c))])
        self.states = [s0]
        # per state: the truth of each justice formula there (built lazily)
        self._sys_at: list[list[int]] = []
        self._env_at: list[list[int]] = []

    def _extend(self, k: int) -> None:
        enc = self.enc
        while len(self.states) <= k:
            self.deadline.check()
            cur = self.states[-1]
            nxt = _Copy(enc, self.spec.variables)
            (ok,) = self._step.instantiate(enc, [cur, nxt])
            enc.assert_clause(enc.true, [ok])
            self.states.append(nxt)

    def _goals_at(self, t: int) -> tuple[list[int], list[int]]:
        while len(self._sys_at) <= t:
            s = self.states[len(self._sys_at)]
            lits = self._goals.instantiate(self.enc, [s])
            self._sys_at.append(lits[:self._n_sys])
            self._env_at.append(lits[self._n_sys:])
        return self._sys_at[t], self._env_at[t]

    def _equal(self, a: _Copy, b: _Copy) -> int:
        alg = self.enc.alg
        return self.enc.and_([alg.iff(p, q) for name in a.bits
                              for p, q in zip(a.bits[name], b.bits[name])])

    def _loop(self, k: int) -> tuple[int, list[int]]:
        """The activation literal of "``s_k`` closes a GR(1)-winning loop", and its selectors."""
        enc = self.enc
        self._extend(k)
        last = self.states[k]
        sel = [enc.flag() for _ in range(k)]
        guard = enc.begin()
        enc.assert_clause(guard, sel)
        for j, lit in enumerate(sel):
            enc.assert_clause(guard, [-lit, self._equal(last, self.states[j])])
        # in_loop[t] <-> some selector j <= t
        in_loop, acc = [], enc.false
        for t in range(k):
            acc = enc.or_([acc, sel[t]])
            in_loop.append(acc)
        goals = [self._goals_at(t) for t in range(k)]
        all_sys = enc.and_([enc.or_([enc.and_([in_loop[t], goals[t][0][j]]) for t in range(k)])
                            for j in range(self._n_sys)])
        env_missed = [enc.and_([-enc.and_([in_loop[t], goals[t][1][i]]) for t in range(k)])
                      for i in range(len(self.spec.env_justice))]
        enc.assert_clause(guard, [all_sys] + env_missed)
        return guard, sel

    def try_bound(self, k: int) -> Lasso | None:
        """A lasso of exactly ``k`` states, or None if there is none."""
        enc = self.enc
        guard, sel = self._loop(k)
        if not enc.solve([guard]):
            return None
        vs = self.spec.variables
        states = tuple(tuple(enc.value(v, self.states[t].terms[v.name]) for v in vs)
                       for t in range(k))
        loop = next(j for j, lit in enumerate(sel) if enc._true_in_model(lit))
        return Lasso(states, loop)

    def try_reach(self, targets: Sequence[tuple[int, ...]], m: int
                  ) -> tuple[tuple[tuple[int, ...], ...], tuple[int, ...]] | None:
        """A path ``s_0 .. s_{m-1}`` whose next state is one of ``targets``, and that state.

        States on a lasso found already are winning (the rest of that lasso
        is a winning run), so a start close to an earlier one is finished
        by a short path onto it: a handful of steps instead of a lasso.
        """
        enc = self.enc
        self._extend(m)
        vs = self.spec.variables
        last = self.states[m]
        guard = enc.begin()
        enc.assert_clause(guard, [enc.and_([enc.equals(v, last.terms[v.name], int(c))
                                            for v, c in zip(vs, tgt)]) for tgt in targets])
        got = None
        if enc.solve([guard]):
            path = tuple(tuple(enc.value(v, self.states[t].terms[v.name]) for v in vs)
                         for t in range(m + 1))
            got = path[:m], path[m]
        enc.end(guard)
        return got


class _Builder:
    """The machine: lassos, and paths onto their states, one node per state on them."""

    def __init__(self) -> None:
        self.states: list[tuple[int, ...]] = []
        self.succ: list[int] = []
        self.initial: list[int] = []
        self.node_of: dict[tuple[int, ...], int] = {}

    def _chain(self, states: Sequence[tuple[int, ...]], then: int | None) -> int:
        base = len(self.states)
        self.initial.append(base)
        for t, st in enumerate(states):
            self.states.append(st)
            self.node_of.setdefault(st, base + t)
            self.succ.append(base + t + 1)
        if then is not None:
            self.succ[-1] = then
        return base

    def add_lasso(self, las: Lasso) -> None:
        base = len(self.states)
        self._chain(las.states, base + las.loop)

    def add_path(self, prefix: Sequence[tuple[int, ...]], onto: tuple[int, ...]) -> None:
        self._chain(prefix, self.node_of[onto])

    def mealy(self, spec: GR1Spec) -> Mealy:
        return Mealy.from_lists(tuple(spec.inputs), tuple(spec.outputs),
                                [list(x) for x in self.states], [0] * len(self.states),
                                self.initial, [[j] for j in self.succ], meta={"method": "lasso"})


# path lengths tried onto the states of earlier lassos before a lasso of one's own
_REACH = (1, 2, 3, 4)


def synthesize_one_player(spec: GR1Spec, *, timeout: float | None = None,
                          progress: Progress | None = None,
                          bounds: Sequence[int] = BOUNDS) -> Result | None:
    """A verified REALIZABLE result from lassos, or None when the full game must decide.

    None when env_safety is not deterministic, when env_init has no or too
    many valuations, when some initial valuation has no lasso within the
    largest bound, when the budget runs out, or when the machine fails
    verification (an environment move the determinism query missed cannot
    happen, but the verifier is the judge).
    """
    t0 = time.perf_counter()
    deadline = Deadline(timeout, "one-player lasso search")
    try:
        enc = SatEncoder(spec)
        env_init = conj([c.formula for c in spec.env_init])
        starts = all_models(enc, spec.inputs, lambda t: enc.formula(env_init, t), deadline,
                            limit=_MAX_STARTS + 1)
        if not starts or len(starts) > _MAX_STARTS:
            return None
        # the cheap gate: an environment with a choice in its first move is no one-player game
        if not env_deterministic(spec, enc, initial=True):
            return None
        t_det = time.perf_counter() - t0
        built = _Builder()
        lengths: list[str] = []
        templates = Templates.of(spec)
        for n, x0 in enumerate(starts):
            search = LassoSearch(spec, x0, deadline, templates)
            onto = None
            for m in _REACH if built.node_of else ():
                onto = search.try_reach(list(built.node_of), m)
                if onto is not None:
                    break
            if onto is not None:
                built.add_path(*onto)
                lengths.append(f"{len(onto[0])} onto a lasso")
                continue
            found = None
            # every bound in turn, also after a start that needed a long one: the
            # refutations of the short bounds teach the solver what the long one needs
            for k in bounds:
                if progress is not None:
                    progress(n, len(starts), f"lasso search, bound {k}")
                found = search.try_bound(k)
                if found is not None:
                    break
            if found is None:
                return None
            built.add_lasso(found)
            lengths.append(f"lasso of {len(found.states)}")
    except TimeoutExpired:
        return None
    t_search = time.perf_counter() - t0 - t_det
    mealy = built.mealy(spec)
    from mcsynth.strategy.verify import verify
    t1 = time.perf_counter()
    try:
        # a lasso node where the environment has a choice fails here ("deadlock"):
        # the determinism of the first move was checked, the rest is the verifier's
        res = verify(mealy, spec, InitSemantics.ALL_ENV_EXIST_SYS_INIT)
    except McsynthError:
        return None     # too large for the verifier to enumerate: the full game decides
    if not res.ok:
        return None
    stats = {"method": "one-player lasso", "determinism_seconds": t_det,
             "search_seconds": t_search, "verify_seconds": time.perf_counter() - t1,
             "verified": True, "paths": lengths,
             "initial_valuations": len(starts), "strategy_states": mealy.n_nodes,
             "strategy_transitions": mealy.n_transitions,
             "seconds": time.perf_counter() - t0}
    return Result(Status.REALIZABLE, "explicit", strategy=mealy, stats=stats,
                  reason="the environment has one move per state; a lasso from each "
                         "initial valuation, or a path onto one, wins")
