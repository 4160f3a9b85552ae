"""The gr1c reader and writer against gr1c's own corpus and its grammar.

Every ``reject`` row of ``VERDICTS.tsv`` must be refused with a located
SpecError, every ``reachability-game`` row with an error that says so, and
every GR(1) file must load and round-trip gr1c -> native -> gr1c.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import CORPUS
from mcsynth.errors import SpecError
from mcsynth.formats.gr1c import parse_gr1c, read_gr1c
from mcsynth.formats.gr1c_writer import write_gr1c
from mcsynth.logic.ast import Const, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.typecheck import RawClause, build_contract

GR1C = CORPUS / "gr1c"


def _rows() -> list[tuple[str, str]]:
    tsv = GR1C / "VERDICTS.tsv"
    if not tsv.exists():
        return []
    out = []
    for line in tsv.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        cols = line.split("\t")
        out.append((cols[0], cols[3]))
    return out


ROWS = _rows()
needs_corpus = pytest.mark.skipif(not ROWS, reason="peer corpus not present")


def _by(expected: set[str]) -> list[str]:
    return [f for f, e in ROWS if e in expected]


@needs_corpus
@pytest.mark.parametrize("name", _by({"reject"}))
def test_gr1c_rejects_are_rejected_with_a_location(name: str) -> None:
    path = GR1C / name
    with pytest.raises(SpecError) as exc:
        read_gr1c(path)
    e = exc.value
    assert e.loc is not None and e.loc.file == str(path)
    lines = path.read_text().splitlines()
    assert 1 <= e.loc.line <= max(len(lines), 1)
    assert e.caret() is not None
    assert e.one_line().startswith(f"{path}:{e.loc.line}:{e.loc.col}: ")


@needs_corpus
@pytest.mark.parametrize("name", _by({"reachability-game"}))
def test_reachability_games_are_refused_as_such(name: str) -> None:
    with pytest.raises(SpecError, match="reachability game") as exc:
        read_gr1c(GR1C / name)
    assert exc.value.loc is not None
    line = (GR1C / name).read_text().splitlines()[exc.value.loc.line - 1]
    assert "<>" in line


@needs_corpus
@pytest.mark.parametrize("name", _by({"realizable", "unrealizable"}))
def test_gr1_corpus_loads_and_round_trips(name: str) -> None:
    from mcsynth.logic.parser import parse_text
    from mcsynth.logic.printer import format_contract
    c = read_gr1c(GR1C / name).contracts[0]
    assert c.variables, "every gr1c spec declares a variable"
    back = parse_gr1c(write_gr1c(c), "back.spc").contracts[0]
    assert back == c
    native = parse_text(format_contract(c), "n.mcs").contracts[0]
    assert native == c
    assert parse_gr1c(write_gr1c(native), "again.spc").contracts[0] == c


@needs_corpus
def test_counter_example_reads_as_written() -> None:
    c = read_gr1c(GR1C / "examples_counter.spc").contracts[0]
    (y,) = c.outputs
    assert y.name == "y" and y.domain == Domain.int_range(0, 4)
    assert len(c.guarantees.safety) == 5 and len(c.guarantees.justice) == 2
    assert c.guarantees.init[0].formula == Op("=", (Name("y"), Const(4)))
    # each clause points at its own line
    lines = [cl.loc.line for cl in c.guarantees.safety if cl.loc]
    assert lines == sorted(lines) and len(set(lines)) == 5


def test_and_or_share_one_precedence_level_as_in_gr1c() -> None:
    c = parse_gr1c("ENV: a b c;\nSYSGOAL: []<>(a | b & c);").contracts[0]
    f = c.guarantees.justice[0].formula
    assert f == Op("&", (Op("|", (Name("a"), Name("b"))), Name("c")))
    c = parse_gr1c("ENV: a b c;\nSYSGOAL: []<>a & b | c;").contracts[0]
    assert c.guarantees.justice[0].formula == Op("|", (Op("&", (Name("a"), Name("b"))),
                                                        Name("c")))


def test_transition_conjuncts_and_init_conjuncts_become_clauses() -> None:
    text = ("ENV: x;\nSYS: y [0,3];\nENVINIT: x & !x | x;\nSYSINIT: y = 0 & (y = 0 & y < 2);\n"
            "SYSTRANS: [](y' = 1 & x) & [](y' < 3);\nSYSGOAL: []<>y=3 & []<>(y=0);\n")
    c = parse_gr1c(text, "t.spc").contracts[0]
    assert len(c.assumptions.init) == 1          # top-level | : one clause
    assert len(c.guarantees.init) == 2           # a parenthesized group stays one clause
    assert len(c.guarantees.safety) == 2
    assert [cl.loc.line for cl in c.guarantees.safety if cl.loc] == [5, 5]
    assert len(c.guarantees.justice) == 2


def test_out_of_range_literals_are_constant_as_in_gr1c() -> None:
    c = parse_gr1c("SYS: y [0,2];\nSYSTRANS: [](!(y' = 3)) & [](y' != 7);\n").contracts[0]
    assert [cl.formula for cl in c.guarantees.safety] == [Op("!", (Const(False),)), Const(True)]


def test_boolean_compared_with_a_number_reads_as_a_literal() -> None:
    c = parse_gr1c("ENV: x;\nENVINIT: x = 0;\n").contracts[0]
    assert c.assumptions.init[0].formula == Op("!", (Name("x"),))


@pytest.mark.parametrize("text,where,msg", [
    ("ENV: x;\nSYS: y;\nSYSINIT: y\nSYSGOAL: []<>y;\n", (4, 1), 'missing ";"'),
    ("ENV: x;\nENVTRANS: x';\n", (2, 11), "conjunction of []"),
    ("SYS: y [1,3];\n", (1, 9), "lower bound"),
    ("SYS: y [0,x];\n", (1, 11), "non-negative integer"),
    ("SYS: y;\nSYSINIT: y = z;\n", (2, 14), "compares a variable with a number"),
    ("SYS: y;\nSYSINIT: z;\n", (2, 10), 'undeclared variable "z"'),
    ("SYS: y;\nSYSINIT: y';\n", (2, 10), "next value"),
    ("SYS: y;\nSYSGOAL: []<>y';\n", (2, 14), "next value"),
    ("SYS: y;\nSYSINIT: y;\nSYSINIT: !y;\n", (3, 1), "duplicate SYSINIT"),
    ("SYS: y;\nSYSGOAL: <>y;\n", (2, 10), "reachability game"),
    ("SYS: y;\n  SYSINIT: y;\n", (2, 3), "beginning of a line"),
    ("SYS: 3y;\n", (1, 6), "invalid variable name"),
    ("SYS: y;\nSYSINIT: (y;\n", (2, 12), '")"'),
    ("# only a comment\n", (1, 1), "no variables"),
])
def test_errors_are_located(text: str, where: tuple[int, int], msg: str) -> None:
    with pytest.raises(SpecError) as exc:
        parse_gr1c(text, "bad.spc")
    e = exc.value
    assert msg in e.message
    assert e.loc is not None and (e.loc.line, e.loc.col) == where, e.one_line()
    assert e.loc.source_line == text.splitlines()[where[0] - 1]


def _contract() -> "object":
    vs = [Variable("door", BOOL, "env"), Variable("cmd", Domain.enum(["stay", "up", "down"]),
                                                  "sys"),
          Variable("pos", Domain.int_range(-2, 3), "sys")]
    raw = [
        RawClause("assume", "init", Op("!", (Name("door"),))),
        RawClause("guarantee", "init", Op("&", (Op("=", (Name("pos"), Const(-2))),
                                                 Op("=", (Name("cmd"), Const("stay")))))),
        RawClause("guarantee", "safety", Op("->", (Op("=", (Name("cmd", True), Const("up"))),
                                                    Op("=", (Name("pos", True),
                                                             Op("+", (Name("pos"),
                                                                      Const(1)))))))),
        RawClause("guarantee", "justice", Op(">=", (Name("pos"), Const(2)))),
    ]
    return build_contract("Door", vs, raw)


def test_writer_records_enums_and_offsets_and_stays_gr1c() -> None:
    c = _contract()
    text = write_gr1c(c)  # type: ignore[arg-type]
    assert "pos [0,5]" in text and "cmd [0,2]" in text
    assert "#@mcsynth var pos int -2 3" in text and "#@mcsynth var cmd enum stay up down" in text
    # what gr1c itself sees: only VAR op NUMBER atoms with non-negative numbers
    body = "\n".join(ln.split("#", 1)[0] for ln in text.splitlines())
    assert "+" not in body and "-2" not in body and "up" not in body
    back = parse_gr1c(text, "d.spc").contracts[0]
    assert back.variables == c.variables  # type: ignore[attr-defined]
    assert back.guarantees.init == c.guarantees.init  # type: ignore[attr-defined]
    assert back.guarantees.justice == c.guarantees.justice  # type: ignore[attr-defined]
    # the arithmetic clause comes back as an equivalent expansion
    f = c.guarantees.safety[0].formula  # type: ignore[attr-defined]
    g = back.guarantees.safety[0].formula
    vars_ = {v.name: v for v in back.variables}
    grid = np.indices((3, 6, 6))
    a = {"cmd'": grid[0], "pos": grid[1] - 2, "pos'": grid[2] - 2}
    assert np.array_equal(compile_formula(f, vars_)(a), compile_formula(g, vars_)(a))


def test_reading_without_the_pragmas_gives_plain_gr1c_ints(tmp_path: Path) -> None:
    text = "\n".join(ln for ln in write_gr1c(_contract()).splitlines()  # type: ignore[arg-type]
                     if not ln.startswith("#@mcsynth"))
    p = tmp_path / "plain.spc"
    p.write_text(text)
    c = read_gr1c(p).contracts[0]
    assert c.name == "plain"
    assert {v.name: v.domain for v in c.variables} == {
        "door": BOOL, "cmd": Domain.int_range(0, 2), "pos": Domain.int_range(0, 5)}


def test_pragma_that_does_not_fit_is_an_error() -> None:
    with pytest.raises(SpecError, match="pragma") as exc:
        parse_gr1c("#@mcsynth var y int 1 9\nSYS: y [0,3];\n", "p.spc")
    assert exc.value.loc is not None and exc.value.loc.line == 2


def test_invalid_names_cannot_be_written() -> None:
    c = build_contract("C", [Variable("_x", BOOL, "sys")], [])
    with pytest.raises(SpecError, match="not a valid gr1c name"):
        write_gr1c(c)


_SEED_TEXT = ("ENV: x;\nSYS: y [0,3] z;\nENVINIT: !x;\nENVTRANS: [](x -> !x');\n"
              "ENVGOAL: []<>x;\nSYSINIT: y = 0 & z;\n"
              "SYSTRANS: [](y' <= 2 | z') & [](x -> y' != 1);\nSYSGOAL: []<>(y = 3) & []<>!z;\n")
_PIECES = list("()[]<>-=!&|'$;:,#. \n0123xyz") + ["[]<>", "[]", "SYSINIT:", "True", "[0,"]


@settings(max_examples=150, deadline=None, database=None)
@given(st.lists(st.tuples(st.integers(0, len(_SEED_TEXT)), st.sampled_from(["del", "ins"]),
                          st.sampled_from(_PIECES)), min_size=1, max_size=4))
def test_mutated_text_gives_a_spec_or_a_located_error(edits: list[tuple[int, str, str]]) -> None:
    text = _SEED_TEXT
    for pos, what, piece in edits:
        pos = min(pos, len(text))
        text = text[:pos] + text[pos + 1:] if what == "del" else text[:pos] + piece + text[pos:]
    try:
        parse_gr1c(text, "fuzz.spc")
    except SpecError as e:
        assert e.loc is not None and e.loc.file == "fuzz.spc"


@needs_corpus
@pytest.mark.parametrize("name", ["examples_jit_1troll.spc", "examples_counter.spc",
                                  "gen_lift5_unreal.spc", "tests_specs_trivial_un.spc",
                                  "examples_PitPnuSaa2006_liftcon3.spc"])
def test_read_specs_get_the_gr1c_verdict(name: str) -> None:
    from mcsynth.synthesis.explicit import synthesize
    expected = dict(ROWS)[name]
    spec = read_gr1c(GR1C / name).contracts[0].to_spec()
    res = synthesize(spec, strategy=False, counterstrategy=False, timeout=60)
    assert res.status.value == expected
