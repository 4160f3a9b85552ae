"""Tests of the native printer and of the spec summary of ``mcsynth show``."""

from __future__ import annotations

import math

import pytest

from conftest import ENCODINGS
from mcsynth.logic.ast import Const, Name, Op, conj
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.parser import parse_file, parse_formula, parse_text
from mcsynth.logic.printer import (
    describe_spec, format_contract, format_contract_expr, format_formula, format_module,
)
from mcsynth.logic.spec import (
    Assertion, CheckDecl, Clause, Contract, ContractOp, ContractRef, GR1Spec, Module,
)
from mcsynth.logic.typecheck import RawClause, build_contract

a, b, c, d = Name("a"), Name("b"), Name("c"), Name("d")
x, y = Name("x"), Name("y")


@pytest.mark.parametrize("f, text", [
    (Op("&", (a, Op("|", (b, c)))), "a && (b || c)"),
    (Op("|", (a, Op("&", (b, c)))), "a || b && c"),
    (Op("&", (Op("&", (a, b)), c)), "(a && b) && c"),
    (Op("&", (a, b, c)), "a && b && c"),
    (Op("->", (Op("->", (a, b)), c)), "(a -> b) -> c"),
    (Op("->", (a, Op("->", (b, c)))), "a -> b -> c"),
    (Op("<->", (Op("<->", (a, b)), c)), "a <-> b <-> c"),
    (Op("<->", (a, Op("<->", (b, c)))), "a <-> (b <-> c)"),
    (Op("^", (Op("^", (a, b)), c)), "a ^ b ^ c"),
    (Op("^", (a, Op("&", (b, c)))), "a ^ b && c"),
    (Op("!", (Op("&", (a, b)),)), "!(a && b)"),
    (Op("!", (Op("!", (a,)),)), "!!a"),
    (Op("!", (Op("=", (x, Const(1))),)), "!(x = 1)"),
    (Op("X", (a,)), "X a"),
    (Op("G", (Op("F", (a,)),)), "[]<>a"),
    (Op("U", (a, Op("U", (b, c)))), "a U b U c"),
    (Op("U", (Op("U", (a, b)), c)), "(a U b) U c"),
    (Op("U", (Op("!", (a,)), b)), "!a U b"),
    (Op("&", (Op("U", (a, b)), c)), "a U b && c"),
    (Op("-", (x, Op("-", (y, Const(1))))), "x - (y - 1)"),
    (Op("-", (Op("-", (x, y)), Const(1))), "x - y - 1"),
    (Op("*", (Op("+", (x, y)), Const(2))), "(x + y) * 2"),
    (Op("+", (x, Op("*", (y, Const(2))))), "x + y * 2"),
    (Op("=", (Name("x", True), Op("+", (x, Const(1))))), "x' = x + 1"),
    (Op("=", (x, Const(-1))), "x = -1"),
    (Op("neg", (Const(1),)), "-(1)"),
    (Op("neg", (Const(-1),)), "-(-1)"),
    (Op("neg", (Op("neg", (x,)),)), "-(-x)"),
    (Op("-", (x, Const(-1))), "x - -1"),
    (Op("*", (Op("neg", (x,)), y)), "-x * y"),
    (Op("neg", (Op("*", (x, y)),)), "-(x * y)"),
    (Op("=", (Op("=", (a, b)), c)), "(a = b) = c"),
    (Op("=", (x, Const("red"))), "x = red"),
    (Op("ite", (a, x, Const(0))), "if a then x else 0"),
    (Op("=", (y, Op("ite", (a, x, Const(0))))), "y = (if a then x else 0)"),
    (Op("&", (Const(True), Const(False))), "true && false"),
])
def test_format_formula_minimal_parentheses(f: object, text: str) -> None:
    assert format_formula(f) == text  # type: ignore[arg-type]
    if "red" not in text:
        assert parse_formula(text) == f


