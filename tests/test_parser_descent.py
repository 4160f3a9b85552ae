"""The recursive-descent fast path against the LALR path of the parser.

``parse_text`` first tries :func:`mcsynth.logic.descent.descent`; whatever
that path accepts must be exactly what the grammar (lark's tables) gives --
the same contracts, clauses and nodes with the same locations (line, column
and source line of every node) -- and whatever the grammar rejects it must
decline, so every error message comes from the grammar.  Checked on every
file of ``encodings/``, on generated robot contracts, and on random text.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ENCODINGS
from mcsynth.errors import Loc, SpecError
from mcsynth.logic.ast import Const, Name, Op
from mcsynth.logic.descent import Decline, descent
from mcsynth.logic.lalr import LarkDriver, lalr_parser, lark_parser
from mcsynth.logic.parser import _module, _run, parse_formula, parse_text
from mcsynth.logic.spec import Module

SCALE = int(os.environ.get("MCSYNTH_FUZZ_EXAMPLES", "300"))
SETTINGS = settings(max_examples=SCALE, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

FILES = sorted(p for sub in ("specs", "systems") for p in (ENCODINGS / sub).glob("*.mcs"))
MALFORMED = sorted((ENCODINGS / "malformed").glob("*.mcs"))


def same(a: Any, b: Any, path: str = "module") -> None:
    """Structural equality that also compares every location (``==`` ignores them)."""
    assert type(a) is type(b), (path, a, b)
    if isinstance(a, Loc):
        assert (a.file, a.line, a.col, a.source_line) == (b.file, b.line, b.col,
                                                          b.source_line), (path, a, b)
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            same(x, y, f"{path}[{i}]")
    elif dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    else:
        assert a == b, (path, a, b)


def lark_outcome(text: str, filename: str = "t.mcs") -> Module | SpecError:
    """What the LALR path (lark's tables, the driver that reports errors) gives."""
    try:
        return _module(lalr_parser(), text, filename)
    except SpecError as e:
        return e


def descent_outcome(text: str, filename: str = "t.mcs") -> Module | SpecError | None:
    """The module the fast path builds, None when it declines, or the error of the
    checks both paths share after parsing (contract names)."""
    try:
        return _module(_DescentOnly(filename), text, filename)
    except (Decline, RecursionError):
        return None
    except SpecError as e:
        return e


class _DescentOnly:
    """A stand-in driver: ``_run`` with ``parser=None`` falls back; this one does not."""

    def __init__(self, filename: str) -> None:
        self.filename = filename

    def parse(self, text: str, start: str = "start") -> Any:
        lines = [ln.rstrip("\r") for ln in text.split("\n")]
        return descent(text, self.filename, lines, start)


def agree(text: str) -> None:
    ref = lark_outcome(text)
    got = descent_outcome(text)
    if isinstance(ref, SpecError):
        assert got is None or (isinstance(got, SpecError) and got.message == ref.message
                               and got.loc == ref.loc), (text, ref)
        # and the public entry point reports the grammar's error, location included
        with pytest.raises(SpecError) as info:
            parse_text(text, "t.mcs")
        assert info.value.message == ref.message and info.value.loc == ref.loc
    else:
        assert isinstance(got, Module), (text, got)
        same(got, ref)


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_descent_builds_what_the_grammar_builds(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    ref = _module(LarkDriver(lark_parser()), text, str(path))
    same(_module(_DescentOnly(str(path)), text, str(path)), ref)


@pytest.mark.parametrize("path", MALFORMED, ids=[p.stem for p in MALFORMED])
def test_malformed_files_get_the_grammars_error(path: Path) -> None:
    agree(path.read_text(encoding="utf-8"))


def test_generated_robot_contracts_agree() -> None:
    from mcsynth.logic.printer import format_module
    from mcsynth.robots.contracts import all_contracts
    from mcsynth.robots.scenario import load_scenario
    s = load_scenario(str(ENCODINGS / "scenarios" / "paper_fig2.toml"))
    agree(format_module(Module(tuple(all_contracts(s).values()))))


@pytest.mark.parametrize("text", [
    "contract A { input x : -3..-1; output y : 0..2; guarantee { always y' = -x - 1; } }",
    "contract A { input x : 0..3; guarantee { always x - -1 = - 1 * -x; } }",
    "contract A { input x : 0..3; guarantee { init x-1 = 2; always x' -1 = x; } }",
    "contract A { input a, b : bool; guarantee { l: a & b & (a & b) & next(a & b); } }",
    "contract A { input a, b : bool; guarantee { (a) | b | a; ((a)) -> b <-> a -> b; } }",
    "contract A { input a, b : bool; guarantee { !a = b; X a U b R a; [] <> !a; } }",
    "contract A { input a : bool; guarantee { always if a then a else !a & a; } }",
    "contract A { input a : bool; guarantee { infinitely often a ' ; } }",
    "contract A { input n : 0..9; guarantee { n % 2 = n / 3 * 2 ^ n <= 4; } }",
    "contract A { input a : bool; }\ncontract B { output b : bool; }\n"
    "check A || B && (A || B) / A <= (A && B) || B;\ncheck consistent A || B;",
    # rejected: the fast path must decline and the grammar word the error
    "contract A { input a : bool; guarantee { a = !a; } }",
    "contract A { input a : bool; guarantee { - !a; } }",
    "contract A { input a : bool; guarantee { a -> if a then a else a; } }",
    "contract A { input a : bool; guarantee { a''; } }",
    "contract A { input a : bool; guarantee { (a)'; } }",
    "contract A { input x : - 1..3; }",
    "contract A { input x : 3..1; }",
    "contract A { input x : 0..3; guarantee { x = 1 = 1; } }",
    "contract A { input a : bool; guarantee { l: a; l: a; } }",
    "contract A { output m : {r, r}; }",
    "contract A { input a : bool; }\ncheck A < A;",
    "contract A { input a : bool; }\ncheck A * A <= A;",
    "contract A { input a : bool; guarantee { init a \x0b; } }",
])
def test_tricky_texts_agree(text: str) -> None:
    agree(text)


def test_formulas_agree() -> None:
    for text in ("-5 * x", "- 5 * x", "x-5", "x = -5", "next(a & b) & c", "!x = 1 U y",
                 "if a then b else c", "a U b U c", "a -> b -> c", "a <-> b <-> c"):
        lines = [text]
        ref, _ = _run(LarkDriver(lark_parser()), text, "<string>", "formula_only")
        same(descent(text, "<string>", lines, "formula_only"), ref)
        same(parse_formula(text), ref)
    for bad in ("a = b = c", "x + !y", "(a", "a b"):
        with pytest.raises(Decline):
            descent(bad, "<string>", [bad], "formula_only")


TOKENS = [
    "contract", "input", "output", "assume", "guarantee", "init", "always", "infinitely",
    "often", "check", "consistent", "compatible", "bool", "true", "FALSE", "X", "U", "R",
    "next", "if", "then", "else", "a", "b", "c", "A", "B", "red", "0", "1", "3", "-1", "42",
    "!", "&&", "&", "||", "|", "^", "->", "<->", "[]", "<>", "=", "==", "!=", "<", "<=", ">",
    ">=", "+", "-", "*", "/", "%", "'", "(", ")", "{", "}", ";", ":", ",", "..",
    "# note\n", "// note\n", "\n", "@", "\t", "\u00e9", "\x0b",
]
SEPARATORS = st.sampled_from(["", " ", "\n", "\r\n"])


@SETTINGS
@given(st.sampled_from(TOKENS[:36]), st.lists(st.tuples(st.sampled_from(TOKENS), SEPARATORS),
                                               max_size=25))
def test_random_clauses_agree(first: str, parts: list[tuple[str, str]]) -> None:
    body = first + " " + "".join(tok + sep for tok, sep in parts)
    agree("contract A {\n input a, b : bool;\n output c : -1..3;\n"
          " output red : {red_, green};\n guarantee {\n  " + body + "\n }\n}\n")


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(TOKENS), SEPARATORS), max_size=40))
def test_random_text_agrees(parts: list[tuple[str, str]]) -> None:
    agree("".join(tok + sep for tok, sep in parts))


def test_nodes_carry_their_own_token() -> None:
    text = "contract A { input x : 0..3;\n guarantee {\n always x' = 1 & x = 2 & -1 < x; } }"
    (cl,) = parse_text(text, "t.mcs").contracts[0].guarantees.safety
    lines = text.split("\n")
    assert cl.loc is not None and (cl.loc.line, cl.loc.col) == (3, 2)
    f = cl.formula
    assert isinstance(f, Op) and f.loc is not None and lines[2][f.loc.col - 1] == "&"
    seen = 0
    stack: list[Any] = [f]
    while stack:
        node = stack.pop()
        assert node.loc is not None and node.loc.source_line == lines[node.loc.line - 1]
        if isinstance(node, Name):
            assert lines[2][node.loc.col - 1:].startswith(node.name)
            seen += 1
        elif isinstance(node, Const) and not isinstance(node.value, bool):
            assert lines[2][node.loc.col - 1:].startswith(str(node.value))
        elif isinstance(node, Op):
            stack.extend(node.args)
    assert seen == 3
