"""Bounded-horizon games: can the system force a goal within ``k`` rounds?

The question is the k-round unrolling of the GR(1) game as a QBF
``forall x1 exists y1 ... forall xk exists yk . reach``, where the
environment must respect env_safety (an illegal environment move loses for
the environment), the system sys_safety (an illegal system move loses for
the system), and ``reach`` holds when a state satisfies the goal within
``k`` rounds.  It is solved without a controllable-predecessor operator by
counterexample-guided abstraction refinement over two solvers, one per
player, in the manner of Narodytska, Legg, Bacchus, Ryzhyk and Walker,
*Solving Games without Controllable Predecessor*, CAV 2014 (itself the game
form of Janota et al.'s RAReQS expansion for QBF):

* the player to move looks for a *candidate* first move in an abstraction
  where the opponent is restricted to a tree of moves learned so far (and
  cooperative -- existential -- below the tree), an over-approximation of
  the player's power, so an UNSAT candidate query proves the player loses;
* the candidate is *verified* by letting the opponent solve the rest of the
  game recursively; if the opponent wins with move ``c``, the opponent's
  move and the tree that proved the player's defeat after ``c`` refine the
  abstraction, which excludes the candidate for good.

Each position is concrete, so the unrolled formula folds the first step to
constants.  The encodings live behind :class:`mcsynth.engines.encoding.Encoder`
(chosen by :func:`mcsynth.engines.backends.make_encoder`):
:class:`mcsynth.engines.sat_encoder.SatEncoder` bit-blasts onto
CaDiCaL/Glucose through PySAT (:mod:`mcsynth.engines.bitblast`), and
:class:`mcsynth.engines.smt.Z3Encoder` keeps integers as Z3 integers.

A winning bounded-horizon strategy is extracted into a
:class:`~mcsynth.strategy.mealy.Mealy` machine whose ``mode`` is the number
of rounds left; nodes satisfying the goal are final (no successors).  Such a
machine is not a GR(1) strategy, so it is checked by :func:`check_bounded`
(closed loop against every environment move, evaluated with the vectorized
evaluator, independent of the solvers) rather than by ``verify``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from mcsynth.engines.backends import make_encoder
from mcsynth.engines.base import InitSemantics
from mcsynth.engines.encoding import Codes, Encoder, Terms, all_models
from mcsynth.engines.support import Deadline
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import TRUE, Formula, conj
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["BoundedGame", "BoundedResult", "solve_bounded", "check_bounded"]

def _env_of(spec: GR1Spec, cur: Terms, nxt: Terms | None) -> dict[str, Any]:
    env = {v.name: cur[v.name] for v in spec.variables if v.name in cur}
    if nxt is not None:
        env.update({key(n, True): t for n, t in nxt.items()})
    return env


# A tree of opponent moves: move codes -> subtree (the opponent's next level)
Tree = dict[Codes, "Tree"]


def _merge(tree: Tree, move: Codes, cert: Tree) -> None:
    """Add the branch ``move -> cert``, uniting with a branch already there (monotone:
    a move already learned keeps every refinement below it)."""
    sub = tree.setdefault(move, {})
    for m, c in cert.items():
        _merge(sub, m, c)


@dataclass
class _Stats:
    queries: int = 0
    refinements: int = 0


@dataclass
class BoundedGame:
    """Reachability of ``goal`` within ``k`` rounds from concrete states (module docstring)."""

    spec: GR1Spec
    goal: Formula
    backend: str = "sat"
    deadline: Deadline = field(default_factory=lambda: Deadline(None))
    stats: _Stats = field(default_factory=_Stats)

    def __post_init__(self) -> None:
        self.ins = self.spec.inputs
        self.outs = self.spec.outputs
        self.rho_e = conj([c.formula for c in self.spec.env_safety])
        self.rho_s = conj([c.formula for c in self.spec.sys_safety])
        self.enc_sys = make_encoder(self.spec, self.backend)
        self.enc_env = make_encoder(self.spec, self.backend)
        self.vmap = {v.name: v for v in self.spec.variables}
        self._goal_fn = compile_formula(self.goal, self.vmap)
        self._memo: dict[tuple[str, Codes, int], tuple[bool, Any, Tree]] = {}

    # -- concrete evaluation of the goal
    def at_goal(self, state: Codes) -> bool:
        a = {v.name: int(c) for v, c in zip(self.spec.variables, state)}
        return bool(self._goal_fn(a))

    # -- the abstraction formula, from the point of view of player ``p``
    def _enc_S(self, e: Encoder, p: str, cur: Terms, r: int, tree: Tree, flags: list[Any]) -> Any:
        g = e.formula(self.goal, _env_of(self.spec, cur, None))
        win_here = g if p == "sys" else e.not_(g)
        if r == 0:
            return win_here
        if p == "env":
            xp, ok = e.fresh(self.ins)
            legal = e.and_([ok, e.formula(self.rho_e, _env_of(self.spec, cur, xp))])
            return e.and_([win_here, legal, self._enc_I(e, p, cur, xp, r, tree, flags)])
        if not tree:
            xp, ok = e.fresh(self.ins)
            legal = e.and_([ok, e.formula(self.rho_e, _env_of(self.spec, cur, xp))])
            stuck = e.flag()
            flags.append(stuck)
            rest = self._enc_I(e, p, cur, xp, r, {}, flags)
            return e.or_([win_here, stuck, e.and_([legal, rest])])
        branches = []
        for c, sub in tree.items():
            xp = e.const(self.ins, c)
            legal = e.formula(self.rho_e, _env_of(self.spec, cur, xp))
            branches.append(e.or_([e.not_(legal), self._enc_I(e, p, cur, xp, r, sub, flags)]))
        return e.or_([win_here, e.and_(branches)])

    def _enc_I(self, e: Encoder, p: str, cur: Terms, xp: Terms, r: int, tree: Tree,
               flags: list[Any]) -> Any:
        def nxt(yp: Terms) -> Terms:
            out = dict(xp)
            out.update(yp)
            return out

        def legal_of(yp: Terms) -> Any:
            both = nxt(yp)
            return e.formula(self.rho_s, _env_of(self.spec, cur, both))

        if p == "sys":
            yp, ok = e.fresh(self.outs)
            return e.and_([ok, legal_of(yp), self._enc_S(e, p, nxt(yp), r - 1, tree, flags)])
        if not tree:
            yp, ok = e.fresh(self.outs)
            stuck = e.flag()
            flags.append(stuck)
            return e.or_([stuck, e.and_([ok, legal_of(yp),
                                          self._enc_S(e, p, nxt(yp), r - 1, {}, flags)])])
        branches = []
        for c, sub in tree.items():
            yp = e.const(self.outs, c)
            rest = self._enc_S(e, p, nxt(yp), r - 1, sub, flags)
            branches.append(e.or_([e.not_(legal_of(yp)), rest]))
        return e.and_(branches)

    def _candidate(self, p: str, state: Codes, xnext: Codes | None, r: int,
                   tree: Tree) -> Codes | None:
        """The player's first move in the abstraction, or None (player loses)."""
        self.deadline.check()
        e = self.enc_sys if p == "sys" else self.enc_env
        guard = e.begin()
        cur = e.const(self.spec.variables, state)
        flags: list[Any] = []
        if p == "sys":
            assert xnext is not None
            xp = e.const(self.ins, xnext)
            yp, ok = e.fresh(self.outs)
            nx = dict(xp)
            nx.update(yp)
            root = e.and_([ok, e.formula(self.rho_s, _env_of(self.spec, cur, nx)),
                           self._enc_S(e, p, nx, r - 1, tree, flags)])
            move_vars, move_terms = self.outs, yp
        else:
            xp, ok = e.fresh(self.ins)
            root = e.and_([ok, e.formula(self.rho_e, _env_of(self.spec, cur, xp)),
                           self._enc_I(e, p, cur, xp, r, tree, flags)])
            move_vars, move_terms = self.ins, xp
        e.assert_under(guard, root)
        found = False
        for relaxed in (False, True):
            self.stats.queries += 1
            assume = [guard] + ([] if relaxed else [e.not_(f) for f in flags])
            if e.solve(assume):
                found = True
                break
            if not flags:
                break
        move = tuple(e.value(v, move_terms[v.name]) for v in move_vars) if found else None
        e.end(guard)
        return move

    # -- the recursion: returns (player wins, first move, certificate tree)
    def solve_env(self, state: Codes, r: int) -> tuple[bool, Codes | None, Tree]:
        """The environment at full state ``state`` with ``r`` rounds left."""
        memo = self._memo.get(("env", state, r))
        if memo is not None:
            return memo
        if self.at_goal(state) or r == 0:
            out: tuple[bool, Codes | None, Tree] = (not self.at_goal(state), None, {})
            self._memo[("env", state, r)] = out
            return out
        tree: Tree = {}
        while True:
            c = self._candidate("env", state, None, r, tree)
            if c is None:
                out = (False, None, tree)
                break
            won, d, cert = self.solve_sys(state, c, r)
            if not won:
                out = (True, c, cert)
                break
            assert d is not None
            self.stats.refinements += 1
            _merge(tree, d, cert)
        self._memo[("env", state, r)] = out
        return out

    def solve_sys(self, state: Codes, xnext: Codes, r: int) -> tuple[bool, Codes | None, Tree]:
        """The system answering input ``xnext`` at ``state`` with ``r >= 1`` rounds left."""
        memo_key = ("sys", state + xnext, r)
        memo = self._memo.get(memo_key)
        if memo is not None:
            return memo
        tree: Tree = {}
        while True:
            d = self._candidate("sys", state, xnext, r, tree)
            if d is None:
                out: tuple[bool, Codes | None, Tree] = (False, None, tree)
                break
            nstate = xnext + d
            env_won, c, cert = self.solve_env(nstate, r - 1)
            if not env_won:
                out = (True, d, cert)
                break
            assert c is not None
            self.stats.refinements += 1
            _merge(tree, c, cert)
        self._memo[memo_key] = out
        return out

    def wins(self, state: Codes, k: int) -> bool:
        """Does the system force the goal from ``state`` within ``k`` rounds?"""
        return not self.solve_env(tuple(int(c) for c in state), k)[0]

    def layer(self, state: Codes, kmax: int) -> int | None:
        """The least ``k <= kmax`` with :meth:`wins`, i.e. the attractor layer of ``state``."""
        for k in range(kmax + 1):
            if self.wins(state, k):
                return k
        return None

    def env_moves(self, state: Codes) -> list[Codes]:
        e = self.enc_env
        cur = e.const(self.spec.variables, state)
        return all_models(e, self.ins,
                          lambda xp: e.formula(self.rho_e, _env_of(self.spec, cur, xp)),
                          self.deadline)

    def strategy(self, starts: Sequence[Codes], k: int) -> Mealy:
        """The bounded-horizon strategy from winning ``starts``; ``mode`` = rounds left."""
        ids: dict[tuple[Codes, int], int] = {}
        states: list[Codes] = []
        modes: list[int] = []
        succ: list[list[int]] = []
        todo: list[int] = []

        def node(s: Codes, r: int) -> int:
            i = ids.get((s, r))
            if i is None:
                i = ids[(s, r)] = len(states)
                states.append(s)
                modes.append(r)
                succ.append([])
                todo.append(i)
            return i

        initial = [node(tuple(s), k) for s in starts]
        while todo:
            i = todo.pop()
            s, r = states[i], modes[i]
            if self.at_goal(s):
                continue
            for x in self.env_moves(s):
                won, d, _ = self.solve_sys(s, x, r)
                if not won or d is None:
                    raise McsynthError("internal error: bounded strategy lost from a winning state")
                succ[i].append(node(x + d, r - 1))
        return Mealy.from_lists(self.ins, self.outs, [list(s) for s in states], modes, initial,
                                succ, modes,
                                meta={"engine": f"bounded-{self.backend}", "horizon": k})


