"""The slugs readers and writers against slugs' corpus and grammar."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import CORPUS
from mcsynth.errors import SpecError
from mcsynth.formats.slugs import (
    parse_slugsin, parse_structuredslugs, read_slugsin, read_structuredslugs, write_slugsin,
    write_structuredslugs,
)
from mcsynth.logic.ast import Const, Name, Op
from mcsynth.logic.domains import BOOL, Domain
from mcsynth.logic.evaluate import compile_formula


def _manifest(folder: str) -> list[tuple[str, str, str]]:
    tsv = CORPUS / folder / "MANIFEST.tsv"
    if not tsv.exists():
        return []
    out = []
    for line in tsv.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        cols = line.split("\t") + ["", "", "", ""]
        out.append((cols[0], cols[1], cols[3]))
    return out


def _read(path: Path):  # type: ignore[no-untyped-def]
    if path.suffix in (".slugsin", ".txt"):
        return read_slugsin(path)
    return read_structuredslugs(path)


# special modes of the slugs binary that mcsynth does not implement
_SPECIAL = {"fastslow_fastslow_IROS.slugsin", "interleave_interleave.slugsin"}

ROWS = [("slugs", f, e) for f, e, _ in _manifest("slugs")] + \
    [("slugs-generated", f, e) for f, e, _ in _manifest("slugs-generated")]
GR1_ROWS = [(d, f) for d, f, e in ROWS if e in ("realizable", "unrealizable") and f not in _SPECIAL]


@pytest.mark.skipif(not GR1_ROWS, reason="peer corpus not present")
@pytest.mark.parametrize("folder,name", GR1_ROWS)
def test_slugs_corpus_loads_and_round_trips(folder: str, name: str) -> None:
    c = _read(CORPUS / folder / name).contracts[0]
    assert c.variables
    back = parse_structuredslugs(write_structuredslugs(c), "b.structuredslugs").contracts[0]
    assert back == c


@pytest.mark.skipif(not ROWS, reason="peer corpus not present")
@pytest.mark.parametrize("name", sorted(_SPECIAL))
def test_special_mode_files_are_refused_clearly(name: str) -> None:
    with pytest.raises(SpecError, match="mode, which mcsynth does not implement") as exc:
        read_slugsin(CORPUS / "slugs" / name)
    assert exc.value.loc is not None and exc.value.loc.col == 1


def test_infix_precedence_follows_slugs_grammar() -> None:
    text = "[INPUT]\na\nb\nc\n[SYS_TRANS]\na | b & c\na ^ b | c\na -> b <-> c\n"
    c = parse_structuredslugs(text).contracts[0]
    a, b, cc = Name("a"), Name("b"), Name("c")
    got = [cl.formula for cl in c.guarantees.safety]
    assert got == [Op("|", (a, Op("&", (b, cc)))),
                   Op("^", (a, Op("|", (b, cc)))),
                   Op("<->", (Op("->", (a, b)), cc))]


def test_prefix_lines_and_integers_with_arithmetic() -> None:
    text = ("[INPUT]\ninflow\n[OUTPUT]\nlevel: 3...10\n[SYS_TRANS]\n| ! inflow ! inflow'\n"
            "inflow -> (level' = level+1)\n(level'+1 = level) | level' >= 4\n"
            "[SYS_INIT]\nlevel = 3\n")
    c = parse_structuredslugs(text, "w.structuredslugs").contracts[0]
    assert c.outputs[0].domain == Domain.int_range(3, 10)
    s0, s1, s2 = (cl.formula for cl in c.guarantees.safety)
    assert s0 == Op("|", (Op("!", (Name("inflow"),)), Op("!", (Name("inflow", True),))))
    assert s1 == Op("->", (Name("inflow"), Op("=", (Name("level", True),
                                                     Op("+", (Name("level"), Const(1)))))))
    assert isinstance(s2, Op) and s2.op == "|"
    assert [cl.loc.line for cl in c.guarantees.safety if cl.loc] == [6, 7, 8]


def test_primed_liveness_goals_keep_their_meaning() -> None:
    text = ("[INPUT]\nr\n[OUTPUT]\nx:0...3\n[ENV_LIVENESS]\nr'\n[SYS_LIVENESS]\n"
            "x'=3 | x'>x\n")
    c = parse_structuredslugs(text).contracts[0]
    assert c.assumptions.justice[0].formula == Name("r")      # GF r' is GF r
    aux = c.outputs[-1]
    assert aux.name.startswith("slugs_live_sys") and aux.domain == BOOL
    assert c.guarantees.justice[0].formula == Name(aux.name)
    (defn,) = c.guarantees.safety
    f = defn.formula
    assert isinstance(f, Op) and f.op == "<->" and f.args[0] == Name(aux.name, True)


@pytest.mark.parametrize("text,where,msg", [
    ("a\n[INPUT]\n", (1, 1), "before the first section"),
    ("[INPUT]\nx:3..5\n", (2, 1), "lo...hi"),
    ("[INPUT]\nx:5...3\n", (2, 1), "empty range"),
    ("[INPUTS]\n", (1, 1), "unknown section"),
    ("[INPUT]\na\n[ENV_TRANS]\na &\n", (4, 4), "expected a formula"),
    ("[INPUT]\na\n[ENV_TRANS]\na & b\n", (4, 5), 'undeclared variable "b"'),
    ("[INPUT]\na\n[ENV_TRANS]\n<> a\n", (4, 1), "outside GR(1)"),
    ("[OUTPUT]\nx:0...3\n[SYS_INIT]\nx' = 1\n", (4, 1), "next value"),
])
def test_structuredslugs_errors_are_located(text: str, where: tuple[int, int], msg: str) -> None:
    with pytest.raises(SpecError) as exc:
        parse_structuredslugs(text, "bad.structuredslugs")
    e = exc.value
    assert msg in e.message, e.one_line()
    assert e.loc is not None and (e.loc.line, e.loc.col) == where, e.one_line()


def test_slugsin_buffers_and_memory_references() -> None:
    text = "[INPUT]\na\nb\n[SYS_TRANS]\n$ 3 & a b | ? 0 ! a ^ ? 1 b\n"
    c = parse_slugsin(text).contracts[0]
    (cl,) = c.guarantees.safety
    vars_ = {v.name: v for v in c.variables}
    grid = np.indices((2, 2))
    got = compile_formula(cl.formula, vars_)({"a": grid[0], "b": grid[1]})
    a, b = grid.astype(bool)
    assert np.array_equal(got, ((a & b) | ~a) ^ b)


@pytest.mark.parametrize("line,msg", [
    ("& a", "lacks an operand"),
    ("a b", "extra"),
    ("? 0", "outside a $ buffer"),
    ("$ 1 ? 0", "not defined yet"),
    ("| a c", 'undeclared variable "c"'),
])
def test_slugsin_errors(line: str, msg: str) -> None:
    with pytest.raises(SpecError, match=re.escape(msg)) as exc:
        parse_slugsin(f"[INPUT]\na\nb\n[ENV_TRANS]\n{line}\n", "bad.slugsin")
    assert exc.value.loc is not None and exc.value.loc.line == 5


def test_slugsin_bits_read_as_booleans() -> None:
    text = "[OUTPUT]\nx@0.0.2\nx@1\n[SYS_INIT]\n| ! x@0.0.2 ! x@1\n"
    c = parse_slugsin(text).contracts[0]
    assert [v.name for v in c.outputs] == ["x_bit0", "x_bit1"]


def test_slugsin_writer_uses_slugs_bit_names_and_range_constraints() -> None:
    text = "[OUTPUT]\nx:2...4\n[SYS_TRANS]\nx' = x + 1 | x = 4\n"
    c = parse_structuredslugs(text).contracts[0]
    out = write_slugsin(c)
    assert "x@0.2.4" in out and "x@1" in out
    back = parse_slugsin(out).contracts[0]
    # one range constraint in SYS_INIT and one in SYS_TRANS, plus the clause
    assert len(back.guarantees.init) == 1 and len(back.guarantees.safety) == 2


def test_writer_refuses_names_slugs_cannot_read() -> None:
    c = parse_structuredslugs("[INPUT]\nX1\n").contracts[0]
    assert write_structuredslugs(c)
    from mcsynth.logic.domains import Variable
    from mcsynth.logic.typecheck import build_contract
    bad = build_contract("C", [Variable("next", BOOL, "sys")], [])
    with pytest.raises(SpecError, match="not a valid slugs name"):
        write_structuredslugs(bad)


_SEED = ("[INPUT]\nr\nx:0...3\n[OUTPUT]\ny:1...4\nz\n[ENV_TRANS]\n| ! r ! r'\nx' <= x + 1\n"
         "[SYS_TRANS]\n(y' = x + 1) | z'\n!(z & r) -> y' != 2\n[SYS_LIVENESS]\ny = 4\nz' & y > x\n")
_BITS = list("()[]<>-=!&|^'$?:.~+* \n0123xyzr") + ["...", "[SYS_INIT]", "TRUE", "X ", "->"]


@settings(max_examples=150, deadline=None, database=None)
@given(st.lists(st.tuples(st.integers(0, len(_SEED)), st.sampled_from(["del", "ins"]),
                          st.sampled_from(_BITS)), min_size=1, max_size=4),
       st.booleans())
def test_mutated_text_gives_a_spec_or_a_clean_error(edits: list[tuple[int, str, str]],
                                                    slugsin: bool) -> None:
    text = _SEED
    for pos, what, piece in edits:
        pos = min(pos, len(text))
        text = text[:pos] + text[pos + 1:] if what == "del" else text[:pos] + piece + text[pos:]
    try:
        (parse_slugsin if slugsin else parse_structuredslugs)(text, "fuzz")
    except SpecError as e:
        assert e.loc is None or e.loc.file == "fuzz"


# small files whose reading involves the primed-liveness encoding, arithmetic or
# bit-level names: the explicit engine must give the verdict slugs gives
_VERDICT_FILES = [
    ("slugs", "maximallyPermissiveTest.structuredslugs"),
    ("slugs", "firefighting.slugsin"),
    ("slugs", "water_reservoir.structuredslugs"),
    ("slugs", "unrealizable_waiter.txt"),
    ("slugs", "specification_debugging_examples_abstract_counterstrategy_example.structureslugs"),
    ("slugs", "specification_debugging_examples_multi_robot_scenario.structuredslugs"),
]


@pytest.mark.skipif(not ROWS, reason="peer corpus not present")
@pytest.mark.parametrize("folder,name", _VERDICT_FILES)
def test_read_specs_get_the_peer_verdict(folder: str, name: str) -> None:
    from mcsynth.synthesis.explicit import synthesize
    expected = {f: e for d, f, e in ROWS if d == folder}[name]
    spec = _read(CORPUS / folder / name).contracts[0].to_spec()
    res = synthesize(spec, strategy=False, counterstrategy=False, timeout=60)
    assert res.status.value == expected


@pytest.mark.skipif(not ROWS, reason="peer corpus not present")
@pytest.mark.parametrize("name", [
    "maximallyPermissiveTest.structuredslugs",
    "specification_debugging_examples_multi_robot_scenario.structuredslugs",
    "specification_debugging_examples_abstract_counterstrategy_example.structureslugs",
])
def test_bit_blasted_export_keeps_the_verdict(name: str) -> None:
    from mcsynth.synthesis.explicit import synthesize
    expected = {f: e for d, f, e in ROWS if d == "slugs"}[name]
    c = read_structuredslugs(CORPUS / "slugs" / name).contracts[0]
    bits = parse_slugsin(write_slugsin(c), "b.slugsin").contracts[0]
    assert all(v.domain == BOOL for v in bits.variables)
    res = synthesize(bits.to_spec(), strategy=False, counterstrategy=False, timeout=60)
    assert res.status.value == expected
