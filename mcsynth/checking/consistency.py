"""Consistency of a GR(1) contract (realizability of A -> G) within a time budget.

``check consistent C`` asks whether some strategy of the system wins the
GR(1) game of C.  The explicit engine enumerates the game; on the
decomposed contracts of Spellini et al. (CODES+ISSS 2019, section 4) the
environment and mission contracts C_E and C_M read the positions of every
robot, and their joint moves are too many to enumerate (``JoinTooLarge``).
:func:`decide_consistency` answers such contracts in three ways, in order,
sharing one time budget:

1. **An exactly equivalent smaller game** (:func:`reduce_game`).  Outputs
   that only their own definitions mention are dropped
   (:func:`drop_free_outputs`; the robots' sensors in C_E).  Then
   indistinguishable values are merged (:func:`collapse_values`): a
   variable every clause reads only through ``v = c`` / ``v != c`` with
   constants ``c`` from a set M (never in arithmetic, an order comparison
   or against another variable) cannot tell the values outside M apart;
   they become one value, and the variable gets the domain ``0..|M|``.
   Every state maps to one of the quotient with the same clause truth
   values, and the map is onto and respects moves: the games are
   bisimilar, so one is realizable iff the other is (quotients of games by
   bisimulation; Henzinger, Majumdar and Raskin, *A classification of
   symbolic transition systems*, ACM TOCL 2005).  The mission contract
   compares positions only with target and start cells, so a 25-cell
   position becomes a handful of values.
2. **A controlled invariant** when the guarantees have no justice part
   (:mod:`mcsynth.checking.invariant`): SAT proves that the system can
   always answer while keeping its next-state guarantees, one output at a
   time.  Only a proof counts (REALIZABLE); without one the engines decide.
   This is how C_E of five robots is decided (its game is too large for
   either engine within the budget).
3. **A one-player game** (:mod:`mcsynth.engines.oneplayer`): when the
   environment has one move per state, as in the holistic C_S, a lasso per
   initial valuation, found by SAT and verified, proves REALIZABLE.
4. **A portfolio of engines**: the explicit engine when the reduced game
   is small enough to enumerate -- counted without the Boolean variables
   that are functions of the current state (:func:`substitute_definitions`;
   the occupancy bits), which enumeration gets for free -- then the BDD
   engine (symbolic fixpoint, ``dd``) with what is left of the budget.

The answer is UNKNOWN only when every method ran out of budget or gave up;
its reason names what each tried.  The verdict is the engine's on the
reduced game; a counterstrategy of a game that only merged values is
replayed and mapped back to the original values.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.ast import CMP_OPS, Const, Formula, Name, Op, names, prime
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["Collapse", "collapse_values", "drop_free_outputs", "substitute_definitions",
           "Reduction", "reduce_game", "effective_size", "decide_consistency", "ConsistencyResult",
           "DEFAULT_BUDGET", "EXPLICIT_JOINT_LIMIT", "INVARIANT_SHARE"]

#: seconds ``check consistent`` spends on one contract when no --timeout is given
DEFAULT_BUDGET = 60.0
#: share of the budget the controlled-invariant proof may use before the engines
INVARIANT_SHARE = 0.25
#: joint valuations (inputs x outputs of the reduced spec, defined variables
#: not counted) above which the explicit engine is not tried: its game join
#: would not fit in memory
EXPLICIT_JOINT_LIMIT = 1 << 24

_SECTIONS = ("env_init", "sys_init", "env_safety", "sys_safety", "env_justice", "sys_justice")


@dataclass(frozen=True)
class Collapse:
    """The quotient spec and, per collapsed variable, its old values by new code."""

    spec: GR1Spec
    values: dict[str, tuple[int | str | None, ...]]   # None: "any other value"

    @property
    def factor(self) -> float:
        """How many times fewer joint valuations the quotient has."""
        f = 1.0
        for name, vals in self.values.items():
            f *= self.spec_sizes[name] / len(vals)
        return f

    spec_sizes: dict[str, int] = field(default_factory=dict)


def _scan(spec: GR1Spec) -> tuple[dict[str, set[int | str]], set[str]]:
    """Constants each variable is compared with, and the variables read otherwise."""
    consts: dict[str, set[int | str]] = {v.name: set() for v in spec.variables}
    other: set[str] = set()
    seen: set[int] = set()
    stack: list[Formula] = [c.formula for sec in _SECTIONS
                            for c in spec.section(sec)]  # type: ignore[arg-type]
    while stack:
        f = stack.pop()
        if isinstance(f, Name):
            other.add(f.name)
            continue
        if not isinstance(f, Op) or id(f) in seen:
            continue
        seen.add(id(f))
        if f.op in ("=", "!=") and len(f.args) == 2:
            a, b = f.args
            if isinstance(b, Name) and isinstance(a, Const):
                a, b = b, a
            if isinstance(a, Name) and isinstance(b, Const) and not isinstance(b.value, bool):
                consts[a.name].add(b.value)
                continue
        # anything else (order, arithmetic, a variable against a variable, a
        # Boolean used as a proposition) reads every value of the names below
        stack.extend(f.args)
    return consts, other


def collapse_values(spec: GR1Spec) -> Collapse | None:
    """The quotient of ``spec`` by indistinguishable values (module docstring), or None.

    Only non-Boolean variables read exclusively through ``= const`` /
    ``!= const`` are collapsed; None when no variable loses a value.
    """
    consts, other = _scan(spec)
    plan: dict[str, tuple[int | str | None, ...]] = {}
    codes: dict[str, dict[int | str, int]] = {}
    for v in spec.variables:
        d = v.domain
        if d.is_bool or v.name in other:
            continue
        used = consts[v.name]
        legal = [d.decode(c) for c in d.codes()]
        if not all(c in legal for c in used):
            continue
        kept = [c for c in legal if c in used]
        if len(kept) + 1 >= d.size:
            continue
        plan[v.name] = tuple(kept) + (None,)
        codes[v.name] = {c: i for i, c in enumerate(kept)}
    if not plan:
        return None
    memo: dict[int, tuple[Formula, Formula]] = {}

    def rw(f: Formula) -> Formula:
        if not isinstance(f, Op):
            return f
        hit = memo.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        out: Formula
        if f.op in ("=", "!=") and len(f.args) == 2 and (
                (isinstance(f.args[0], Name) and f.args[0].name in plan
                 and isinstance(f.args[1], Const))
                or (isinstance(f.args[1], Name) and f.args[1].name in plan
                    and isinstance(f.args[0], Const))):
            n, c = (f.args if isinstance(f.args[0], Name) else f.args[::-1])
            assert isinstance(n, Name) and isinstance(c, Const)
            out = Op(f.op, (n, Const(codes[n.name][c.value], c.loc)), f.loc)
        else:
            args = tuple(rw(a) for a in f.args)
            out = f if all(a is b for a, b in zip(args, f.args)) else Op(f.op, args, f.loc)
        memo[id(f)] = (f, out)
        return out

    variables = tuple(
        Variable(v.name, Domain.int_range(0, len(plan[v.name]) - 1), v.owner, v.loc)
        if v.name in plan else v for v in spec.variables)
    sections = {sec: tuple(Clause(rw(c.formula), c.loc, c.name)
                           for c in spec.section(sec))  # type: ignore[arg-type]
                for sec in _SECTIONS}
    reduced = GR1Spec(variables, name=spec.name, **sections)  # type: ignore[arg-type]
    return Collapse(reduced, plan, {v.name: v.domain.size for v in spec.variables})


# ---------------------------------------------------------------------------
# outputs nobody reads, and variables that are functions of the others


def _conjuncts(f: Formula) -> list[Formula]:
    return list(f.args) if isinstance(f, Op) and f.op == "&" else [f]


def _definition(lit: Formula, drop: set[str]) -> tuple[str, bool, Formula | None] | None:
    """``y``, ``!y`` or ``y <-> e`` (``e`` not reading ``y``): (y, primed, e or None)."""
    if isinstance(lit, Name) and lit.name in drop:
        return lit.name, lit.primed, None
    if isinstance(lit, Op) and lit.op == "!" and isinstance(lit.args[0], Name) \
            and lit.args[0].name in drop:
        return lit.args[0].name, lit.args[0].primed, None
    if isinstance(lit, Op) and lit.op == "<->":
        for a, b in (lit.args, lit.args[::-1]):
            if isinstance(a, Name) and a.name in drop and a.name not in _support(b):
                return a.name, a.primed, b
    return None


def _support(f: Formula) -> set[str]:
    return {n for n, _ in names(f)}


def _selectors(cond: Formula) -> dict[tuple[str, bool], object]:
    """``v = c`` conjuncts of a condition, by (name, primed)."""
    out: dict[tuple[str, bool], object] = {}
    for c in _conjuncts(cond):
        if isinstance(c, Op) and c.op == "=" and isinstance(c.args[0], Name) \
                and isinstance(c.args[1], Const):
            out[(c.args[0].name, c.args[0].primed)] = c.args[1].value
    return out


def _exclusive(a: Formula, b: Formula) -> bool:
    """Syntactically disjoint conditions: ``v = c`` and ``v = d`` with c != d."""
    sa, sb = _selectors(a), _selectors(b)
    return any(k in sb and sb[k] != v for k, v in sa.items())


def drop_free_outputs(spec: GR1Spec) -> tuple[GR1Spec, tuple[str, ...]]:
    """Drop outputs the system can always set to satisfy the only clauses that mention them.

    A Boolean output ``y`` qualifies when no environment clause and no system
    goal reads it, and every system clause mentioning it is ``cond -> body``
    (or ``body``) with ``cond`` free of such outputs and ``body`` a
    conjunction whose conjuncts naming them are definitions ``y``, ``!y`` or
    ``y <-> e`` of one output each, of the value being chosen (``y`` in an
    init clause, ``y'`` in a safety clause); two clauses defining the same
    output at the same step must have syntactically exclusive conditions
    (``v = c`` against ``v = d``).  Then, whatever the other variables do,
    some value of the dropped outputs meets those clauses, so the game
    without them and their clauses has the same winner -- the
    cone-of-influence argument of model checking (Clarke, Grumberg and
    Peled, *Model Checking*, section 13) with the system's choice made
    explicit.  (The sensors of C_E are such outputs.)
    """
    env_read: set[str] = set()
    for sec in ("env_init", "env_safety", "env_justice", "sys_justice"):
        for c in spec.section(sec):  # type: ignore[arg-type]
            env_read |= _support(c.formula)
    cand = {v.name for v in spec.outputs if v.domain.is_bool and v.name not in env_read}
    while cand:
        defs: dict[tuple[str, str], list[Formula]] = {}
        bad: set[str] = set()
        for sec, want_primed in (("sys_init", False), ("sys_safety", True)):
            for c in spec.section(sec):  # type: ignore[arg-type]
                f = c.formula
                if not (_support(f) & cand):
                    continue
                cond, body = (f.args[0], f.args[1]) if isinstance(f, Op) and f.op == "->" \
                    else (Const(True), f)
                if _support(cond) & cand:
                    bad |= _support(f) & cand
                    continue
                for lit in _conjuncts(body):
                    if not (_support(lit) & cand):
                        continue
                    d = _definition(lit, cand)
                    if d is None or d[1] != want_primed:
                        bad |= _support(lit) & cand
                        continue
                    # what a definition reads is observed: it cannot go
                    if d[2] is not None:
                        bad |= _support(d[2]) & cand
                    defs.setdefault((sec, d[0]), []).append(cond)
        for (_sec, y), conds in defs.items():
            if any(not _exclusive(conds[i], conds[j])
                   for i in range(len(conds)) for j in range(i + 1, len(conds))):
                bad.add(y)
        if not bad:
            break
        cand -= bad
    if not cand:
        return spec, ()
    keep = {sec: tuple(c for c in spec.section(sec)  # type: ignore[arg-type]
                       if not (_support(c.formula) & cand)) for sec in _SECTIONS}
    variables = tuple(v for v in spec.variables if v.name not in cand)
    return GR1Spec(variables, name=spec.name, **keep), tuple(  # type: ignore[arg-type]
        v.name for v in spec.variables if v.name in cand)


def substitute_definitions(spec: GR1Spec) -> tuple[GR1Spec, tuple[str, ...]]:
    """Replace Boolean variables that are functions of the current state by their definition.

    ``y`` qualifies when its owner's init section has ``y <-> e`` and its
    safety section ``y' <-> e'`` (the same ``e``, primed), ``e`` reading
    neither ``y`` nor a primed name nor (for an input) an output.  Every
    move that keeps the owner's safety sets ``y = e``, so on every play that
    matters ``y`` is ``e``: substituting it everywhere and dropping the two
    clauses leaves a game with the same winner (the occupancy bits
    ``free_p`` of C_E and C_S are such variables).
    """
    owner = {v.name: v.owner for v in spec.variables}
    sub: dict[tuple[str, bool], Formula] = {}
    defining: dict[str, tuple[int, int]] = {}
    for who in ("env", "sys"):
        inits: dict[str, tuple[Formula, int]] = {}
        for c in spec.section(f"{who}_init"):  # type: ignore[arg-type]
            f = c.formula
            if isinstance(f, Op) and f.op == "<->" and isinstance(f.args[0], Name) \
                    and not f.args[0].primed and owner.get(f.args[0].name) == who \
                    and spec.var(f.args[0].name).domain.is_bool:
                inits.setdefault(f.args[0].name, (f.args[1], id(c)))
        for c in spec.section(f"{who}_safety"):  # type: ignore[arg-type]
            f = c.formula
            if not (isinstance(f, Op) and f.op == "<->" and isinstance(f.args[0], Name)
                    and f.args[0].primed and f.args[0].name in inits):
                continue
            y = f.args[0].name
            e, cid = inits[y]
            if (y, False) in sub or any(pr for _, pr in names(e)):
                continue
            try:
                if prime(e) != f.args[1]:
                    continue
            except ValueError:
                continue
            if who == "env" and any(owner.get(n) != "env" for n in _support(e)):
                continue
            sub[(y, False)] = e
            sub[(y, True)] = f.args[1]
            defining[y] = (cid, id(c))
    # a definition may not read another substituted name (no chains, no cycles)
    defined = {n for n, _ in sub}
    for n in list(defined):
        if _support(sub[(n, False)]) & defined:
            del sub[(n, False)], sub[(n, True)]
    defined = {n for n, _ in sub}
    if not defined:
        return spec, ()
    drop_clauses = {i for n in defined for i in defining[n]}
    memo: dict[int, tuple[Formula, Formula]] = {}

    def rw(f: Formula) -> Formula:
        if isinstance(f, Name):
            return sub.get((f.name, f.primed), f)
        if not isinstance(f, Op):
            return f
        hit = memo.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        args = tuple(rw(a) for a in f.args)
        out = f if all(a is b for a, b in zip(args, f.args)) else Op(f.op, args, f.loc)
        memo[id(f)] = (f, out)
        return out

    keep = {sec: tuple(Clause(rw(c.formula), c.loc, c.name)
                       for c in spec.section(sec)  # type: ignore[arg-type]
                       if id(c) not in drop_clauses)
            for sec in _SECTIONS}
    variables = tuple(v for v in spec.variables if v.name not in defined)
    return GR1Spec(variables, name=spec.name, **keep), tuple(  # type: ignore[arg-type]
        v.name for v in spec.variables if v.name in defined)


@dataclass(frozen=True)
class Reduction:
    """The game actually solved: ``spec`` after the three exact reductions."""

    spec: GR1Spec
    dropped: tuple[str, ...] = ()
    substituted: tuple[str, ...] = ()
    collapse: Collapse | None = None

    @property
    def only_collapsed(self) -> bool:
        """Same variables as the original (a play of ``spec`` maps back value by value)."""
        return not self.dropped and not self.substituted

    def describe(self, original: GR1Spec) -> str:
        parts = []
        if self.dropped:
            parts.append(f"{len(self.dropped)} free outputs dropped ({', '.join(self.dropped[:4])}"
                         + (", ..." if len(self.dropped) > 4 else "") + ")")
        if self.substituted:
            parts.append(f"{len(self.substituted)} defined variables substituted "
                         f"({', '.join(self.substituted[:4])}"
                         + (", ..." if len(self.substituted) > 4 else "") + ")")
        if self.collapse is not None:
            parts.append("values merged: " + ", ".join(
                f"{n} {original.var(n).domain.size} -> {len(v)}"
                for n, v in self.collapse.values.items()))
        return "; ".join(parts) + f"; {_magnitude(_joint(original))} -> " \
            f"{_magnitude(_joint(self.spec))} joint valuations"


def _magnitude(n: int) -> str:
    """``n`` to three digits; as a power of two beyond a float (a 30x30 C_E has ~2^4000)."""
    if n.bit_length() < 1000:
        return f"{n:.3g}"
    return f"2^{n.bit_length() - 1}"


def reduce_game(spec: GR1Spec) -> Reduction | None:
    """:func:`drop_free_outputs`, then :func:`collapse_values`.

    Defined variables stay: the explicit engine enumerates a function of
    the state at no cost, while inlining its definition into every clause
    that reads it makes each clause slower to evaluate (C_E: 1 s with the
    occupancy bits, 50 s with them substituted).
    """
    s1, dropped = drop_free_outputs(spec)
    col = collapse_values(s1)
    if not dropped and col is None:
        return None
    return Reduction(col.spec if col is not None else s1, dropped, (), col)


def effective_size(spec: GR1Spec) -> int:
    """Joint valuations of ``spec`` without its defined variables (what enumeration costs)."""
    return _joint(substitute_definitions(spec)[0])


@dataclass(frozen=True)
class ConsistencyResult:
    """The engines' answer: an engine :class:`~mcsynth.engines.base.Result` and what was tried."""

    result: Any
    tried: tuple[str, ...]
    reduced: Reduction | None = None
    seconds: float = 0.0


def _joint(spec: GR1Spec) -> int:
    n = 1
    for v in spec.variables:
        n *= v.domain.size
    return n


def _run(engine_name: str, spec: GR1Spec, timeout: float | None, *,
         own_cone: bool = False, one_player: bool = True) -> Any:
    """``one_player=False``: the explicit engine skips the lasso search (tried already)."""
    from mcsynth.synthesis.registry import get_engine
    from mcsynth.engines.base import Result, Status
    engine = get_engine(engine_name)
    try:
        if engine_name == "explicit" and (own_cone or not one_player):
            # with own_cone the free outputs are gone already; the engine's own
            # cone of influence would drop the remaining unread outputs with the
            # clauses that constrain them and rebuild them by a forward search
            # over the strategy, which is the slow part for C_E (60 s against
            # 0.06 s for the 9-cell C_E solved as it is)
            from mcsynth.synthesis.explicit import synthesize
            return synthesize(spec, strategy=False, timeout=timeout, reduce=not own_cone,
                              one_player=one_player)
        if engine_name == "bdd" and timeout is not None:
            return _bounded(engine_name, spec, timeout)
        return engine.synthesize(spec, strategy=False, timeout=timeout)
    except TimeoutExpired as e:
        return Result(Status.UNKNOWN, engine.name, reason=e.message)
    except McsynthError:
        raise
    except Exception as e:  # noqa: BLE001 - an engine's limit must not hide the others
        return Result(Status.UNKNOWN, engine.name,
                      reason=f"{engine.name} gave up: {type(e).__name__}: {e}")


def _child(engine_name: str, spec: GR1Spec, timeout: float, conn: Any) -> None:
    from mcsynth.synthesis.registry import get_engine
    try:
        r = get_engine(engine_name).synthesize(spec, strategy=False, timeout=timeout)
        conn.send((r.status.value, r.reason,
                   {k: v for k, v in r.stats.items() if isinstance(v, (int, float, str, bool))}))
    except Exception as e:  # noqa: BLE001 - reported to the parent as the engine's failure
        conn.send(("unknown", f"{engine_name} gave up: {type(e).__name__}: {e}", {}))
    finally:
        conn.close()


def _bounded(engine_name: str, spec: GR1Spec, timeout: float) -> Any:
    """The engine's verdict in a forked process that is stopped when ``timeout`` is spent.

    The BDD engine checks its deadline between fixpoint iterations only;
    building the transition relation of a large contract (C_E of five
    robots) can take far longer than any budget, so the budget is enforced
    from outside.  Only the verdict comes back (bdd gives no counterstrategy).
    """
    import multiprocessing as mp
    from mcsynth.engines.base import Result, Status
    ctx = mp.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(engine_name, spec, timeout, send), daemon=True)
    proc.start()
    send.close()
    try:
        if recv.poll(timeout + 1.0):
            status, reason, stats = recv.recv()
            return Result(Status(status), engine_name, reason=reason, stats=stats)
        return Result(Status.UNKNOWN, engine_name,
                      reason=f"{engine_name} did not finish within {timeout:.3g} s")
    except EOFError:
        return Result(Status.UNKNOWN, engine_name, reason=f"{engine_name} died")
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join(5)
        recv.close()