@dataclass(frozen=True)
class BoundedResult:
    """Answer of :func:`solve_bounded`: who wins within ``k`` rounds, and how."""

    wins: bool
    k: int
    strategy: Mealy | None
    losing_state: Codes | None = None
    stats: dict[str, Any] = field(default_factory=dict)


def initial_states(spec: GR1Spec, enc: Encoder, init: InitSemantics,
                   deadline: Deadline | None = None
                   ) -> tuple[list[Codes], dict[Codes, list[Codes]]]:
    """Inputs satisfying env_init with their sys_init outputs (ALL_ENV_EXIST_SYS_INIT),
    or the full states satisfying both (the other semantics, keyed by their inputs)."""
    env_init = conj([c.formula for c in spec.env_init])
    sys_init = conj([c.formula for c in spec.sys_init])
    if init is InitSemantics.ONE_SIDE_INIT and not spec.sys_init:
        sys_init = TRUE     # ENVINIT alone (or neither): every output is a start
    xs = all_models(enc, spec.inputs, lambda t: enc.formula(env_init, t), deadline)
    outs: dict[Codes, list[Codes]] = {}
    for x in xs:
        cur = enc.const(spec.inputs, x)

        def build(t: Terms, cur: Terms = cur) -> Any:
            env = dict(cur)
            env.update(t)
            return enc.formula(sys_init, env)
        outs[x] = all_models(enc, spec.outputs, build, deadline)
    return xs, outs


