"""The interface of a solver encoding: terms per variable, formulas, incremental queries.

Every solver-based engine (bounded games, bounded synthesis, the solver's
successor enumeration, the one-player lasso search) talks to its solver
through :class:`Encoder`, so one algorithm runs on PySAT
(:class:`mcsynth.engines.sat_encoder.SatEncoder`) or on Z3
(:class:`mcsynth.engines.smt.Z3Encoder`); :func:`all_models`, projected
AllSAT with blocking clauses, is written against it.  This module holds no
solver, so both encoders can import it and the chooser
(:func:`mcsynth.engines.backends.make_encoder`) can import them.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, Sequence

from mcsynth.engines.support import Deadline
from mcsynth.logic.ast import Formula
from mcsynth.logic.domains import Variable

__all__ = ["Codes", "Terms", "Encoder", "all_models"]

Codes = tuple[int, ...]
Terms = dict[str, Any]      # variable name -> term on an encoder


class Encoder(Protocol):
    """One solver with the operations the game encodings need."""

    true: Any
    false: Any

    def and_(self, xs: Sequence[Any]) -> Any: ...

    def or_(self, xs: Sequence[Any]) -> Any: ...

    def not_(self, a: Any) -> Any: ...

    def flag(self) -> Any:
        """A fresh Boolean (activation literal, stuck flag)."""
        ...

    def fresh(self, vs: Sequence[Variable]) -> tuple[Terms, Any]:
        """Fresh copies of ``vs`` and the condition that they lie in their domains."""
        ...

    def const(self, vs: Sequence[Variable], codes: Sequence[int]) -> Terms: ...

    def formula(self, f: Formula, env: dict[str, Any]) -> Any: ...

    def equals(self, var: Variable, term: Any, code: int) -> Any: ...

    def assert_under(self, guard: Any, lit: Any) -> None: ...

    def assert_clause(self, guard: Any, lits: Sequence[Any]) -> None:
        """``guard -> (l1 | l2 | ...)``, without a gate for the disjunction."""
        ...

    def begin(self) -> Any:
        """Open a query scope; returns the guard its assertions hang off."""
        ...

    def end(self, guard: Any) -> None:
        """Close the scope of ``guard``: its assertions no longer hold."""
        ...

    def solve(self, assumptions: Sequence[Any]) -> bool: ...

    def value(self, var: Variable, term: Any) -> int: ...


def all_models(enc: Encoder, vs: Sequence[Variable], build: Callable[[Terms], Any],
               deadline: Deadline | None = None, limit: int | None = None) -> list[Codes]:
    """Every valuation of ``vs`` satisfying ``build(terms)``: AllSAT with blocking clauses.

    The query and its blocking clauses hang off one activation literal that
    is retired afterwards, so the solver can be reused.
    """
    guard = enc.begin()
    terms, ok = enc.fresh(vs)
    enc.assert_under(guard, enc.and_([ok, build(terms)]))
    out: list[Codes] = []
    while enc.solve([guard]):
        if deadline is not None:
            deadline.check()
        codes = tuple(enc.value(v, terms[v.name]) for v in vs)
        out.append(codes)
        if limit is not None and len(out) >= limit:
            break
        enc.assert_clause(guard, [enc.not_(enc.equals(v, terms[v.name], c))
                                  for v, c in zip(vs, codes)])
    enc.end(guard)
    return out
