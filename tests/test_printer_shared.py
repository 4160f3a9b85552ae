"""The printers format a shared sub-formula once: the text must not depend on the sharing.

Generated contracts share nodes (one ``position_r = n`` atom in every
clause that reads it); :mod:`mcsynth.logic.printer` and the gr1c writer keep
the text of a node by identity.  A node printed once under a parent that
needs parentheses and once under one that does not, and an atom gr1c must
expand, must come out exactly as in a copy of the contract with no shared
node at all, and the text must parse back to the contract.
"""

from __future__ import annotations

import gc
from pathlib import Path
from typing import Literal

from mcsynth.formats.gr1c import parse_gr1c
from mcsynth.formats.gr1c_writer import write_gr1c
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.parser import parse_text
from mcsynth.logic.printer import format_contract, format_module
from mcsynth.logic.spec import Assertion, Clause, Contract, Module
from mcsynth.logic.typecheck import Kind, RawClause, build_contract
from mcsynth.robots import load_scenario
from mcsynth.robots.contracts import environment_contract, system_contract

SCEN = Path(__file__).resolve().parent.parent / "encodings" / "scenarios"


def _copy(f: Formula) -> Formula:
    """A deep copy: no node shared with ``f`` or with another copy."""
    if isinstance(f, Name):
        return Name(str(f.name), f.primed)
    if isinstance(f, Const):
        return Const(f.value)
    assert isinstance(f, Op)
    return Op(f.op, tuple(_copy(a) for a in f.args))


def _contracts() -> tuple[Contract, Contract]:
    x, b = Name("x"), Name("b")
    a1 = Op("&", (Op("=", (x, Const(1))), b))           # shared: '&' inside '|', '&', '!'
    inc = Op("=", (Name("x", True), Op("+", (x, Const(1)))))   # gr1c expands this atom
    raw: list[tuple[Literal["assume", "guarantee"], Kind, Formula]] = [
           ("guarantee", "init", a1),
           ("assume", "safety", Op("|", (a1, Op("!", (b,))))),
           ("guarantee", "safety", Op("->", (Op("&", (a1, b)), inc))),
           ("guarantee", "safety", Op("|", (Op("!", (a1,)), inc))),
           ("guarantee", "safety", Op("<->", (a1, Op("&", (a1, Name("b", True)))))),
           ("guarantee", "justice", Op("|", (a1, Op("&", (a1, b)))))]
    variables = [Variable("b", BOOL, "env"), Variable("x", Domain.int_range(0, 3), "sys")]

    def build(copy: bool) -> Contract:
        return build_contract("Shared", variables,
                              [RawClause(side, kind, _copy(f) if copy else f, None, f"c{i}")
                               for i, (side, kind, f) in enumerate(raw)])

    return build(False), build(True)


def test_shared_nodes_print_as_unshared_copies() -> None:
    shared, copied = _contracts()
    assert format_contract(shared) == format_contract(copied)
    assert write_gr1c(shared) == write_gr1c(copied)
    back = parse_text(format_contract(shared)).contracts[0]
    assert back == copied
    assert parse_gr1c(write_gr1c(shared)).contracts[0].to_spec().clause_count() == \
        copied.to_spec().clause_count()


def test_generated_contracts_print_as_unshared_copies() -> None:
    s = load_scenario(SCEN / "paper_fig2.toml")
    for c in (system_contract(s), environment_contract(s)):
        def copied_side(a: Assertion) -> Assertion:
            return Assertion(*(tuple(Clause(_copy(cl.formula), cl.loc, cl.name)
                                     for cl in getattr(a, k))
                               for k in ("init", "safety", "justice")))

        copied = Contract(c.name, c.inputs, c.outputs, copied_side(c.assumptions),
                          copied_side(c.guarantees))
        assert format_contract(c) == format_contract(copied)
        assert write_gr1c(c) == write_gr1c(copied)


def test_a_contract_printed_again_after_another_is_gone() -> None:
    # the text is kept by identity while the contract lives; a new contract that
    # reuses a freed id must get its own text
    first, _ = _contracts()
    t1 = format_contract(first)
    del first
    gc.collect()
    other = build_contract("Other", [Variable("y", BOOL, "env")],
                           [RawClause("assume", "init", Name("y"), None, "y0")])
    assert format_contract(other).startswith("contract Other {")
    shared, copied = _contracts()
    assert format_contract(shared) == t1 == format_contract(copied)
    assert format_module(Module((shared, other))) == t1 + "\n" + format_contract(other)
