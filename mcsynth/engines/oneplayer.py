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

The search proves nothing by itself.  Before it, a SAT query checks that
env_safety is deterministic (two next input valuations from one state are
impossible); after it, the lasso becomes a Mealy machine with one node per
lasso state, which :func:`mcsynth.strategy.verify.verify` model-checks
against the spec with every environment move it admits, independently of
the solver.  A search that finds no lasso within its bound or budget
returns ``None`` and the caller solves the full game: the search never
answers UNREALIZABLE.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Sequence

from mcsynth.engines.base import InitSemantics, Progress, Result, Status
from mcsynth.engines.bitblast import bits_needed, make_var_bits
from mcsynth.engines.bounded import SatEncoder, all_models
from mcsynth.engines.support import Deadline
from mcsynth.errors import TimeoutExpired
from mcsynth.logic.ast import conj
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import key
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["LassoSearch", "env_deterministic", "synthesize_one_player", "worth_trying",
           "BOUNDS"]

# bounds tried in turn: geometric growth, since a lasso of <= k states is one of exactly k
BOUNDS = (2, 4, 8, 12, 16, 24, 32, 48, 64, 96, 128)

# explicit enumeration is cheap below this many bits of state: the search is not tried
_MIN_STATE_BITS = 24

# initial input valuations beyond this many are left to the full game
_MAX_STARTS = 64


def _state_bits(spec: GR1Spec) -> int:
    return sum(bits_needed(v.domain) for v in spec.variables)


def worth_trying(spec: GR1Spec, init: InitSemantics) -> bool:
    """Whether the one-player search may pay off: gr1c's default semantics, a big state.

    Cheap and syntactic: deterministic environments are recognised only by
    the SAT query of :func:`env_deterministic`, which costs a bit-blast of
    env_safety, so small games (whose enumeration takes milliseconds) skip
    the question altogether.
    """
    return (init is InitSemantics.ALL_ENV_EXIST_SYS_INIT and bool(spec.inputs)
            and _state_bits(spec) >= _MIN_STATE_BITS)


class _Copy:
    """One copy of every variable of the spec on the solver: bits and terms."""

    def __init__(self, enc: SatEncoder, variables: Sequence[Variable]) -> None:
        self.bits: dict[str, tuple[int, ...]] = {}
        self.terms: dict[str, Any] = {}
        oks = []
        for v in variables:
            vb = make_var_bits(enc.alg, v, [enc.flag() for _ in range(bits_needed(v.domain))])
            self.bits[v.name] = vb.bits
            self.terms[v.name] = vb.term()
            oks.append(vb.domain_ok)
        self.domain_ok = enc.and_(oks)


def _env(cur: _Copy, nxt: _Copy | None) -> dict[str, Any]:
    env = dict(cur.terms)
    if nxt is not None:
        env.update({key(n, True): t for n, t in nxt.terms.items()})
    return env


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
                      state: Sequence[int] | None = None, x0: Sequence[int] | None = None) -> bool:
    """True iff env_safety allows at most one next input valuation.

    From every state of the domains (reachable or not, so a False may be
    spurious: C_S is nondeterministic in states where two robots share a
    cell, which its guarantees never reach); from the concrete ``state``
    (codes of every variable); or, with ``x0``, from every initial state
    with those inputs that sys_init admits.
    """
    enc = SatEncoder(spec) if enc is None else enc
    guard = enc.begin()
    if state is not None:
        cur = enc.const(spec.variables, state)
    else:
        c = _Copy(enc, spec.variables)
        cur = c.terms
        parts = [c.domain_ok]
        if x0 is not None:
            parts += [enc.equals(v, c.terms[v.name], int(x)) for v, x in zip(spec.inputs, x0)]
            parts.append(enc.formula(conj([k.formula for k in spec.sys_init]), c.terms))
        enc.assert_under(guard, enc.and_(parts))
    return not _two_moves(enc, spec, cur, guard)


@dataclass(frozen=True)
class Lasso:
    """States ``s_0 .. s_{k-1}`` (codes, inputs first) with the back edge ``s_{k-1} -> s_loop``."""

    states: tuple[tuple[int, ...], ...]
    loop: int


