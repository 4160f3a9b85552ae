"""Tests of the native spec parser: corpus, precedence, locations, errors."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import ENCODINGS
from mcsynth.engines.base import InitSemantics
from mcsynth.errors import SpecError
from mcsynth.logic.ast import Const, Name, Op, walk
from mcsynth.logic.domains import Domain
from mcsynth.logic.ast import MAX_DEPTH
from mcsynth.logic.lalr import LarkDriver, lark_parser
from mcsynth.logic.parser import _module, parse_file, parse_formula, parse_text
from mcsynth.logic.printer import format_module
from mcsynth.logic.spec import CheckDecl, ContractOp, ContractRef, Module

SPECS = sorted((ENCODINGS / "specs").glob("*.mcs"))
MALFORMED = sorted((ENCODINGS / "malformed").glob("*.mcs"))


def ids(paths: list[Path]) -> list[str]:
    return [p.stem for p in paths]


def contract_text(body: str, decls: str = "input a, b : bool; output c : 0..3; "
                  "output m : {idle, run};") -> str:
    return f"contract T {{ {decls} guarantee {{ {body} }} }}"


def only_clause(body: str, section: str = "sys_safety") -> Op | Name | Const:
    spec = parse_text(contract_text(body)).contracts[0].to_spec()
    (clause,) = spec.section(section)  # type: ignore[arg-type]
    return clause.formula


# ---------------------------------------------------------------- the corpus

def test_corpus_is_there() -> None:
    assert len(SPECS) >= 15
    assert len(MALFORMED) >= 25


@pytest.mark.parametrize("path", SPECS, ids=ids(SPECS))
def test_spec_parses_and_round_trips(path: Path) -> None:
    m = parse_file(path)
    assert m.contracts and m.filename == str(path)
    text = format_module(m)
    again = parse_text(text, str(path))
    assert again == m
    # the labels survive too (they do not take part in equality)
    for c1, c2 in zip(m.contracts, again.contracts):
        assert [cl.name for _, cl in c1.to_spec().all_clauses()] == \
            [cl.name for _, cl in c2.to_spec().all_clauses()]
    # and printing is a fixpoint
    assert format_module(again) == text


@pytest.mark.parametrize("path", SPECS, ids=ids(SPECS))
def test_spec_header_states_a_verdict(path: Path) -> None:
    first, second = path.read_text(encoding="utf-8").splitlines()[:2]
    assert re.fullmatch(r"# verdict: (realizable|unrealizable)", first), first
    if second.startswith("# init-semantics:"):
        semantics = "|".join(s.value for s in InitSemantics)
        assert re.fullmatch(rf"# init-semantics: ({semantics}) (realizable|unrealizable)",
                            second), second


@pytest.mark.parametrize("path", SPECS, ids=ids(SPECS))
def test_spec_clause_locations_point_at_their_text(path: Path) -> None:
    lines = path.read_text(encoding="utf-8").splitlines()
    for c in parse_file(path).contracts:
        assert c.loc is not None and lines[c.loc.line - 1][c.loc.col - 1:].startswith(c.name)
        for v in c.variables:
            assert v.loc is not None and lines[v.loc.line - 1][v.loc.col - 1:].startswith(v.name)
        for _, cl in c.to_spec().all_clauses():
            assert cl.loc is not None and cl.loc.file == str(path)
            assert cl.loc.source_line == lines[cl.loc.line - 1]
            for node in walk(cl.formula):
                if isinstance(node, Name) and node.loc is not None:
                    assert lines[node.loc.line - 1][node.loc.col - 1:].startswith(node.name)


@pytest.mark.parametrize("path", SPECS, ids=ids(SPECS))
def test_lark_driver_agrees_with_fast_driver(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert _module(LarkDriver(lark_parser()), text, str(path)) == parse_file(path)


def test_corpus_covers_every_construct() -> None:
    ops: set[str] = set()
    kinds: set[str] = set()
    domains: set[str] = set()
    negative_bound = False
    labels = 0
    text = "\n".join(p.read_text(encoding="utf-8") for p in SPECS)
    for p in SPECS:
        m = parse_file(p)
        for c in m.contracts:
            for v in c.variables:
                domains.add(v.domain.kind)
                negative_bound |= v.domain.is_int and v.domain.lo < 0
            for sec, cl in c.to_spec().all_clauses():
                kinds.add(sec)
                labels += cl.name is not None
                ops |= {n.op for n in walk(cl.formula) if isinstance(n, Op)}
    assert {"!", "&", "|", "->", "<->", "^", "=", "!=", "<", "<=", ">", ">=",
            "+", "-", "*", "/", "%", "neg"} <= ops
    assert kinds == {"env_init", "sys_init", "env_safety", "sys_safety", "env_justice",
                     "sys_justice"}
    assert domains == {"bool", "int", "enum"} and negative_bound and labels >= 5
    for spelling in ("next(", " X ", "[]<>", "[](", "==", "TRUE", "FALSE", "true", "//",
                     "boolean", "check ", "consistent", "compatible", "well_separated",
                     "vacuity", " || ", " && ", " / ", "<=", "&", "|"):
        assert spelling in text, spelling
    assert sum(len(parse_file(p).contracts) > 1 for p in SPECS) >= 1


# ---------------------------------------------------------------- malformed files

@pytest.mark.parametrize("path", MALFORMED, ids=ids(MALFORMED))
def test_malformed_file_gives_its_error(path: Path) -> None:
    header = path.read_text(encoding="utf-8").splitlines()[0]
    m = re.fullmatch(r"# error: (\d+):(\d+): (.+)", header)
    assert m, header
    line, col, expected = int(m.group(1)), int(m.group(2)), m.group(3)
    with pytest.raises(SpecError) as info:
        parse_file(path)
    err = info.value
    assert err.one_line().startswith(f"{path}:{line}:{col}: ")
    assert expected in err.message
    caret = err.caret()
    assert caret is not None and caret.splitlines()[1] == " " * (col - 1) + "^"
    assert "\n" not in err.message


def test_malformed_corpus_covers_every_kind_of_error() -> None:
    names = {p.stem for p in MALFORMED}
    for prefix in ("syntax_", "undeclared_variable", "out_of_domain", "duplicate_variable",
                   "duplicate_contract", "bool_int_mix", "enum_value_not_in_domain",
                   "gr1_eventually", "gr1_until", "gr1_nested_next", "gr1_next_in_init",
                   "assumption_next_output", "undeclared_contract_check"):
        assert any(n.startswith(prefix) for n in names), prefix


# ---------------------------------------------------------------- precedence

@pytest.mark.parametrize("text, expected", [
    ("!a = b", Op("!", (Op("=", (Name("a"), Name("b"))),))),
    ("X a = b", Op("X", (Op("=", (Name("a"), Name("b"))),))),
    ("!a && b", Op("&", (Op("!", (Name("a"),)), Name("b")))),
    ("a -> b -> c", Op("->", (Name("a"), Op("->", (Name("b"), Name("c")))))),
    ("a <-> b <-> c", Op("<->", (Op("<->", (Name("a"), Name("b"))), Name("c")))),
    ("a <-> b -> c", Op("<->", (Name("a"), Op("->", (Name("b"), Name("c")))))),
    ("a || b && c", Op("|", (Name("a"), Op("&", (Name("b"), Name("c")))))),
    ("a || b ^ c", Op("|", (Name("a"), Op("^", (Name("b"), Name("c")))))),
    ("a ^ b && c", Op("^", (Name("a"), Op("&", (Name("b"), Name("c")))))),
    ("a && b U c", Op("&", (Name("a"), Op("U", (Name("b"), Name("c")))))),
    ("a U b R c", Op("U", (Name("a"), Op("R", (Name("b"), Name("c")))))),
    ("[]<> a", Op("G", (Op("F", (Name("a"),)),))),
    ("a & b & c", Op("&", (Name("a"), Name("b"), Name("c")))),
    ("(a & b) & c", Op("&", (Op("&", (Name("a"), Name("b"))), Name("c")))),
    ("a | b || c", Op("|", (Name("a"), Name("b"), Name("c")))),
    ("x + y * z", Op("+", (Name("x"), Op("*", (Name("y"), Name("z")))))),
    ("x - y - z", Op("-", (Op("-", (Name("x"), Name("y"))), Name("z")))),
    ("-x * y", Op("*", (Op("neg", (Name("x"),)), Name("y")))),
    ("x-1 = 2", Op("=", (Op("-", (Name("x"), Const(1))), Const(2)))),
    ("x = -1", Op("=", (Name("x"), Const(-1)))),
    ("x - -1 < 0", Op("<", (Op("-", (Name("x"), Const(-1))), Const(0)))),
    ("-(1) = x", Op("=", (Op("neg", (Const(1),)), Name("x")))),
    ("x % 4 == y / 2", Op("=", (Op("%", (Name("x"), Const(4))), Op("/", (Name("y"), Const(2)))))),
    ("next(x) = x' + 1", Op("=", (Name("x", True), Op("+", (Name("x", True), Const(1)))))),
    ("true | TRUE | True", Op("|", (Const(True), Const(True), Const(True)))),
    ("false & FALSE", Op("&", (Const(False), Const(False)))),
    ("if a then b else c -> d",
     Op("ite", (Name("a"), Name("b"), Op("->", (Name("c"), Name("d")))))),
    ("x' = (if a then x else 0)",
     Op("=", (Name("x", True), Op("ite", (Name("a"), Name("x"), Const(0)))))),
])
def test_precedence(text: str, expected: object) -> None:
    assert parse_formula(text) == expected


def test_keywords_of_clauses_and_classification() -> None:
    c = parse_text(contract_text(
        "init c = 0; c = 1 || c = 2; always c' = c; [](c' != 0); [] X c = 1; "
        "infinitely often c = 3; []<> c = 2; l: init a; ")).contracts[0]
    g = c.guarantees
    assert [cl.formula for cl in g.init] == [
        Op("=", (Name("c"), Const(0))),
        Op("|", (Op("=", (Name("c"), Const(1))), Op("=", (Name("c"), Const(2))))),
        Name("a")]
    assert g.init[2].name == "l"
    assert [cl.formula for cl in g.safety] == [
        Op("=", (Name("c", True), Name("c"))), Op("!=", (Name("c", True), Const(0))),
        Op("=", (Name("c", True), Const(1)))]
    assert [cl.formula for cl in g.justice] == [
        Op("=", (Name("c"), Const(3))), Op("=", (Name("c"), Const(2)))]


def test_enum_literals_resolve_to_constants() -> None:
    f = only_clause("always m = idle -> m' = run;")
    assert f == Op("->", (Op("=", (Name("m"), Const("idle"))),
                          Op("=", (Name("m", True), Const("run")))))


def test_declarations() -> None:
    m = parse_text("contract D { input a, b : bool; input n : -3..-1; output e : {x, y}; "
                   "output k : boolean; }")
    c = m.contracts[0]
    assert [(v.name, v.domain, v.owner) for v in c.variables] == [
        ("a", Domain.boolean(), "env"), ("b", Domain.boolean(), "env"),
        ("n", Domain.int_range(-3, -1), "env"), ("e", Domain.enum(["x", "y"]), "sys"),
        ("k", Domain.boolean(), "sys")]


def test_comments_and_blank_input() -> None:
    assert parse_text("") == Module((), (), "<string>")
    assert parse_text("# only a comment\n// and another\n") == Module((), (), "<string>")
    m = parse_text("contract A { // c\n output b : bool; # d\n }")
    assert m.names == ("A",)


# ---------------------------------------------------------------- checks

def test_checks() -> None:
    m = parse_text("contract A {} contract B {} contract C {}\n"
                   "check A <= B || C && A / B;\n"
                   "check consistent (A || B) || C;\n"
                   "check compatible A; check well_separated A || B; check vacuity C;")
    a, b, c = (ContractRef(n) for n in "ABC")
    assert m.checks == (
        CheckDecl("refines", (a, ContractOp("||", (b, ContractOp("&&", (c, ContractOp(
            "/", (a, b)))))))),
        CheckDecl("consistent", (ContractOp("||", (ContractOp("||", (a, b)), c)),)),
        CheckDecl("compatible", (a,)),
        CheckDecl("well_separated", (ContractOp("||", (a, b)),)),
        CheckDecl("vacuity", (c,)),
    )
    first = m.checks[0]
    assert first.loc is not None and (first.loc.line, first.loc.col) == (2, 1)
    ref = first.args[0]
    assert isinstance(ref, ContractRef) and ref.loc is not None and ref.loc.col == 7


def test_check_may_precede_its_contracts() -> None:
    m = parse_text("check consistent A; contract A {}")
    assert m.checks[0].args == (ContractRef("A"),)


def test_undeclared_contract_points_at_the_reference() -> None:
    with pytest.raises(SpecError) as info:
        parse_text("contract A {}\ncheck A <= (A || Nope);", "sys.mcs")
    assert info.value.one_line().startswith("sys.mcs:2:18: undeclared contract \"Nope\"")


# ---------------------------------------------------------------- locations

def test_every_node_has_a_location() -> None:
    text = "contract T {\n  input a : bool;\n  output c : 0..3;\n  guarantee {\n" \
           "    always a -> c' = c + 1;\n  }\n}\n"
    c = parse_text(text, "t.mcs").contracts[0]
    (cl,) = c.guarantees.safety
    assert cl.loc is not None and (cl.loc.line, cl.loc.col) == (5, 5)
    assert cl.loc.source_line == "    always a -> c' = c + 1;"
    got = {(type(n).__name__, getattr(n, "op", getattr(n, "name", getattr(n, "value", None))),
            n.loc.line, n.loc.col) for n in walk(cl.formula) if n.loc is not None}
    assert got == {("Op", "->", 5, 14), ("Name", "a", 5, 12), ("Op", "=", 5, 20),
                   ("Name", "c", 5, 17), ("Op", "+", 5, 24), ("Name", "c", 5, 22),
                   ("Const", 1, 5, 26)}
    assert all(n.loc is not None and n.loc.source_line for n in walk(cl.formula))


def test_clause_without_keyword_starts_at_its_first_token() -> None:
    c = parse_text("contract T { input a : bool; guarantee {\n  ((a)) -> a;\n"
                   "  (a) && (!a || a);\n }}").contracts[0]
    first, second = c.guarantees.init
    assert first.loc is not None and (first.loc.line, first.loc.col) == (2, 3)
    assert second.loc is not None and (second.loc.line, second.loc.col) == (3, 3)


# ---------------------------------------------------------------- errors

@pytest.mark.parametrize("text, line, col, fragment", [
    ("contract A { output b : bool; guarantee { init b\n}}", 1, 49,
     'expected ";" after the clause'),
    ("contract A { output b : bool guarantee {} }", 1, 30, 'expected ";" after the declaration'),
    ("contract A { output b : bool; }\ncheck consistent A", 2, 19, 'expected ";" after the check'),
    # an unclosed "(" is reported where it opens, naming where the clause ran on
    ("contract A { output b : bool; guarantee { init (b; }}", 1, 48,
     'this "(" is never closed: expected ")" before ";" at 1:50'),
    # a ")" missing before another operand is not an unclosed parenthesis
    ("contract A { output b : bool; guarantee { init (b b); }}", 1, 51,
     'expected an operator or ")", found the name "b"'),
    ("contract A { output b : 0..; }", 1, 28, "expected a number"),
    ("contract A { output b : bool; } }", 1, 33, 'expected "contract", "check" or the end of the file, found "}"'),
    ("contract { }", 1, 10, "expected a name"),
    ("contract A { output b : bool; guarantee { init b $; }}", 1, 50, 'unexpected character "$"'),
    ("contract A { output b : bool; guarantee { init 'b; }}", 1, 48, "a prime can only follow"),
    ("contract A { output b : bool; guarantee { U: init b; }}", 1, 43, "expected a clause"),
    ("contract A { output b : bool; guarantee { init b = 99999999999999999999999999; }}",
     1, 50, "cannot compare"),
    ("contract A { output b : 0..1; } check A <= A % A;", 1, 46, "not a contract operator"),
    ("contract A { output b : {x, y}; output c : {y, z}; }", 1, 45, None),
    ("contract A { output x : bool; output c : {x, y}; }", 1, 38,
     'enum value "x" of c is also the name of a variable'),
    ("contract if { }", 1, 10, None),
    ("contract A { output b : bool; guarantee { init b; } }\ncontract B {\n", 3, 1, None),
])
def test_syntax_and_name_errors(text: str, line: int, col: int, fragment: str | None) -> None:
    try:
        parse_text(text, "x.mcs")
    except SpecError as e:
        assert e.loc is not None
        if fragment is not None:
            assert fragment in e.message
            assert (e.loc.line, e.loc.col) == (line, col), e.one_line()
        return
    assert fragment is None  # some of these are legal: two enums may share a value


def test_reserved_words_cannot_be_names() -> None:
    for text in ("contract A { input next : bool; }", "contract A { output c : {a, X}; }",
                 "contract A { input a : bool; guarantee { R: init a; } }",
                 "contract init { }"):
        with pytest.raises(SpecError, match="reserved word"):
            parse_text(text)
    with pytest.raises(SpecError, match="reserved word"):
        _module(LarkDriver(lark_parser()), "contract A { input a : bool; guarantee { R: init a; } }",
                "<string>")


def test_deep_nesting_is_a_spec_error() -> None:
    deep = "!" * (MAX_DEPTH + 10) + "a"
    with pytest.raises(SpecError, match="nested too deeply"):
        parse_text(contract_text(f"init {deep};"))
    with pytest.raises(SpecError, match="nested too deeply"):
        parse_formula(deep)
    # parentheses alone do not nest the tree
    assert parse_formula("(" * 5000 + "a" + ")" * 5000) == Name("a")
    shallow = "!" * (MAX_DEPTH - 5) + "a"
    assert parse_text(contract_text(f"init {shallow};")).contracts


def test_huge_numbers_are_errors_not_crashes() -> None:
    with pytest.raises(SpecError):
        parse_formula("x = " + "9" * 5000)


def test_parse_file_errors(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="cannot read"):
        parse_file(tmp_path / "missing.mcs")
    bad = tmp_path / "latin1.mcs"
    bad.write_bytes(b"contract A { } # \xff\n")
    with pytest.raises(SpecError, match="not UTF-8"):
        parse_file(bad)
    good = tmp_path / "ok.mcs"
    good.write_text("contract A { output b : bool; }\r\n", encoding="utf-8")
    assert parse_file(good).names == ("A",)


def test_crlf_lines_keep_clean_source_lines() -> None:
    with pytest.raises(SpecError) as info:
        parse_text("contract A {\r\n output b : bool;\r\n guarantee { init c; }\r\n}\r\n")
    assert info.value.loc is not None and info.value.loc.source_line == " guarantee { init c; }"


def test_fast_lexer_agrees_with_lark_on_every_fixed_token() -> None:
    from mcsynth.logic.tokens import KEYWORDS, SYMBOLS, DriverState, scan_tokens
    lk = lark_parser()
    for text, kind in {**KEYWORDS, **SYMBOLS}.items():
        # lark's context-free lexer splits "<>" into two comparisons; its
        # contextual lexer never offers both at once, and neither do we
        if text != "<>":
            (tok,) = list(lk.lex(text))
            assert tok.type == kind, text
        (mine,) = list(scan_tokens(text, DriverState(0, None)))
        assert (mine.type, str(mine), mine.line, mine.column) == (kind, text, 1, 1)
    # and the variable-length ones, with positions across lines and comments
    text = "a1 # c\n  = -12 x'' // d\n\t42"
    mine = [(t.type, str(t), t.line, t.column) for t in scan_tokens(text, DriverState(0, None))]
    assert mine == [("NAME", "a1", 1, 1), ("CMP", "=", 2, 3), ("SIGNED_INT", "-12", 2, 5),
                    ("NAME", "x", 2, 9), ("PRIME", "''", 2, 10), ("INT", "42", 3, 2)]
    after_operand = [t.type for t in scan_tokens("x -1", DriverState(0, None))]
    assert after_operand == ["NAME", "MINUS", "INT"]


def test_bench_parse_counts_what_it_generates() -> None:
    from mcsynth.bench.parse import bench_parse, generate_spec
    r = bench_parse(300, repeat=1)
    assert r["n_clauses"] == 300 and r["parsed_clauses"] == 302
    assert r["lines"] == generate_spec(300).count("\n") and r["seconds"] > 0
    spec = parse_text(generate_spec(300)).contracts[0].to_spec()
    assert len(spec.sys_safety) == 300 and len(spec.inputs) == len(spec.outputs) == 100