def solve_bounded(spec: GR1Spec, k: int, goal: Formula | Clause | None = None, *,
                  init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                  backend: str = "sat", timeout: float | None = None,
                  strategy: bool = True) -> BoundedResult:
    """Can the system force ``goal`` (default: the first sys justice goal) within ``k`` rounds
    from the initial states, quantified as ``init`` says?  With a checked strategy."""
    if goal is None:
        if not spec.sys_justice:
            raise McsynthError("a bounded-horizon game needs a goal; the spec has no system "
                               "justice clause to take it from")
        goal = spec.sys_justice[0].formula
    elif isinstance(goal, Clause):
        goal = goal.formula
    deadline = Deadline(timeout, "bounded-horizon game")
    game = BoundedGame(spec, goal, backend, deadline)
    if init is InitSemantics.ONE_SIDE_INIT and spec.env_init and spec.sys_init:
        raise McsynthError("ONE_SIDE_INIT needs env_init or sys_init to be empty; both are given")
    xs, ys = initial_states(spec, game.enc_env, init, deadline)
    starts: list[Codes] = []
    if init is InitSemantics.ONE_SIDE_INIT and spec.sys_init:
        # gr1c's ONE_SIDE_INIT: a SYSINIT alone is existential, one winning start suffices
        pick = next((x + y for x in xs for y in ys[x] if game.wins(x + y, k)), None)
        if pick is None:
            return BoundedResult(False, k, None, None, _stats(game))
        starts.append(pick)
    for x in xs if not starts else ():
        if init is InitSemantics.ALL_ENV_EXIST_SYS_INIT:
            pick = next((x + y for y in ys[x] if game.wins(x + y, k)), None)
            if pick is None:
                return BoundedResult(False, k, None, x, _stats(game))
            starts.append(pick)
        else:
            for y in ys[x]:
                if not game.wins(x + y, k):
                    return BoundedResult(False, k, None, x + y, _stats(game))
                starts.append(x + y)
    mealy = None
    if strategy:
        mealy = game.strategy(starts, k)
        problem = check_bounded(mealy, spec, goal, k)
        if problem:
            raise McsynthError(f"internal error: bounded strategy fails its check: {problem}")
    return BoundedResult(True, k, mealy, None, _stats(game))