def _invariant(game: GR1Spec, budget: float) -> Any:
    """A controlled-invariant proof of ``game`` (no system goals), or why there is none."""
    from mcsynth.checking.invariant import prove_safety_realizable
    try:
        proof = prove_safety_realizable(game, timeout=budget * INVARIANT_SHARE)
    except TimeoutExpired:
        return "invariant -> unknown: out of its share of the budget"
    if proof is None:
        return "invariant -> unknown: no controlled invariant found"
    return proof


def _one_player(spec: GR1Spec, budget: float) -> Any:
    """A verified REALIZABLE when the environment has one move per state, else None.

    The holistic C_S is such a game (:mod:`mcsynth.engines.oneplayer`): far
    beyond enumeration (1.8e32 joint valuations on 25 cells and 5 robots),
    decided by a lasso per initial valuation in seconds.  Tried on the
    original spec, so the machine is verified against the contract itself;
    given half the budget, since it never answers UNREALIZABLE.
    """
    from mcsynth.engines.base import InitSemantics
    from mcsynth.engines.oneplayer_gate import worth_trying
    if not worth_trying(spec, InitSemantics.ALL_ENV_EXIST_SYS_INIT):
        return None
    from mcsynth.engines.oneplayer import synthesize_one_player
    got = synthesize_one_player(spec, timeout=budget / 2)
    if got is not None:
        got.strategy = None     # consistency only; the machine was verified
    return got


