"""The checks of a system file, as proof obligations with verdicts and evidence.

A ``check`` statement of a native ``.mcs`` file becomes one or more
:class:`Obligation` s, each ``OK`` / ``FAILS`` / ``UNKNOWN``:

* ``check compatible C`` -- some environment satisfies A: a lasso witness
  (on failure, a minimal set of contradictory assumptions);
* ``check consistent C`` -- realizability of A -> G through the engine
  registry (:func:`mcsynth.synthesis.registry.get_engine`); on failure the engine's
  counterstrategy and unrealizable core;
* ``check C <= D`` -- refinement, as two obligations: D's assumptions imply
  C's (A_D => A_C) and, under them, C's guarantees imply D's
  (A_D & (A_C -> G_C) => G_D); a counterexample lasso for the half that fails;
* ``check P <= C1 || ... || Cn`` (or ``C1 || ... || Cn <= P``) -- the parts
  implement P; OCRA's obligations (Cimatti and Tonetta, *A property-based
  proof system for contract-based design*, SEAA 2012), reported separately:
  *correct implementation* ``A_P & AND_i (A_i -> G_i) => G_P`` and, for each
  part j, *correct environment* ``A_P & AND_{i != j} (A_i -> G_i) => A_j``;
* ``check well_separated C`` -- Spectra's check (Maoz and Ringert, *On
  well-separation of GR(1) specifications*, FSE 2016): can the system force
  the environment to violate its assumptions?  Decided as the realizability
  of C with the system goal ``[]<> false``; realizable means not separated;
* ``check vacuity C`` -- A is satisfiable, and no assumption is implied by
  the other assumptions.

Validity questions go to :func:`mcsynth.contracts.decide` (explicit lasso
search or SAT BMC).  Every conclusion drawn from a conjunction is first
asked of the whole conjunction (one query when it holds), then clause by
clause to name the clause that fails, its kind (initial / safety /
liveness), its side (assumption / guarantee) and the contract it belongs to.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Literal, Sequence

from mcsynth import limits
from mcsynth.checking.consistency import Collapse, Reduction, decide_consistency
from mcsynth.checking.fragment import holds_many, holds_on_lasso, normalize
from mcsynth.checking.lasso import Lasso, SearchResult
from mcsynth.contracts import (
    Method, TraceContract, clause_formula, compose, conjoin, decide, merge_variables, quotient,
)
from mcsynth.errors import Loc, McsynthError, SpecError, TimeoutExpired
from mcsynth.logic.ast import FALSE, Formula, Op, conj, names, neg
from mcsynth.logic.domains import Variable
from mcsynth.logic.printer import format_contract_expr, format_formula
from mcsynth.logic.spec import (
    CheckDecl, Clause, Contract, ContractExpr, ContractOp, ContractRef, Module,
)

__all__ = ["Obligation", "Verdict", "FailKind", "run_checks", "check_decl", "Options"]

Verdict = Literal["OK", "FAILS", "UNKNOWN"]
FailKind = Literal["initial", "safety", "liveness"]
Side = Literal["assumption", "guarantee"]
Value = bool | int | str

_KIND: dict[str, FailKind] = {"init": "initial", "safety": "safety", "justice": "liveness"}


def _kind_word(kind: str | None) -> FailKind | None:
    return _KIND.get(kind or "")


@dataclass(frozen=True)
class Obligation:
    """One proof obligation: its verdict and, for a failure, the evidence.

    ``id`` is stable within a check (``impl``, ``env:C1``, ``assumptions``,
    ``guarantees``, ``compatible``, ``consistent``, ``well_separated``,
    ``vacuity:satisfiable``, ``vacuity:redundant``).  ``clause`` is the
    clause that fails (``contract`` owns it, ``side`` says which part of
    it); ``trace``/``loop`` the lasso; ``failing`` all failing clauses.
    """

    check: str
    id: str
    title: str
    verdict: Verdict
    kind: FailKind | None = None
    clause: Clause | None = None
    contract: str | None = None
    side: Side | None = None
    trace: tuple[dict[str, Value], ...] = ()
    loop: int | None = None
    variables: tuple[str, ...] = ()
    message: str = ""
    loc: Loc | None = None
    failing: tuple[tuple[str, Clause | None], ...] = ()
    blame: tuple[str, ...] = ()
    evidence: dict[str, Any] = field(default_factory=dict, compare=False)
    # what the trace satisfies (e.g. hypothesis & !clause), over ``scope``: for replay
    claim: Formula | None = field(default=None, compare=False, repr=False)
    scope: tuple[Variable, ...] = field(default=(), compare=False, repr=False)

    def lasso_value(self) -> Lasso:
        return Lasso(self.trace, self.loop if self.loop is not None else len(self.trace) - 1)


@dataclass(frozen=True)
class Options:
    """How to decide: model-checking ``method``, synthesis ``engine``, ``timeout`` per query."""

    method: Method = "auto"
    engine: str | None = None
    timeout: float | None = None


# ---------------------------------------------------------------------------
# items: the conjuncts of an assertion, each traced back to its clause


@dataclass(frozen=True)
class _Item:
    formula: Formula
    kind: str | None        # init / safety / justice; None: a whole formula
    clause: Clause | None
    owner: str


@dataclass(frozen=True)
class _Part:
    name: str
    variables: tuple[Variable, ...]
    A: tuple[_Item, ...]
    G: tuple[_Item, ...]          # unsaturated guarantees
    contract: Contract | None

    @property
    def a(self) -> Formula:
        return conj([i.formula for i in self.A])

    @property
    def g(self) -> Formula:
        return conj([i.formula for i in self.G])

    @property
    def implication(self) -> Formula:
        return Op("->", (self.a, self.g))


# one formula object per clause, so that the model checkers' identity-keyed
# memos recognise a clause in every obligation it takes part in
_CLAUSE_FORMULAS: dict[tuple[str, int], tuple[Clause, Formula]] = {}


def _clause_formula(kind: str, c: Clause) -> Formula:
    hit = _CLAUSE_FORMULAS.get((kind, id(c)))
    if hit is not None and hit[0] is c:
        return hit[1]
    f = clause_formula(kind, c)
    if len(_CLAUSE_FORMULAS) > 200000:
        _CLAUSE_FORMULAS.clear()
    _CLAUSE_FORMULAS[(kind, id(c))] = (c, f)
    return f


def _items(owner: str, a: Any) -> tuple[_Item, ...]:
    return tuple(_Item(_clause_formula(k, c), k, c, owner) for k, c in a.clauses())


def _part(expr: ContractExpr, module: Module) -> _Part:
    if isinstance(expr, ContractRef):
        try:
            c = module.contract(expr.name)
        except KeyError:
            raise SpecError(f'unknown contract "{expr.name}"; the contracts are: '
                            + ", ".join(module.names), expr.loc) from None
        return _Part(c.name, c.variables, _items(c.name, c.assumptions),
                     _items(c.name, c.guarantees), c)
    t = _trace_contract(expr, module)
    text = format_contract_expr(expr)
    return _Part(text, t.variables, (_Item(t.A, None, None, text),),
                 (_Item(t.G, None, None, text),), None)


def _trace_contract(expr: ContractExpr, module: Module) -> TraceContract:
    if isinstance(expr, ContractRef):
        p = _part(expr, module)
        assert p.contract is not None
        return TraceContract.from_contract(p.contract)
    args = [_trace_contract(a, module) for a in expr.args]
    if expr.op == "||":
        return compose(*args)
    if expr.op == "&&":
        return conjoin(*args)
    return quotient(args[0], args[1])


def _named(expr: ContractExpr, module: Module, what: str) -> Contract:
    if not isinstance(expr, ContractRef):
        raise SpecError(f"check {what} needs a contract name, not an expression", expr.loc)
    c = _part(expr, module).contract
    assert c is not None
    return c


# ---------------------------------------------------------------------------
# proving "hypothesis => each item", with blame


class _Prover:
    def __init__(self, opts: Options) -> None:
        self.opts = opts
        self.queries = 0
        self.claims: dict[int, Formula] = {}

    def decide(self, f: Formula, variables: Sequence[Variable]) -> SearchResult:
        self.queries += 1
        try:
            return decide(f, variables, method=self.opts.method, timeout=self.opts.timeout)
        except TimeoutExpired as e:
            return SearchResult("unknown", reason=e.message)

    def entails(self, hyp: Formula, items: Sequence[_Item], variables: Sequence[Variable]
                ) -> tuple[Verdict, list[tuple[_Item, Lasso]], str]:
        """OK if ``hyp`` implies every item; else the failing items with counterexamples."""
        if not items:
            return "OK", [], ""
        whole = self.decide(conj([hyp, neg(conj([i.formula for i in items]))]), variables)
        if whole.status == "unsat":
            return "OK", [], ""
        failing: list[tuple[_Item, Lasso]] = []
        if whole.status == "sat" and whole.lasso is not None:
            # the counterexample of the conjunction names the items it violates
            lasso = whole.lasso
            ok = holds_many([it.formula for it in items], variables, lasso.trace, lasso.loop)
            failing = [(it, lasso) for it, good in zip(items, ok) if not good]
            if failing:
                self.claims[id(lasso)] = conj([hyp, neg(failing[0][0].formula)])
                return "FAILS", failing, ""
        unknown = whole.reason if whole.status == "unknown" else ""
        for it in items:
            claim = conj([hyp, neg(it.formula)])
            r = self.decide(claim, variables)
            if r.status == "sat" and r.lasso is not None:
                self.claims[id(r.lasso)] = claim
                failing.append((it, r.lasso))
                break  # one counterexample explains the obligation
            elif r.status == "unknown":
                unknown = unknown or r.reason
        if failing:
            return "FAILS", failing, ""
        if unknown:
            return "UNKNOWN", [], unknown
        # each item holds but the conjunction did not: only possible for
        # whole-formula items split differently; report the whole as unknown
        return "UNKNOWN", [], "the conjunction and its parts disagree"


def _kind_of(item: _Item, variables: Sequence[Variable], lasso: Lasso) -> FailKind:
    if item.kind is not None:
        return _KIND[item.kind]
    # a whole formula: the first conjunct that fails on the lasso decides
    f = item.formula
    parts = f.args if isinstance(f, Op) and f.op == "&" else (f,)
    for p in parts:
        if not holds_on_lasso(p, variables, lasso.trace, lasso.loop):
            _, atoms = normalize(p)
            kinds = {a.kind for a in atoms}
            if kinds <= {"init"}:
                return "initial"
            if "recur" in kinds:
                return "liveness"
            return "safety"
    return "liveness"


def _relevant(item: _Item, lasso: Lasso, variables: Sequence[Variable], limit: int = 12
              ) -> tuple[str, ...]:
    first = [n for n, _ in sorted(names(item.formula))]
    order = [v.name for v in variables]
    head = [n for n in order if n in set(first)]
    rest = [n for n in order if n not in set(head)
            and len({repr(s.get(n)) for s in lasso.trace}) > 1]
    return tuple((head + rest)[:max(limit, len(head))])


def _describe(item: _Item) -> str:
    if item.clause is None:
        return f"the formula of {item.owner}"
    c = item.clause
    word = {"init": "init", "safety": "always", "justice": "infinitely often"}[item.kind or "init"]
    return f"{item.owner}: {word} {format_formula(c.formula)} ({c.describe()})"


def _failure(check: str, oid: str, title: str, side: Side, failing: list[tuple[_Item, Lasso]],
             variables: Sequence[Variable], loc: Loc | None, message: str, pr: "_Prover",
             blame: Callable[[Lasso], tuple[str, ...]] | None = None) -> Obligation:
    item, lasso = failing[0]
    return Obligation(
        check, oid, title, "FAILS", _kind_of(item, variables, lasso), item.clause, item.owner,
        side, lasso.trace, lasso.loop, _relevant(item, lasso, variables), message, loc,
        tuple((it.owner, it.clause) for it, _ in failing),
        blame(lasso) if blame else (item.owner,),
        claim=pr.claims.get(id(lasso)), scope=tuple(variables))


def _verdict(check: str, oid: str, title: str, verdict: Verdict, loc: Loc | None,
             message: str = "", **kw: Any) -> Obligation:
    return Obligation(check, oid, title, verdict, loc=loc, message=message, **kw)


# ---------------------------------------------------------------------------
# the checks


def _check_refines(decl: CheckDecl, module: Module, pr: _Prover) -> list[Obligation]:
    left, right = decl.args
    # a named contract against a composition: the parts implement it (OCRA);
    # anything else is the algebra's refinement, left refines right
    for parent_expr, parts_expr in ((left, right), (right, left)):
        if isinstance(parent_expr, ContractRef) and isinstance(parts_expr, ContractOp) \
                and parts_expr.op == "||":
            return _check_decomposition(decl, parent_expr, parts_expr, module, pr)
    return _check_plain_refinement(decl, left, right, module, pr)


def _check_plain_refinement(decl: CheckDecl, left: ContractExpr, right: ContractExpr,
                            module: Module, pr: _Prover) -> list[Obligation]:
    c, d = _part(left, module), _part(right, module)
    vs = merge_variables(c.variables, d.variables)
    rel = f"{c.name} <= {d.name}"
    out: list[Obligation] = []
    verdict, failing, why = pr.entails(d.a, c.A, vs)
    title = f"{rel}: the assumptions of {d.name} imply those of {c.name}"
    if verdict == "FAILS":
        out.append(_failure("refines", "assumptions", title, "assumption", failing, vs, decl.loc,
                            f"{c.name} assumes more than {d.name}: a run allowed by "
                            f"{d.name}'s assumptions violates one of {c.name}'s", pr))
    else:
        out.append(_verdict("refines", "assumptions", title, verdict, decl.loc, why))
    hyp = conj([d.a, c.implication])
    verdict, failing, why = pr.entails(hyp, d.G, vs)
    title = f"{rel}: under {d.name}'s assumptions, {c.name}'s guarantees imply {d.name}'s"
    if verdict == "FAILS":
        out.append(_failure("refines", "guarantees", title, "guarantee", failing, vs, decl.loc,
                            f"{c.name} guarantees less than {d.name}: a run of {c.name} "
                            f"within {d.name}'s assumptions violates one of {d.name}'s "
                            "guarantees", pr, blame=_fixed(c.name)))
    else:
        out.append(_verdict("refines", "guarantees", title, verdict, decl.loc, why))
    return out


def _fixed(name: str) -> Callable[[Lasso], tuple[str, ...]]:
    return lambda _lasso: (name,)


def _check_decomposition(decl: CheckDecl, parent_expr: ContractExpr, parts_expr: ContractOp,
                         module: Module, pr: _Prover) -> list[Obligation]:
    parent = _part(parent_expr, module)
    parts = [_part(a, module) for a in parts_expr.args]
    vs = merge_variables(parent.variables, *(p.variables for p in parts))
    composed = ' || '.join(p.name for p in parts)
    # the label as the check is written (both orders state the same decomposition)
    rel = (f"{composed} <= {parent.name}" if decl.args and decl.args[0] is parts_expr
           else f"{parent.name} <= {composed}")
    out: list[Obligation] = []

    def broken(lasso: Lasso) -> tuple[str, ...]:
        return tuple(p.name for p in parts
                     if not holds_on_lasso(p.a, vs, lasso.trace, lasso.loop))

    hyp = conj([parent.a] + [p.implication for p in parts])
    verdict, failing, why = pr.entails(hyp, parent.G, vs)
    title = f"{rel}: correct implementation (the parts guarantee {parent.name})"
    if verdict == "FAILS":
        ob = _failure("refines", "impl", title, "guarantee", failing, vs, decl.loc,
                      f"the composition of {', '.join(p.name for p in parts)} does not "
                      f"guarantee {parent.name}: on this run {parent.name}'s assumptions and "
                      "every part's contract hold, yet a guarantee fails", pr)
        # parts whose assumptions fail on the run promise nothing on it: they
        # are to blame; otherwise the parts' guarantees are too weak together
        out_of_contract = broken(ob.lasso_value())
        if out_of_contract:
            ob = replace(ob, side="assumption", blame=out_of_contract,
                         message=ob.message + "; on this run the assumptions of "
                         + ", ".join(out_of_contract) + " fail, so they promise nothing")
        else:
            ob = replace(ob, blame=tuple(p.name for p in parts))
        out.append(ob)
    else:
        out.append(_verdict("refines", "impl", title, verdict, decl.loc, why))
    for j, pj in enumerate(parts):
        hyp = conj([parent.a] + [p.implication for i, p in enumerate(parts) if i != j])
        verdict, failing, why = pr.entails(hyp, pj.A, vs)
        title = f"{rel}: correct environment of {pj.name}"
        oid = f"env:{pj.name}"
        if verdict == "FAILS":
            out.append(_failure(
                "refines", oid, title, "assumption", failing, vs, decl.loc,
                f"{pj.name} assumes something that {parent.name}'s assumptions and the other "
                "parts do not ensure", pr, blame=_fixed(pj.name)))
        else:
            out.append(_verdict("refines", oid, title, verdict, decl.loc, why))
    return out


def _check_compatible(decl: CheckDecl, module: Module, pr: _Prover) -> list[Obligation]:
    p = _part(decl.args[0], module)
    title = f"compatible {p.name}: some environment satisfies its assumptions"
    r = pr.decide(p.a, p.variables)
    if r.status == "sat" and r.lasso is not None:
        return [_verdict("compatible", "compatible", title, "OK", decl.loc,
                         trace=r.lasso.trace, loop=r.lasso.loop,
                         variables=tuple(v.name for v in p.variables),
                         claim=p.a, scope=tuple(p.variables))]
    if r.status == "unknown":
        return [_verdict("compatible", "compatible", title, "UNKNOWN", decl.loc, r.reason)]
    core = _unsat_core(p.A, p.variables, pr)
    first = core[0] if core else None
    msg = "the assumptions are contradictory"
    if core:
        msg += ": " + "; ".join(_describe(i) for i in core)
    return [_verdict("compatible", "compatible", title, "FAILS", decl.loc, msg,
                     kind=_kind_word(first.kind) if first else None,
                     clause=first.clause if first else None, contract=p.name,
                     side="assumption", failing=tuple((i.owner, i.clause) for i in core),
                     blame=(p.name,))]


def _unsat_core(items: Sequence[_Item], variables: Sequence[Variable], pr: _Prover
                ) -> list[_Item]:
    """A minimal unsatisfiable subset, by deletion (Chinneck and Dravnieks 1991)."""
    core = list(items)
    i = 0
    while i < len(core):
        trial = core[:i] + core[i + 1:]
        if pr.decide(conj([t.formula for t in trial]), variables).status == "unsat":
            core = trial
        else:
            i += 1
    return core


def _engine(opts: Options) -> Any:
    from mcsynth.synthesis.registry import available_engines, get_engine
    name = opts.engine
    if name is None:
        have = available_engines()
        name = "explicit" if "explicit" in have or not have else have[0]
    return get_engine(name)


def _synth(spec: Any, opts: Options) -> Any:
    from mcsynth.engines.base import Result, Status
    engine = _engine(opts)
    try:
        return engine.synthesize(spec, strategy=False, timeout=opts.timeout)
    except TimeoutExpired as e:
        return Result(Status.UNKNOWN, engine.name, reason=e.message)
    except McsynthError:
        raise
    except Exception as e:  # noqa: BLE001 - an engine bug must not hide the other checks
        return Result(Status.UNKNOWN, engine.name,
                      reason=f"internal error in engine {engine.name}: {type(e).__name__}: {e}")


def _check_consistent(decl: CheckDecl, module: Module, pr: _Prover, opts: Options
                      ) -> list[Obligation]:
    expr = decl.args[0]
    if not isinstance(expr, ContractRef):
        p = _part(expr, module)
        title = f"consistent {p.name}: its guarantees admit some behaviour"
        r = pr.decide(p.g, p.variables)
        verdict: Verdict = "OK" if r.status == "sat" else \
            "FAILS" if r.status == "unsat" else "UNKNOWN"
        return [_verdict("consistent", "consistent", title, verdict, decl.loc, r.reason,
                         contract=p.name, side="guarantee" if verdict == "FAILS" else None)]
    c = _named(expr, module, "consistent")
    title = f"consistent {c.name}: A -> G is realizable"
    spec = c.to_spec()
    dec = decide_consistency(spec, engine=opts.engine, budget=opts.timeout)
    res = dec.result
    status = res.status.value
    ev = {"engine": res.engine, **{k: v for k, v in res.stats.items()
                                   if isinstance(v, (int, float, str, bool))}}
    if dec.reduced is not None:
        ev["reduced"] = dec.reduced.describe(spec)
    if len(dec.tried) > 1:
        ev["tried"] = "; ".join(dec.tried)
    original = _original_clauses(spec, dec.reduced)
    if status == "realizable":
        return [_verdict("consistent", "consistent", title, "OK", decl.loc, evidence=ev)]
    if status == "unknown":
        return [_verdict("consistent", "consistent", title, "UNKNOWN", decl.loc,
                         res.reason or "the engine gave no answer", evidence=ev)]
    core = tuple(original.get(_clause_key(cl), cl) for cl in (res.core or ()))
    first = core[0] if core else None
    kind: FailKind | None = None
    if first is not None:
        for sec, cl in spec.all_clauses():
            if cl == first and cl.loc == first.loc:
                kind = _KIND[sec.split("_")[1]]
                break
    msg = "unrealizable: the environment can defeat every strategy"
    if res.reason:
        msg += f" ({res.engine}: {res.reason})"
    if core:
        msg += "; unrealizable core: " + "; ".join(
            f"{format_formula(cl.formula)} ({cl.describe()})" for cl in core)
    extra: dict[str, Any] = {}
    if res.counterstrategy is not None:
        ev["counterstrategy"] = type(res.counterstrategy).__name__
        red = dec.reduced
        # a play of a game with fewer variables does not map back to C's
        play = None if red is not None and not red.only_collapsed else \
            _play(res.counterstrategy, c, red.spec if red is not None else None)
        if play is not None and red is not None and red.collapse is not None:
            play = replace(play, trace=_expand(play.trace, spec, red.collapse),
                           clause=original.get(_clause_key(play.clause), play.clause)
                           if play.clause is not None else None)
        if play is not None:
            # the environment's winning play against a system that answers legally
            extra = {"trace": play.trace, "loop": play.loop,
                     "variables": tuple(v.name for v in c.variables)}
            msg += f"; the counterstrategy wins this play ({play.kind}" + \
                (f": {play.message})" if play.message else ")")
            if first is None and play.clause is not None:
                first = play.clause
            if kind is None:
                play_kinds: dict[str, FailKind] = {
                    "init": "initial", "safety": "safety", "deadlock": "safety",
                    "liveness": "liveness"}
                kind = play_kinds.get(play.kind)
    return [_verdict("consistent", "consistent", title, "FAILS", decl.loc, msg,
                     kind=kind, clause=first, contract=c.name, side="guarantee",
                     failing=tuple((c.name, cl) for cl in core), blame=(c.name,), evidence=ev,
                     **extra)]


def _play(cs: Any, c: Contract, game: Any = None) -> Any:
    """Replay an engine's counterstrategy (of ``game``, default C's spec) against
    the first legal system answer."""
    try:
        from mcsynth.synthesis.counter import CounterStrategy, replay
    except ImportError:  # pragma: no cover - the counterstrategy module ships with mcsynth
        return None
    if not isinstance(cs, CounterStrategy):
        return None
    play = replay(cs, game if game is not None else c.to_spec(), max_steps=1000)
    return play if play.kind != "max_steps" else None


def _clause_key(c: Clause) -> tuple[str | None, str]:
    return c.name, str(c.loc)


def _original_clauses(spec: Any, red: Reduction | None) -> dict[tuple[str | None, str], Clause]:
    """Clauses of ``spec`` by label and location, which the reductions keep."""
    if red is None:
        return {}
    return {_clause_key(cl): cl for _, cl in spec.all_clauses()}


def _expand(trace: Sequence[dict[str, Value]], spec: Any, red: Collapse
            ) -> tuple[dict[str, Value], ...]:
    """A play of the quotient game as values of the original variables.

    A merged code stands for every value no clause names; any of them is
    an equally good witness (the games are bisimilar), so the first is shown.
    """
    back: dict[str, list[Value]] = {}
    for name, vals in red.values.items():
        d = spec.var(name).domain
        named = {x for x in vals if x is not None}
        # the merged code exists only when some value is unnamed
        spare: Value = next((d.decode(c) for c in d.codes() if d.decode(c) not in named),
                            d.decode(d.lo))
        back[name] = [spare if x is None else x for x in vals]
    return tuple({k: (back[k][int(v)] if k in back else v) for k, v in st.items()}
                 for st in trace)


def _check_well_separated(decl: CheckDecl, module: Module, opts: Options) -> list[Obligation]:
    expr = decl.args[0]
    if not isinstance(expr, ContractRef):
        text = format_contract_expr(expr)
        return [_verdict("well_separated", "well_separated", f"well_separated {text}",
                         "UNKNOWN", decl.loc, "well-separation is a property of a GR(1) game; "
                         f"{text} is a combination of contracts, outside GR(1)")]
    c = _named(expr, module, "well_separated")
    title = f"well_separated {c.name}: the system cannot force the environment to violate " \
            "its assumptions"
    spec = c.to_spec().with_sections(sys_justice=(Clause(FALSE, c.loc, "false"),))
    res = _synth(spec, opts)
    status = res.status.value
    ev = {"engine": res.engine}
    if status == "unrealizable":
        return [_verdict("well_separated", "well_separated", title, "OK", decl.loc, evidence=ev)]
    if status == "unknown":
        return [_verdict("well_separated", "well_separated", title, "UNKNOWN", decl.loc,
                         res.reason or "the engine gave no answer", evidence=ev)]
    return [_verdict("well_separated", "well_separated", title, "FAILS", decl.loc,
                     f"non-well-separated: within its own init and safety guarantees the "
                     f"system of {c.name} has a strategy that makes every run violate the "
                     "assumptions, so A -> G can be met vacuously",
                     contract=c.name, side="assumption", blame=(c.name,), evidence=ev)]


def _check_vacuity(decl: CheckDecl, module: Module, pr: _Prover) -> list[Obligation]:
    p = _part(decl.args[0], module)
    out = []
    ob = _check_compatible(replace(decl, kind="compatible"), module, pr)[0]
    out.append(replace(ob, check="vacuity", id="vacuity:satisfiable",
                       title=f"vacuity {p.name}: the assumptions are satisfiable",
                       trace=() if ob.verdict == "OK" else ob.trace))
    title = f"vacuity {p.name}: no assumption is implied by the others"
    if ob.verdict != "OK":
        out.append(_verdict("vacuity", "vacuity:redundant", title, "UNKNOWN", decl.loc,
                            "the assumptions are not satisfiable"))
        return out
    redundant: list[_Item] = []
    unknown = ""
    for i, it in enumerate(p.A):
        others = conj([o.formula for j, o in enumerate(p.A) if j != i])
        r = pr.decide(conj([others, neg(it.formula)]), p.variables)
        if r.status == "unsat":
            redundant.append(it)
        elif r.status == "unknown":
            unknown = r.reason
    if redundant:
        first = redundant[0]
        out.append(_verdict(
            "vacuity", "vacuity:redundant", title, "FAILS", decl.loc,
            "implied by the other assumptions: " + "; ".join(_describe(i) for i in redundant),
            kind=_kind_word(first.kind),
            clause=first.clause, contract=p.name, side="assumption",
            failing=tuple((i.owner, i.clause) for i in redundant), blame=(p.name,)))
    else:
        out.append(_verdict("vacuity", "vacuity:redundant", title,
                            "UNKNOWN" if unknown else "OK", decl.loc, unknown))
    return out


def check_decl(decl: CheckDecl, module: Module, opts: Options = Options()) -> list[Obligation]:
    """The obligations of one ``check`` statement."""
    pr = _Prover(opts)
    t0 = time.perf_counter()
    # the trace-set questions allocate memo entries and formula nodes by the
    # hundred thousand, all acyclic and mostly long-lived (process-wide
    # memos): the collector's passes over them are a fifth of a system
    # file's checking time and free nothing; synthesis keeps it running
    collecting = gc.isenabled() and decl.kind not in ("consistent", "well_separated")
    if collecting:
        gc.disable()
    try:
        obs = _dispatch(decl, module, pr, opts)
    finally:
        if collecting:
            gc.enable()
    dt = time.perf_counter() - t0
    return [replace(o, evidence={**o.evidence, "seconds": dt / max(len(obs), 1),
                                 "queries": pr.queries}) for o in obs]


def _dispatch(decl: CheckDecl, module: Module, pr: "_Prover", opts: Options
              ) -> list[Obligation]:
    if decl.kind == "refines":
        obs = _check_refines(decl, module, pr)
    elif decl.kind == "compatible":
        obs = _check_compatible(decl, module, pr)
    elif decl.kind == "consistent":
        obs = _check_consistent(decl, module, pr, opts)
    elif decl.kind == "well_separated":
        obs = _check_well_separated(decl, module, opts)
    elif decl.kind == "vacuity":
        obs = _check_vacuity(decl, module, pr)
    else:
        raise SpecError(f'unknown check "{decl.kind}"; the checks are: compatible, consistent, '
                        "well_separated, vacuity and <= (refinement)", decl.loc)
    return obs


def run_checks(module: Module, opts: Options = Options(),
               progress: Callable[[int, int | None, str], None] | None = None
               ) -> list[Obligation]:
    """Every obligation of the file's checks; without checks, consistency of each contract."""
    decls = list(module.checks) or [
        CheckDecl("consistent", (ContractRef(c.name, c.loc),), c.loc) for c in module.contracts]
    if not decls:
        raise McsynthError(f"{module.filename}: no contracts and no checks")
    out: list[Obligation] = []
    for i, d in enumerate(decls):
        limits.check("check")
        if progress is not None:
            progress(i, len(decls), d.kind)
        out.extend(check_decl(d, module, opts))
    return out
