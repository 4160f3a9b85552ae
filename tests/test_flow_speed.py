"""The flow's faster writers and code generator give the general path's output.

* the printer's own list of reserved words is the parser's (the printer no
  longer imports the parser, and with it lark);
"""

from __future__ import annotations

from mcsynth.logic import printer
from mcsynth.logic.parser import RESERVED, parse_text
from mcsynth.logic.ast import Name, Op
from mcsynth.logic.domains import BOOL, Variable
from mcsynth.logic.spec import Assertion, Clause, Contract


def test_printer_reserved_words_are_the_parsers() -> None:
    assert printer._RESERVED == frozenset(RESERVED)


def test_a_reserved_label_is_left_out_and_the_text_parses_back() -> None:
    x = Variable("x", BOOL, "env")
    clauses = tuple(Clause(Op("->", (Name("x"), Name("x", True))), name=w)
                    for w in sorted(RESERVED)[:5]) + (Clause(Name("x"), name="ok_label"),)
    c = Contract("C", (x,), (), Assertion(safety=clauses[:-1], justice=clauses[-1:]), Assertion())
    text = printer.format_contract(c)
    assert "ok_label: " in text
    for w in sorted(RESERVED)[:5]:
        assert f"{w}: " not in text
    back = parse_text(text).contracts[0]
    assert [cl.formula for cl in back.assumptions.safety] == [cl.formula for cl in clauses[:-1]]
