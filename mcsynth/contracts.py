"""Assume-guarantee contracts as trace sets, and their algebra.

A :class:`TraceContract` is C = (V, A, G) with A and G LTL formulas over the
finite-domain variables V, read as sets of infinite words (Benveniste et
al., *Contracts for System Design*, Found. Trends EDA 12(2-3), 2018,
sections 4-5).  A GR(1) :class:`~mcsynth.logic.spec.Contract` converts into
one (``A = init & G safety & GF justice ...``); the operations below leave
GR(1) (the negation of a liveness part is a persistence ``FG``), so their
results stay formulas and questions about them are answered by model
checking of the fragment of :mod:`mcsynth.checking.fragment`, never by
synthesis.

======================  ==========================================
saturation              (A, G | !A)
composition  C1 || C2   ((A1 & A2) | !(G1 & G2), G1 & G2)
conjunction  C1 && C2   (A1 | A2, G1 & G2)
quotient     C / C'     (A & G', (G & A') | !(A & G'))
refinement   C <= C'    A' => A  and  A' & G => G'
======================  ==========================================

(operands saturated first).  :func:`refines`, :func:`equivalent` and the
checks of :mod:`mcsynth.checking.obligations` decide validity with
:func:`decide`, which dispatches to the explicit lasso search or the SAT
bounded model checker.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

from mcsynth.checking.bmc import find_lasso_bmc
from mcsynth.checking.fragment import always, normalize, recur
from mcsynth.checking.lasso import SearchResult, cone_variables, find_lasso
from mcsynth.checking.lemmas import refute
from mcsynth.errors import McsynthError, SpecError
from mcsynth.logic.ast import Formula, Op, conj, disj, neg
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Assertion, Clause, Contract

__all__ = [
    "TraceContract", "Method", "clause_formula", "assertion_formula", "merge_variables",
    "saturate", "compose", "conjoin", "quotient", "refines", "Refinement", "equivalent",
    "decide", "satisfiable", "valid",
]

Method = Literal["auto", "explicit", "bmc", "both"]
# the explicit checker enumerates all valuations of the cone up to this many
EXPLICIT_LIMIT = 2048
# how far the SAT BMC unrolls the surviving case of a large formula
DEEP_BOUND = 128


def clause_formula(kind: str, clause: Clause) -> Formula:
    """The LTL formula of one GR(1) clause of kind ``init`` / ``safety`` / ``justice``."""
    if kind == "init":
        return clause.formula
    if kind == "safety":
        return always(clause.formula)
    if kind == "justice":
        return recur(clause.formula)
    raise ValueError(kind)


def assertion_formula(a: Assertion) -> Formula:
    """``init & G safety & GF justice...`` of a GR(1) assertion."""
    return conj([clause_formula(k, c) for k, c in a.clauses()])


def merge_variables(*groups: Sequence[Variable]) -> tuple[Variable, ...]:
    """Union by name; an output anywhere stays an output; domains must agree."""
    out: dict[str, Variable] = {}
    for g in groups:
        for v in g:
            old = out.get(v.name)
            if old is None:
                out[v.name] = v
                continue
            if old.domain != v.domain:
                raise SpecError(f'variable "{v.name}" is declared {old.domain} and {v.domain} '
                                "in the contracts being combined", v.loc or old.loc)
            if v.owner == "sys" and old.owner != "sys":
                out[v.name] = v
    return tuple(out.values())


@dataclass(frozen=True)
class TraceContract:
    """C = (V, A, G) with LTL formulas A and G (see module docstring)."""

    variables: tuple[Variable, ...]
    A: Formula
    G: Formula
    name: str = ""

    @staticmethod
    def from_contract(c: Contract) -> "TraceContract":
        return TraceContract(c.variables, assertion_formula(c.assumptions),
                             assertion_formula(c.guarantees), c.name)

    def saturated(self) -> "TraceContract":
        return saturate(self)

    def __post_init__(self) -> None:
        normalize(self.A)
        normalize(self.G)


def _tc(c: TraceContract | Contract) -> TraceContract:
    return c if isinstance(c, TraceContract) else TraceContract.from_contract(c)


def _is_saturated_g(c: TraceContract) -> bool:
    g = c.G
    return isinstance(g, Op) and g.op == "|" and neg(c.A) in g.args


def saturate(c: TraceContract | Contract) -> TraceContract:
    """``(A, G | !A)``; idempotent."""
    t = _tc(c)
    if _is_saturated_g(t):
        return t
    return TraceContract(t.variables, t.A, disj([t.G, neg(t.A)]), t.name)


def _name(op: str, cs: Sequence[TraceContract]) -> str:
    return f" {op} ".join(c.name or "?" for c in cs)


def compose(*contracts: TraceContract | Contract) -> TraceContract:
    """Parallel composition ``C1 || C2 || ...`` of saturated contracts."""
    if not contracts:
        raise ValueError("compose needs at least one contract")
    cs = [saturate(c) for c in contracts]
    g = conj([c.G for c in cs])
    a = disj([conj([c.A for c in cs]), neg(g)])
    return TraceContract(merge_variables(*(c.variables for c in cs)), a, g, _name("||", cs))


def conjoin(*contracts: TraceContract | Contract) -> TraceContract:
    """Conjunction (greatest lower bound) ``C1 && C2 && ...``."""
    if not contracts:
        raise ValueError("conjoin needs at least one contract")
    cs = [saturate(c) for c in contracts]
    return TraceContract(merge_variables(*(c.variables for c in cs)),
                         disj([c.A for c in cs]), conj([c.G for c in cs]), _name("&&", cs))


def quotient(c: TraceContract | Contract, part: TraceContract | Contract) -> TraceContract:
    """The quotient ``C / C'``: the largest contract whose composition with C' refines C."""
    s, p = saturate(c), saturate(part)
    a = conj([s.A, p.G])
    g = disj([conj([s.G, p.A]), neg(a)])
    return TraceContract(merge_variables(s.variables, p.variables), a, g,
                         f"{s.name or '?'} / {p.name or '?'}")


# ---------------------------------------------------------------------------
# deciding formulas of the fragment


def decide(f: Formula, variables: Sequence[Variable], *, method: Method = "auto",
           timeout: float | None = None, max_bound: int = 96) -> SearchResult:
    """Satisfiability of ``f``: ``sat`` with a lasso, ``unsat``, or ``unknown``.

    ``auto``: when the cone has at most ``EXPLICIT_LIMIT`` valuations, the
    SAT BMC looks for a lasso of at most 16 states (the common
    counterexample) and the explicit search decides; beyond, a proof by
    :func:`~mcsynth.checking.lemmas.refute`, else a lasso of at most 8
    states by BMC, else ``unknown``.  ``both`` runs the explicit search and
    the BMC and raises if they disagree (a bug).  A surviving case is also
    unrolled further, up to ``DEEP_BOUND`` states (bounded counters).
    """
    if method == "explicit":
        return find_lasso(f, variables, max_states=EXPLICIT_LIMIT, timeout=timeout)
    if method == "bmc":
        return find_lasso_bmc(f, variables, timeout=timeout, max_bound=max_bound)
    if method == "auto":
        _, atoms = normalize(f)
        n = 1
        for v in cone_variables(atoms, variables):
            n *= v.domain.size
        if n <= EXPLICIT_LIMIT:
            # short lassos are found fastest by SAT; the explicit search is complete
            quick = find_lasso_bmc(f, variables, timeout=timeout, max_bound=min(16, max_bound))
            if quick.status != "unknown":
                return quick
            return find_lasso(f, variables, max_states=EXPLICIT_LIMIT, timeout=timeout)
        # too many states to enumerate: a proof from the skeleton and local
        # lemmas, else a counterexample by BMC, else unknown
        proof = refute(f, variables, timeout=timeout)
        if proof.status == "unsat":
            return proof
        # the case that survived the lemmas is a smaller formula implying f:
        # a lasso of it is a lasso of f
        case = proof.stats.get("case")
        if case is not None:
            found = find_lasso_bmc(case, variables, timeout=timeout,
                                   max_bound=min(8, max_bound))
            if found.status == "sat":
                return found
        found = find_lasso_bmc(f, variables, timeout=timeout, max_bound=min(8, max_bound))
        if found.status == "sat":
            return found
        if case is not None and max_bound > 8:
            # the case is a conjunction of atoms, cheap to unroll far: a
            # saturating counter (a mission timer) needs a prefix as long as its range
            found = find_lasso_bmc(case, variables, timeout=timeout,
                                   max_bound=min(DEEP_BOUND, max_bound), start=16)
            if found.status == "sat":
                return found
        deep = min(DEEP_BOUND, max_bound) if case is not None else min(8, max_bound)
        return SearchResult("unknown", reason=f"{n:.3g} states: no proof by local lemmas and "
                            f"no lasso of at most {deep} states",
                            stats={"states": n})
    if method == "both":
        ex = find_lasso(f, variables, max_states=EXPLICIT_LIMIT, timeout=timeout)
        sat = find_lasso_bmc(f, variables, timeout=timeout, max_bound=max_bound)
        known = {ex.status, sat.status} - {"unknown"}
        if len(known) > 1:
            raise McsynthError(f"internal error: the explicit checker says {ex.status} and the "
                               f"SAT checker {sat.status}")
        return ex if ex.status != "unknown" else sat
    raise ValueError(f"unknown method {method!r}")


def satisfiable(f: Formula, variables: Sequence[Variable], **kw: object) -> SearchResult:
    return decide(f, variables, **kw)  # type: ignore[arg-type]


def valid(f: Formula, variables: Sequence[Variable], **kw: object) -> SearchResult:
    """``unsat`` means valid; ``sat`` carries a counterexample lasso."""
    return decide(neg(f), variables, **kw)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Refinement:
    """The two halves of ``C <= C'``: each a :class:`SearchResult` of a validity check.

    ``holds`` is ``True``/``False``, or ``None`` when a half is unknown.
    ``assumptions`` is A' => A, ``guarantees`` A' & G => G' (G saturated).
    """

    assumptions: SearchResult
    guarantees: SearchResult

    @property
    def holds(self) -> bool | None:
        st = {self.assumptions.status, self.guarantees.status}
        if "sat" in st:
            return False
        if "unknown" in st:
            return None
        return True

    @property
    def failed_half(self) -> str | None:
        if self.assumptions.status == "sat":
            return "assumptions"
        if self.guarantees.status == "sat":
            return "guarantees"
        return None


def refines(c: TraceContract | Contract, other: TraceContract | Contract, *,
            method: Method = "auto", timeout: float | None = None) -> Refinement:
    """Does ``c`` refine ``other`` (``c <= other``)?"""
    s, o = saturate(c), saturate(other)
    vs = merge_variables(s.variables, o.variables)
    half1 = valid(Op("->", (o.A, s.A)), vs, method=method, timeout=timeout)
    half2 = valid(Op("->", (conj([o.A, s.G]), o.G)), vs, method=method, timeout=timeout)
    return Refinement(half1, half2)


def equivalent(c: TraceContract | Contract, other: TraceContract | Contract, *,
               method: Method = "auto") -> bool | None:
    """Same saturated trace semantics (A and G equivalent)?  ``None`` if undecided."""
    s, o = saturate(c), saturate(other)
    vs = merge_variables(s.variables, o.variables)
    answers = [valid(Op("<->", (s.A, o.A)), vs, method=method),
               valid(Op("<->", (s.G, o.G)), vs, method=method)]
    if any(r.status == "sat" for r in answers):
        return False
    if any(r.status == "unknown" for r in answers):
        return None
    return True