def _stats(game: BoundedGame) -> dict[str, Any]:
    return {"queries": game.stats.queries, "refinements": game.stats.refinements,
            "seconds": game.deadline.elapsed()}


def check_bounded(mealy: Mealy, spec: GR1Spec, goal: Formula, k: int) -> str:
    """Closed-loop check of a bounded-horizon strategy; ``""`` when it holds.

    Every reachable node either satisfies the goal or has, for each
    environment move env_safety allows (all input valuations enumerated
    and evaluated at once), exactly one successor, reached by a move that
    satisfies sys_safety; runs reach the goal within ``k`` rounds.
    Written from the definition, with the vectorized evaluator only.
    """
    vs = spec.variables
    vmap = {v.name: v for v in vs}
    ins = spec.inputs
    ni = len(ins)
    goal_fn = compile_formula(goal, vmap)
    rho_e = compile_formula(conj([c.formula for c in spec.env_safety]), vmap)
    rho_s = compile_formula(conj([c.formula for c in spec.sys_safety]), vmap)
    grid = np.array(list(itertools.product(*[list(v.domain.codes()) for v in ins])),
                    dtype=np.int64).reshape(-1, ni)
    depth = {int(i): 0 for i in mealy.initial}
    order = list(depth)
    while order:
        i = order.pop()
        s = mealy.state[i]
        a_cur = {v.name: int(c) for v, c in zip(vs, s)}
        if bool(goal_fn(a_cur)):
            continue
        if depth[i] >= k:
            return f"node {i} is {depth[i]} rounds deep without reaching the goal"
        a: dict[str, Any] = dict(a_cur)
        a.update({key(v.name, True): grid[:, j] for j, v in enumerate(ins)})
        allowed = np.broadcast_to(np.asarray(rho_e(a), dtype=bool), (grid.shape[0],))
        succ = mealy.successors(i)
        got = {tuple(int(c) for c in mealy.state[j, :ni]): int(j) for j in succ}
        if len(got) != len(succ):
            return f"node {i} answers one input twice"
        for row in grid[allowed]:
            j = got.get(tuple(int(c) for c in row))
            if j is None:
                return f"node {i} has no answer to the input {tuple(int(c) for c in row)}"
            b = dict(a_cur)
            b.update({key(v.name, True): int(c) for v, c in zip(vs, mealy.state[j])})
            if not bool(rho_s(b)):
                return f"the move {i} -> {j} violates sys_safety"
            if j not in depth or depth[j] > depth[i] + 1:
                depth[j] = depth[i] + 1
                order.append(j)
    return ""
