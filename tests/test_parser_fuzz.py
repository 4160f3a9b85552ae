"""Property tests of the parser and printer (hypothesis).

* random token soup and mutated corpus files: the parser returns a Module
  or raises a SpecError with a location -- never another exception -- and
  lark's own driver reaches the same outcome as the fast driver;
* random formulas: printing then parsing gives the same tree back.
"""

from __future__ import annotations

import os
from typing import Any

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import ENCODINGS
from mcsynth.errors import SpecError
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.lalr import LarkDriver, lark_parser
from mcsynth.logic.parser import _module, parse_formula, parse_text
from mcsynth.logic.printer import format_formula, format_module
from mcsynth.logic.spec import Module
from mcsynth.logic.typecheck import check_formula

# MCSYNTH_FUZZ_EXAMPLES scales every test here (e.g. 5000 for a long run);
# no example database, so nothing is written into the working tree
SCALE = int(os.environ.get("MCSYNTH_FUZZ_EXAMPLES", "300"))
SETTINGS = settings(max_examples=SCALE, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

CORPUS_TEXTS = [p.read_text(encoding="utf-8")
                for p in sorted((ENCODINGS / "specs").glob("*.mcs"))]

TOKENS = [
    "contract", "input", "output", "assume", "guarantee", "init", "always", "infinitely",
    "often", "check", "consistent", "compatible", "well_separated", "vacuity", "bool",
    "boolean", "true", "FALSE", "X", "U", "R", "next", "if", "then", "else",
    "a", "b", "c", "A", "B", "x1", "red", "green", "0", "1", "3", "-1", "-7", "42",
    "!", "&&", "&", "||", "|", "^", "->", "<->", "[]", "<>", "=", "==", "!=", "<", "<=", ">",
    ">=", "+", "-", "*", "/", "%", "'", "(", ")", "{", "}", ";", ":", ",", "..",
    "# note\n", "// note\n", "\n", "@", "$", "\t", "\u00e9", "\x00", "'''",
]

SEPARATORS = st.sampled_from(["", " ", "  ", "\n", "\r\n", "\t"])


def outcome(text: str, driver: Any = None) -> Module | SpecError:
    """The module, or the SpecError; anything else escapes and fails the test."""
    try:
        if driver is None:
            return parse_text(text, "fuzz.mcs")
        return _module(driver, text, "fuzz.mcs")
    except SpecError as e:
        return e


def check_outcome(text: str) -> None:
    got = outcome(text)
    if isinstance(got, SpecError):
        loc = got.loc
        assert loc is not None, got.message
        assert loc.file == "fuzz.mcs"
        n_lines = text.count("\n") + 1
        assert 1 <= loc.line <= n_lines and loc.col >= 1, (loc, text)
        assert "\n" not in got.one_line()
        caret = got.caret()
        assert caret is not None
    else:
        assert isinstance(got, Module)
        # whatever parses also prints and parses back to itself
        assert parse_text(format_module(got), "fuzz.mcs") == got
    other = outcome(text, LarkDriver(lark_parser()))
    assert isinstance(other, SpecError) == isinstance(got, SpecError), (text, got, other)
    if isinstance(got, Module):
        assert other == got


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(TOKENS), SEPARATORS), max_size=60))
def test_token_soup_gives_module_or_spec_error(parts: list[tuple[str, str]]) -> None:
    check_outcome("".join(tok + sep for tok, sep in parts))


@SETTINGS
@given(st.sampled_from(TOKENS[:40]), st.lists(st.tuples(st.sampled_from(TOKENS), SEPARATORS),
                                               max_size=25))
def test_token_soup_inside_a_guarantee(first: str, parts: list[tuple[str, str]]) -> None:
    body = first + " " + "".join(tok + sep for tok, sep in parts)
    check_outcome("contract A {\n input a, b : bool;\n output c : -1..3;\n"
                  " output m : {red, green};\n guarantee {\n  " + body + "\n }\n}\n")


MUTATION = st.tuples(st.sampled_from(["delete", "insert", "swap", "duplicate"]),
                     st.integers(min_value=0, max_value=10 ** 6),
                     st.sampled_from(list("'(){};:,.!&|-<>=[]#/\n 0aX") + ["always", "U"]))