class LassoSearch:
    """Incremental SAT search for lassos; the initial inputs are assumptions.

    One solver serves every initial input valuation and every bound: the
    steps' transition clauses are permanent, each bound's loop condition
    and each valuation's pin are assumption literals, so what the solver
    learned about one start carries over to the next.
    """

    def __init__(self, spec: GR1Spec, deadline: Deadline, enc: SatEncoder | None = None) -> None:
        self.spec = spec
        self.deadline = deadline
        self.enc = SatEncoder(spec) if enc is None else enc
        enc = self.enc
        self.rho = conj([c.formula for c in spec.env_safety]
                        + [c.formula for c in spec.sys_safety])
        self.sys_goals = [c.formula for c in spec.sys_justice]
        self.env_goals = [c.formula for c in spec.env_justice]
        s0 = _Copy(enc, spec.variables)
        sys_init = conj([c.formula for c in spec.sys_init])
        enc.assert_clause(enc.true, [enc.and_([s0.domain_ok,
                                               enc.formula(sys_init, _env(s0, None))])])
        self.states = [s0]
        # per state: the truth of each justice formula there (built lazily)
        self._sys_at: list[list[int]] = []
        self._env_at: list[list[int]] = []
        # per bound: its activation literal and loop selectors
        self._loops: dict[int, tuple[int, list[int]]] = {}

    def pin(self, x0: Sequence[int]) -> list[int]:
        """Assumption literals fixing the initial inputs to ``x0``."""
        s0 = self.states[0]
        return [self.enc.equals(v, s0.terms[v.name], int(c)) for v, c in zip(self.spec.inputs, x0)]

    def _extend(self, k: int) -> None:
        enc = self.enc
        while len(self.states) <= k:
            self.deadline.check()
            cur = self.states[-1]
            nxt = _Copy(enc, self.spec.variables)
            enc.assert_clause(enc.true, [enc.and_([nxt.domain_ok,
                                                   enc.formula(self.rho, _env(cur, nxt))])])
            self.states.append(nxt)

    def _goals_at(self, t: int) -> tuple[list[int], list[int]]:
        while len(self._sys_at) <= t:
            s = self.states[len(self._sys_at)]
            env = _env(s, None)
            self._sys_at.append([self.enc.formula(f, env) for f in self.sys_goals])
            self._env_at.append([self.enc.formula(f, env) for f in self.env_goals])
        return self._sys_at[t], self._env_at[t]

    def _equal(self, a: _Copy, b: _Copy) -> int:
        alg = self.enc.alg
        return self.enc.and_([alg.iff(p, q) for name in a.bits
                              for p, q in zip(a.bits[name], b.bits[name])])

    def _loop(self, k: int) -> tuple[int, list[int]]:
        """The activation literal of "``s_k`` closes a GR(1)-winning loop", and its selectors."""
        hit = self._loops.get(k)
        if hit is not None:
            return hit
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
                            for j in range(len(self.sys_goals))])
        env_missed = [enc.and_([-enc.and_([in_loop[t], goals[t][1][i]]) for t in range(k)])
                      for i in range(len(self.env_goals))]
        enc.assert_clause(guard, [all_sys] + env_missed)
        self._loops[k] = (guard, sel)
        return guard, sel

    def try_bound(self, k: int, x0: Sequence[int]) -> Lasso | None:
        """A lasso of exactly ``k`` states from inputs ``x0``, or None if there is none."""
        enc = self.enc
        guard, sel = self._loop(k)
        if not enc.solve([guard] + self.pin(x0)):
            return None
        vs = self.spec.variables
        states = tuple(tuple(enc.value(v, self.states[t].terms[v.name]) for v in vs)
                       for t in range(k))
        loop = next(j for j, lit in enumerate(sel) if enc._true_in_model(lit))
        return Lasso(states, loop)


def _machine(spec: GR1Spec, lassos: Sequence[Lasso]) -> Mealy:
    """One node per lasso state; node ``t`` steps to ``t + 1``, the last one to the loop."""
    states: list[list[int]] = []
    succ: list[list[int]] = []
    initial: list[int] = []
    for las in lassos:
        base = len(states)
        initial.append(base)
        k = len(las.states)
        for t, s in enumerate(las.states):
            states.append(list(s))
            succ.append([base + (t + 1 if t + 1 < k else las.loop)])
    return Mealy.from_lists(tuple(spec.inputs), tuple(spec.outputs), states, [0] * len(states),
                            initial, succ, meta={"method": "lasso"})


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
        if not all(env_deterministic(spec, enc, x0=x0) for x0 in starts):
            return None
        t_det = time.perf_counter() - t0
        lassos = []
        search = LassoSearch(spec, deadline, enc)
        first = 0   # the bound that served the previous start: starts tend to need alike
        for n, x0 in enumerate(starts):
            found = None
            for i in range(first, len(bounds)):
                if progress is not None:
                    progress(n, len(starts), f"lasso search, bound {bounds[i]}")
                found = search.try_bound(bounds[i], x0)
                if found is not None:
                    first = i
                    break
            if found is None and first:
                # the bounds skipped for this start: a shorter lasso may exist after all
                for i in range(first):
                    found = search.try_bound(bounds[i], x0)
                    if found is not None:
                        break
            if found is None:
                return None
            # a choice of the environment along the lasso leaves it to the full game
            if not all(env_deterministic(spec, enc, state=s) for s in found.states):
                return None
            lassos.append(found)
    except TimeoutExpired:
        return None
    t_search = time.perf_counter() - t0 - t_det
    mealy = _machine(spec, lassos)
    from mcsynth.strategy.verify import verify
    t1 = time.perf_counter()
    res = verify(mealy, spec, InitSemantics.ALL_ENV_EXIST_SYS_INIT)
    if not res.ok:
        return None
    stats = {"method": "one-player lasso", "determinism_seconds": t_det,
             "search_seconds": t_search, "verify_seconds": time.perf_counter() - t1,
             "verified": True, "lasso_lengths": [len(x.states) for x in lassos],
             "initial_valuations": len(starts), "strategy_states": mealy.n_nodes,
             "strategy_transitions": mealy.n_transitions,
             "seconds": time.perf_counter() - t0}
    return Result(Status.REALIZABLE, "explicit", strategy=mealy, stats=stats,
                  reason="the environment has one move per state; a lasso from each "
                         "initial valuation wins")