def test_format_contract_and_module_round_trip() -> None:
    variables = [Variable("r", Domain.boolean(), "env"),
                 Variable("lvl", Domain.int_range(-2, 2), "env"),
                 Variable("g", Domain.boolean(), "sys"),
                 Variable("mode", Domain.enum(["idle", "busy"]), "sys")]
    raws = [
        RawClause("assume", "init", Op("!", (Name("r"),)), name="quiet"),
        RawClause("assume", "justice", Op("=", (Name("lvl"), Const(0)))),
        RawClause("guarantee", "init", Op("=", (Name("mode"), Name("idle")))),
        RawClause("guarantee", "safety", Op("->", (Name("g", True), Name("r", True))),
                  name="only_if_asked"),
        RawClause("guarantee", "safety", Op("=", (Name("lvl", True), Op("neg", (Name("lvl"),))))),
        RawClause("guarantee", "justice", Op("|", (Op("!", (Name("r"),)), Name("g")))),
    ]
    c1 = build_contract("Server", variables, raws)
    c2 = build_contract("Client", variables[:1] + variables[2:3], [])
    m = Module((c1, c2), (CheckDecl("refines", (ContractRef("Server"),
                                                ContractOp("||", (ContractRef("Client"),
                                                                  ContractRef("Server"))))),
                          CheckDecl("consistent", (ContractRef("Client"),))), "gen.mcs")
    text = format_module(m)
    assert "quiet: init !r;" in text and "only_if_asked: always g' -> r';" in text
    assert "input  lvl  : -2..2;" in text and "output mode : {idle, busy};" in text
    assert "check Server <= Client || Server;" in text and "check consistent Client;" in text
    again = parse_text(text, "gen.mcs")
    assert again == m
    assert [cl.name for _, cl in again.contracts[0].to_spec().all_clauses()] == \
        ["quiet", None, "only_if_asked", None, None, None]
    # an empty contract prints as an empty block that parses back
    assert format_contract(c2).count("{") == 1


def test_unprintable_labels_are_left_out() -> None:
    v = Variable("g", Domain.boolean(), "sys")
    c = Contract("L", (), (v,), Assertion(), Assertion(init=(
        Clause(Name("g"), None, "line 3"), Clause(Name("g"), None, "init"),
        Clause(Name("g"), None, "ok_1"))))
    text = format_contract(c)
    assert "    init g;\n    init g;\n    ok_1: init g;" in text
    assert parse_text(text).contracts[0] == c


@pytest.mark.parametrize("expr, text", [
    (ContractOp("||", (ContractRef("A"), ContractOp("&&", (ContractRef("B"), ContractRef("C"))))),
     "A || B && C"),
    (ContractOp("&&", (ContractRef("A"), ContractOp("||", (ContractRef("B"), ContractRef("C"))))),
     "A && (B || C)"),
    (ContractOp("/", (ContractOp("/", (ContractRef("A"), ContractRef("B"))), ContractRef("C"))),
     "A / B / C"),
    (ContractOp("/", (ContractRef("A"), ContractOp("/", (ContractRef("B"), ContractRef("C"))))),
     "A / (B / C)"),
    (ContractOp("||", (ContractOp("||", (ContractRef("A"), ContractRef("B"))), ContractRef("C"))),
     "(A || B) || C"),
])
def test_format_contract_expr(expr: object, text: str) -> None:
    assert format_contract_expr(expr) == text  # type: ignore[arg-type]
    m = parse_text(f"contract A {{}} contract B {{}} contract C {{}} check consistent {text};")
    assert m.checks[0].args == (expr,)


def test_describe_spec_counts() -> None:
    m = parse_file(ENCODINGS / "specs" / "lift3.mcs")
    c = m.contracts[0]
    info = describe_spec(c)
    assert info["name"] == "Lift"
    assert [(v["name"], v["owner"], v["domain"], v["size"]) for v in info["variables"]] == [
        ("b0", "input", "bool", 2), ("b1", "input", "bool", 2), ("b2", "input", "bool", 2),
        ("stop", "input", "bool", 2), ("f", "output", "0..2", 3)]
    assert info["clauses"] == {"env_init": 1, "sys_init": 1, "env_safety": 3, "sys_safety": 2,
                               "env_justice": 1, "sys_justice": 3}
    assert info["clause_count"] == 11
    assert info["states"] == 2 ** 4 * 3 == info["input_states"] * info["output_states"]
    assert info["log2_states"] == pytest.approx(4 + math.log2(3))
    assert describe_spec(c.to_spec()) == info


def test_describe_spec_of_an_empty_spec() -> None:
    info = describe_spec(GR1Spec(()))
    assert info["states"] == 1 and info["log2_states"] == 0 and info["clause_count"] == 0


def test_printed_formula_of_a_big_conjunction_stays_flat() -> None:
    parts = [Op("->", (Name(f"x{i}"), Name(f"y{i}", True))) for i in range(50)]
    f = conj(parts)
    text = format_formula(f)
    assert text.count("(") == 50 and "((" not in text and parse_formula(text) == f
