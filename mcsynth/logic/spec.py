"""GR(1) specifications, assume-guarantee contracts and parsed modules.

A :class:`GR1Spec` is the game of Bloem et al. (JCSS 2012): inputs X
(environment), outputs Y (system), and for each side an initial condition,
a safety (transition) part and justice goals.  The winning condition is::

    (env_init & G env_safety & GF env_justice) -> (sys_init & G sys_safety & GF sys_justice)

A :class:`Contract` is the same data read as (inputs, outputs, assumptions,
guarantees) with a name; both views convert into each other for free.
Clauses keep their source location so explanations can point at them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterator, Literal, Union

from mcsynth.errors import Loc
from mcsynth.logic.ast import Formula, conj
from mcsynth.logic.domains import Variable

__all__ = [
    "Clause", "Assertion", "GR1Spec", "Contract", "Section",
    "ContractRef", "ContractOp", "ContractExpr", "CheckDecl", "Module",
    "SECTIONS",
]

Section = Literal["env_init", "sys_init", "env_safety", "sys_safety", "env_justice", "sys_justice"]
SECTIONS: tuple[Section, ...] = (
    "env_init", "sys_init", "env_safety", "sys_safety", "env_justice", "sys_justice")


@dataclass(frozen=True)
class Clause:
    """One conjunct of a spec section: a formula, where it came from, an optional label.

    ``formula`` is propositional, primes allowed in safety clauses (the
    temporal wrapper ``[]`` / ``[]<>`` is implied by the section).
    """

    formula: Formula
    loc: Loc | None = field(default=None, compare=False)
    name: str | None = field(default=None, compare=False)

    def describe(self) -> str:
        """``label (file:line)`` or just the location, for explanations."""
        where = str(self.loc) if self.loc else "<generated>"
        return f"{self.name} ({where})" if self.name else where


@dataclass(frozen=True)
class Assertion:
    """A GR(1)-shaped assertion: init, safety (may use next) and justice clauses."""

    init: tuple[Clause, ...] = ()
    safety: tuple[Clause, ...] = ()
    justice: tuple[Clause, ...] = ()

    def clauses(self) -> Iterator[tuple[str, Clause]]:
        for kind in ("init", "safety", "justice"):
            for c in getattr(self, kind):
                yield kind, c

    def __len__(self) -> int:
        return len(self.init) + len(self.safety) + len(self.justice)


@dataclass(frozen=True)
class GR1Spec:
    """A GR(1) game over finite-domain variables (see module docstring)."""

    variables: tuple[Variable, ...]
    env_init: tuple[Clause, ...] = ()
    sys_init: tuple[Clause, ...] = ()
    env_safety: tuple[Clause, ...] = ()
    sys_safety: tuple[Clause, ...] = ()
    env_justice: tuple[Clause, ...] = ()
    sys_justice: tuple[Clause, ...] = ()
    name: str = field(default="spec", compare=False)

    @property
    def inputs(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.owner == "env")

    @property
    def outputs(self) -> tuple[Variable, ...]:
        return tuple(v for v in self.variables if v.owner == "sys")

    def var(self, name: str) -> Variable:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    def section(self, name: Section) -> tuple[Clause, ...]:
        return getattr(self, name)  # type: ignore[no-any-return]

    def formula(self, name: Section) -> Formula:
        """The conjunction of one section (justice sections: use the clauses)."""
        return conj([c.formula for c in self.section(name)])

    def all_clauses(self) -> Iterator[tuple[Section, Clause]]:
        for s in SECTIONS:
            for c in self.section(s):
                yield s, c

    def clause_count(self) -> int:
        return sum(len(self.section(s)) for s in SECTIONS)

    def with_sections(self, **sections: tuple[Clause, ...]) -> "GR1Spec":
        return replace(self, **sections)  # type: ignore[arg-type]

    def as_contract(self, name: str | None = None) -> "Contract":
        return Contract(
            name=name or self.name,
            inputs=self.inputs,
            outputs=self.outputs,
            assumptions=Assertion(self.env_init, self.env_safety, self.env_justice),
            guarantees=Assertion(self.sys_init, self.sys_safety, self.sys_justice),
        )


@dataclass(frozen=True)
class Contract:
    """An assume-guarantee contract C = (V, A, G) with GR(1)-shaped A and G."""

    name: str
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    assumptions: Assertion
    guarantees: Assertion
    loc: Loc | None = field(default=None, compare=False)

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.inputs + self.outputs

    def to_spec(self) -> GR1Spec:
        a, g = self.assumptions, self.guarantees
        return GR1Spec(
            variables=self.inputs + self.outputs,
            env_init=a.init, sys_init=g.init,
            env_safety=a.safety, sys_safety=g.safety,
            env_justice=a.justice, sys_justice=g.justice,
            name=self.name,
        )


@dataclass(frozen=True)
class ContractRef:
    """A contract named in a ``check`` statement."""

    name: str
    loc: Loc | None = field(default=None, compare=False)


@dataclass(frozen=True)
class ContractOp:
    """``||`` (composition), ``&&`` (conjunction) or ``/`` (quotient) of contracts."""

    op: Literal["||", "&&", "/"]
    args: tuple["ContractExpr", ...]
    loc: Loc | None = field(default=None, compare=False)


ContractExpr = Union[ContractRef, ContractOp]


@dataclass(frozen=True)
class CheckDecl:
    """A relation to check, as written in a system file.

    ``kind`` is ``refines`` (``check A <= B;``, args = (A, B)), or one of
    ``consistent``, ``compatible``, ``well_separated``, ``vacuity``
    (``check consistent C;``, args = (C,)).
    """

    kind: str
    args: tuple[ContractExpr, ...]
    loc: Loc | None = field(default=None, compare=False)


@dataclass(frozen=True)
class Module:
    """Everything one native file declares: contracts and checks."""

    contracts: tuple[Contract, ...]
    checks: tuple[CheckDecl, ...] = ()
    filename: str = "<string>"

    def contract(self, name: str) -> Contract:
        for c in self.contracts:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.contracts)