def decide_consistency(spec: GR1Spec, *, engine: str | None = None,
                       budget: float | None = None,
                       progress: Callable[[str], None] | None = None) -> ConsistencyResult:
    """Realizability of ``spec`` within ``budget`` seconds (see module docstring).

    ``engine``: use that engine alone (on the reduced game when there is
    one).  Otherwise explicit (when the game is small enough), then bdd.
    """
    from mcsynth.synthesis.registry import available_engines
    from mcsynth.engines.base import Result, Status
    t0 = time.monotonic()
    total = DEFAULT_BUDGET if budget is None else budget
    red = reduce_game(spec)
    game = red.spec if red is not None else spec
    have = available_engines()
    if engine is not None:
        order = [engine]
    else:
        order = [e for e in ("explicit", "bdd") if e in have]
        if "explicit" in order and effective_size(game) > EXPLICIT_JOINT_LIMIT:
            order.remove("explicit")
        if not order:
            order = list(have[:1])
    tried: list[str] = []
    res: Any = None
    if engine is None and not game.sys_justice:
        proof = _invariant(game, total)
        if isinstance(proof, str):
            tried.append(proof)
        else:
            r = Result(Status.REALIZABLE, "invariant", reason=proof.describe(),
                       stats={"sat_queries": proof.queries,
                              "proof_seconds": round(proof.seconds, 3), **proof.stats})
            return ConsistencyResult(r, ("invariant -> realizable",), red,
                                     time.monotonic() - t0)
    if engine is None:
        got = _one_player(spec, total)
        if got is not None:
            return ConsistencyResult(got, ("one-player lasso search -> realizable",), red,
                                     time.monotonic() - t0)
    for name in order:
        left = total - (time.monotonic() - t0)
        if left <= 0:
            break
        if progress is not None:
            progress(name)
        res = _run(name, game, left, own_cone=red is not None and bool(red.dropped),
                   one_player=engine is not None)
        why = f": {res.reason}" if res.reason else ""
        tried.append(f"{name}{' on the reduced game' if red is not None else ''}"
                     f" -> {res.status.value}{why}")
        if res.status != Status.UNKNOWN:
            break
    if res is None:
        res = Result(Status.UNKNOWN, order[0] if order else "none",
                     reason=f"no engine could start within {total:g} s")
    elif res.status == Status.UNKNOWN:
        skipped = [e for e in ("explicit",) if e in have and e not in order]
        note = (f" (explicit not tried: {effective_size(game):.3g} joint valuations)"
                if skipped else "")
        res = Result(Status.UNKNOWN, res.engine,
                     reason=f"no verdict within the budget of {total:g} s: "
                     + "; ".join(tried) + note, stats=dict(res.stats))
    return ConsistencyResult(res, tuple(tried), red, time.monotonic() - t0)
