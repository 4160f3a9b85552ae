"""Proofs of unsatisfiability from the Boolean skeleton and local lemmas, for large cones.

When the variables a formula reads have too many valuations for the
explicit search and the SAT BMC's completeness bound is out of reach, most
contract obligations are still easy: they hold because the same clause
occurs on both sides of an implication (atoms are shared by structural
equality, :func:`~mcsynth.checking.fragment.normalize`), or because of a
one-step argument.  :func:`refute` runs the lazy scheme of SMT solvers
(DPLL(T), Nieuwenhuis, Oliveras and Tinelli, J. ACM 2006) with LTL atoms as
the theory:

1. a SAT solver proposes a case (an implicant over the atoms, as in
   :mod:`~mcsynth.checking.lasso`);
2. sound local lemmas try to refute it, each one SAT query over one or two
   unconstrained states with the case's atoms as assumptions, whose
   unsatisfiable core becomes the blocking clause:

   * the first state satisfies the case's ``init`` literals and has a
     successor within the positive ``G s`` atoms;
   * every negative ``G s`` (``F !s``) has a step within the positive ones
     that violates it;
   * every positive ``GF p`` has a state with a successor within the
     positive ``G s`` atoms, outside every negative ``GF q`` (``FG !q``);

3. when every case is refuted, the formula is unsatisfiable; when a case
   survives, the answer is ``unknown`` (the lemmas ignore reachability) and
   the caller searches a lasso instead.
"""

from __future__ import annotations

import time
from typing import Sequence

from mcsynth.checking.bmc import Pool, pool
from mcsynth.checking.fragment import Atom, always, normalize, recur
from mcsynth.checking.lasso import SearchResult, atom_cases, cone_variables
from mcsynth.logic.ast import Formula, conj, neg
from mcsynth.logic.domains import Variable

__all__ = ["refute", "case_formula"]


def case_formula(atoms: Sequence[Atom], case: dict[int, bool]) -> Formula:
    """The conjunction of a case's atom literals, as a formula of the fragment."""
    parts: list[Formula] = []
    for i, v in sorted(case.items()):
        a = atoms[i]
        f = a.body if a.kind == "init" else always(a.body) if a.kind == "always" \
            else recur(a.body)
        parts.append(f if v else neg(f))
    return conj(parts)


def refute(f: Formula, variables: Sequence[Variable], *, max_cases: int = 5000,
           timeout: float | None = None) -> SearchResult:
    """``unsat`` if the lemmas refute every case of ``f``, else ``unknown``."""
    t0 = time.monotonic()
    e, atoms = normalize(f)
    cases = atom_cases(e, len(atoms))
    first = cases.next()
    if first is None:
        return SearchResult("unsat", reason="the Boolean skeleton is unsatisfiable",
                            stats={"cases": 0})
    cvars = cone_variables(atoms, variables)
    # one step of unconstrained states, shared by every refutation of the run:
    # the lemmas only ever assume atom bodies (see bmc.Pool)
    p = pool(1, False, cvars)
    done = 0
    try:
        case: dict[int, bool] | None = first
        while case is not None:
            done += 1
            if done > max_cases or (timeout is not None and time.monotonic() - t0 > timeout):
                return SearchResult("unknown", reason=f"{done - 1} cases refuted, budget spent",
                                    stats={"cases": done - 1})
            core = _lemma_core(p, atoms, case)
            if core is None:
                cases.close()
                return SearchResult("unknown", reason="a case survives the local lemmas",
                                    stats={"cases": done,
                                           "case": case_formula(atoms, case)})
            cases.block(core)
            case = cases.next()
        return SearchResult("unsat", reason="every case refuted by local lemmas",
                            stats={"cases": done, "seconds": time.monotonic() - t0})
    finally:
        cases.close()


def _lemma_core(p: Pool, atoms: Sequence[Atom], case: dict[int, bool]
                ) -> dict[int, bool] | None:
    kinds = {i: atoms[i].kind for i in case}
    safe_pos = [i for i, v in case.items() if kinds[i] == "always" and v]
    safe_neg = [i for i, v in case.items() if kinds[i] == "always" and not v]
    inits = [i for i in case if kinds[i] == "init"]
    rec_pos = [i for i, v in case.items() if kinds[i] == "recur" and v]
    rec_neg = [i for i, v in case.items() if kinds[i] == "recur" and not v]
    # literal -> atoms of this case, to read cores back (two atoms may share a
    # body: ``init p`` and ``GF p``)
    back: dict[int, list[int]] = {}

    def lit(i: int, positive: bool) -> int:
        sel = p.selector(atoms[i].body, positive)
        back.setdefault(sel, [])
        if i not in back[sel]:
            back[sel].append(i)
        return sel

    def attempt(assume: list[int]) -> dict[int, bool] | None:
        if p.solve(assume):
            return None
        core = p.solver.get_core() or assume
        return {j: case[j] for x in core for j in back.get(x, ())}

    base = [lit(i, True) for i in safe_pos]
    tries = [base + [lit(i, case[i]) for i in inits]]
    tries += [base + [lit(i, False)] for i in safe_neg]
    tries += [base + [lit(i, True)] + [lit(j, False) for j in rec_neg] for i in rec_pos]
    if not rec_pos and rec_neg:
        tries.append(base + [lit(j, False) for j in rec_neg])
    for assume in tries:
        core = attempt(assume)
        if core is not None:
            return core
    return None
