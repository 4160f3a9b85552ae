"""The SAT encoding: :class:`~mcsynth.engines.encoding.Encoder` on a PySAT solver.

Integers and enums are bit-blasted (:mod:`mcsynth.engines.bitblast`) into
CNF on CaDiCaL by default (or any solver PySAT names); each query hangs off
an activation literal so one solver serves many incremental queries.
"""

from __future__ import annotations

from typing import Any, Sequence

from mcsynth.engines.bitblast import BV, CnfAlg, Compiler, bits_needed, make_var_bits
from mcsynth.engines.encoding import Terms
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import GR1Spec

__all__ = ["SatEncoder"]


class SatEncoder:
    """:class:`~mcsynth.engines.encoding.Encoder` on a PySAT solver, integers bit-blasted."""

    def __init__(self, spec: GR1Spec, solver: str = "cadical153") -> None:
        from mcsynth.engines.support import require
        solvers: Any = require("pysat", "sat")
        try:
            self._solver = solvers.Solver(name=solver)
        except solvers.NoSuchSolverError:
            names = sorted(k for k in vars(solvers.SolverNames) if not k.startswith("_"))
            raise McsynthError(f'unknown SAT solver "{solver}"; PySAT offers: '
                               + ", ".join(names)) from None
        self._top = 0
        self.alg = CnfAlg(self._solver.add_clause, self._new)
        self.true, self.false = self.alg.true, self.alg.false
        self.comp = Compiler(self.alg, {v.name: v for v in spec.variables})
        self._model: list[int] = []

    def _new(self) -> int:
        self._top += 1
        return self._top

    def and_(self, xs: Sequence[Any]) -> Any:
        return self.alg.and_(list(xs))

    def or_(self, xs: Sequence[Any]) -> Any:
        return self.alg.or_(list(xs))

    def not_(self, a: Any) -> Any:
        return -a

    def flag(self) -> Any:
        return self._new()

    def fresh_block(self, n: int) -> int:
        """The first of ``n`` new consecutive variables (for clauses built elsewhere)."""
        base = self._top + 1
        self._top += n
        return base

    def add_clauses(self, clauses: Sequence[list[int]]) -> None:
        for c in clauses:
            self._solver.add_clause(c)

    def fresh(self, vs: Sequence[Variable]) -> tuple[Terms, Any]:
        terms: Terms = {}
        oks = []
        for v in vs:
            vb = make_var_bits(self.alg, v, [self._new() for _ in range(bits_needed(v.domain))])
            terms[v.name] = vb.term()
            oks.append(vb.domain_ok)
        return terms, self.alg.and_(oks)

    def const(self, vs: Sequence[Variable], codes: Sequence[int]) -> Terms:
        return {v.name: self.comp.const_term(v, int(c)) for v, c in zip(vs, codes)}

    def formula(self, f: Formula, env: dict[str, Any]) -> Any:
        return self.comp.formula(f, env)

    def equals(self, var: Variable, term: Any, code: int) -> Any:
        if var.domain.is_bool:
            return term if code else -term
        if isinstance(term, BV):
            return self.comp.formula(Op("=", (Name("_t"), Const(int(code)))), {"_t": term})
        return term.get(int(code), self.false)

    def assert_under(self, guard: Any, lit: Any) -> None:
        self._solver.add_clause([-guard, lit])

    def assert_clause(self, guard: Any, lits: Sequence[Any]) -> None:
        if guard == self.true:
            self._solver.add_clause(list(lits))
        else:
            self._solver.add_clause([-guard] + list(lits))

    def begin(self) -> Any:
        return self._new()

    def end(self, guard: Any) -> None:
        # an activation literal retired for good: its clauses are satisfied from now on
        self._solver.add_clause([-guard])

    def solve(self, assumptions: Sequence[Any]) -> bool:
        ok = bool(self._solver.solve(assumptions=list(assumptions)))
        self._model = (self._solver.get_model() or []) if ok else []
        return ok

    def _true_in_model(self, lit: Any) -> bool:
        v = abs(lit)
        # the model lists variable v at index v - 1; a variable no clause mentions may be
        # missing at the end: read it as false
        val = v <= len(self._model) and self._model[v - 1] > 0
        return val if lit > 0 else not val

    def value(self, var: Variable, term: Any) -> int:
        if var.domain.is_bool:
            return int(self._true_in_model(term))
        if isinstance(term, BV):
            w = len(term.bits)
            u = sum(1 << k for k, b in enumerate(term.bits) if self._true_in_model(b))
            return u - (1 << w) if u >= 1 << (w - 1) else u
        for code, cond in term.items():
            if self._true_in_model(cond):
                return int(code)
        raise McsynthError("internal error: no value of an integer term holds in the model")