@SETTINGS
@given(st.sampled_from(CORPUS_TEXTS), st.lists(MUTATION, min_size=1, max_size=4))
def test_mutated_corpus_gives_module_or_spec_error(text: str,
                                                   edits: list[tuple[str, int, str]]) -> None:
    chars = text
    for kind, where, piece in edits:
        i = where % (len(chars) + 1)
        if kind == "delete":
            chars = chars[:i] + chars[i + 1:]
        elif kind == "insert":
            chars = chars[:i] + piece + chars[i:]
        elif kind == "swap" and i + 1 < len(chars):
            chars = chars[:i] + chars[i + 1] + chars[i] + chars[i + 2:]
        else:
            chars = chars[:i] + chars[i:i + 8] + chars[i:]
    check_outcome(chars)


# ---------------------------------------------------------------- formulas

NAMES = st.sampled_from(["a", "b", "x", "y_1", "Zed"])
LEAVES: st.SearchStrategy[Formula] = st.one_of(
    st.builds(Name, NAMES, st.booleans()),
    st.builds(Const, st.integers(min_value=-20, max_value=20)),
    st.builds(Const, st.booleans()),
)


def _extend(children: st.SearchStrategy[Formula]) -> st.SearchStrategy[Formula]:
    unary = st.builds(lambda op, f: Op(op, (f,)), st.sampled_from(["!", "X", "G", "F", "neg"]),
                      children)
    binary = st.builds(lambda op, f, g: Op(op, (f, g)),
                       st.sampled_from(["->", "<->", "^", "U", "R", "=", "!=", "<", "<=", ">",
                                        ">=", "+", "-", "*", "/", "%"]), children, children)
    nary = st.builds(lambda op, fs: Op(op, tuple(fs)), st.sampled_from(["&", "|"]),
                     st.lists(children, min_size=2, max_size=4))
    ite = st.builds(lambda c, f, g: Op("ite", (c, f, g)), children, children, children)
    return st.one_of(unary, binary, nary, ite)


FORMULAS = st.recursive(LEAVES, _extend, max_leaves=25)


@settings(max_examples=SCALE * 5 // 3, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(FORMULAS)
def test_random_formula_prints_and_parses_back(f: Formula) -> None:
    text = format_formula(f)
    assert parse_formula(text) == f, text


VARS = {v.name: v for v in (
    Variable("p", Domain.boolean(), "env"), Variable("q", Domain.boolean(), "sys"),
    Variable("n", Domain.int_range(-2, 3), "env"), Variable("k", Domain.int_range(0, 4), "sys"),
    Variable("m", Domain.enum(["red", "green", "blue"]), "sys"))}

INT_LEAF = st.one_of(st.builds(Name, st.sampled_from(["n", "k"]), st.booleans()),
                     st.builds(Const, st.integers(min_value=-2, max_value=4)))
INTS = st.recursive(INT_LEAF, lambda ch: st.one_of(
    st.builds(lambda op, f, g: Op(op, (f, g)), st.sampled_from(["+", "-", "*", "/", "%"]), ch, ch),
    st.builds(lambda f: Op("neg", (f,)), ch)), max_leaves=6)
ATOMS = st.one_of(
    st.builds(Name, st.sampled_from(["p", "q"]), st.booleans()),
    st.builds(Const, st.booleans()),
    st.builds(lambda op, f, g: Op(op, (f, g)), st.sampled_from(["=", "!=", "<", "<=", ">", ">="]),
              INTS, INTS),
    st.builds(lambda primed, lit: Op("=", (Name("m", primed), Const(lit))), st.booleans(),
              st.sampled_from(["red", "green", "blue"])),
)
BOOLS = st.recursive(ATOMS, lambda ch: st.one_of(
    st.builds(lambda f: Op("!", (f,)), ch),
    st.builds(lambda op, f, g: Op(op, (f, g)), st.sampled_from(["->", "<->", "^", "="]), ch, ch),
    st.builds(lambda op, fs: Op(op, tuple(fs)), st.sampled_from(["&", "|"]),
              st.lists(ch, min_size=2, max_size=3))), max_leaves=12)


@settings(max_examples=SCALE, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(BOOLS)
def test_typed_formula_round_trips_through_a_contract(f: Formula) -> None:
    try:
        expected = check_formula(f, VARS)
    except SpecError:
        assume(False)
        return
    text = ("contract T { input p : bool; input n : -2..3; output q : bool; output k : 0..4; "
            f"output m : {{red, green, blue}}; guarantee {{ always {format_formula(f)}; }} }}")
    (clause,) = parse_text(text).contracts[0].guarantees.safety
    assert clause.formula == expected
