"""The gr1c reader's fast path against its careful path.

``parse_gr1c`` first tries :func:`mcsynth.formats.gr1c_fast_reader.fast_parse`; at any
doubt the careful :class:`_Parser` reads the text.  Whatever path a text
takes, the result must be the careful path's: an equal module with equal
locations on the contract, every variable, every clause and every formula
node (downstream errors point at node locations), or the same error with
the same message and location.  Checked on the whole gr1c corpus, on the
gr1c files mcsynth writes (scenario contracts, golden specs), and on random
valid and broken gr1c text.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterator

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CORPUS, ENCODINGS
from mcsynth.errors import Loc, SpecError
from mcsynth.formats.gr1c import parse_gr1c
from mcsynth.formats.gr1c_fast_reader import Decline, fast_parse
from mcsynth.formats.gr1c_reader import Reader
from mcsynth.formats.gr1c_writer import write_gr1c
from mcsynth.logic.ast import walk
from mcsynth.logic.spec import Module

GR1C_FILES = sorted((CORPUS / "gr1c").glob("*.spc"))


def _loc(loc: Loc | None) -> tuple[Any, ...] | None:
    return None if loc is None else (loc.file, loc.line, loc.col, loc.source_line)


def signature(m: Module) -> list[tuple[Any, ...]]:
    """Everything a module says, locations (with source lines) included, in order."""
    out: list[tuple[Any, ...]] = [("module", m.filename, len(m.contracts), m.checks)]
    for c in m.contracts:
        out.append(("contract", c.name, _loc(c.loc)))
        out += [("var", v, v.owner, v.domain, _loc(v.loc)) for v in c.inputs + c.outputs]
        for side in (c.assumptions, c.guarantees):
            for sec in (side.init, side.safety, side.justice):
                out.append(("section", len(sec)))
                for cl in sec:
                    out.append(("clause", cl.formula, cl.name, _loc(cl.loc)))
                    out += [(type(n).__name__, getattr(n, "op", None), _loc(n.loc))
                            for n in walk(cl.formula)]
    return out


def outcome(parse: Any, text: str, filename: str) -> tuple[Any, ...]:
    try:
        m = parse(text, filename)
    except SpecError as e:
        return ("error", e.message, _loc(e.loc))
    assert m == m  # noqa: PLR0124 - equality must be defined
    return ("ok", signature(m), m)


def careful(text: str, filename: str) -> Module:
    return Reader(text, filename).parse()


def assert_same(text: str, filename: str = "spec.spc") -> tuple[Any, ...]:
    """Both paths give the same outcome; return it."""
    want = outcome(careful, text, filename)
    got = outcome(parse_gr1c, text, filename)
    assert got[:2] == want[:2]
    if want[0] == "ok":
        assert got[2] == want[2]
    return want


def takes(text: str, filename: str = "spec.spc") -> bool:
    try:
        fast_parse(text, filename)
    except Decline:
        return False
    return True


# ---------------------------------------------------------------- files

@pytest.mark.skipif(not GR1C_FILES, reason="peer corpus not present")
@pytest.mark.parametrize("path", GR1C_FILES, ids=lambda p: p.name)
def test_corpus_file_reads_the_same_on_both_paths(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    got = assert_same(text, str(path))
    # every file the careful path accepts is the fast path's, not a fallback
    assert takes(text, str(path)) == (got[0] == "ok")


def test_corpus_grid_worlds_are_read_by_the_fast_path() -> None:
    worlds = [p for p in GR1C_FILES if "gridworld" in p.name and "dreach" not in p.name]
    if not worlds:
        pytest.skip("peer corpus not present")
    assert len(worlds) >= 8
    assert all(takes(p.read_text(), str(p)) for p in worlds)


def _written_contracts() -> Iterator[tuple[str, str]]:
    from mcsynth.logic.parser import parse_file
    for p in sorted((ENCODINGS / "specs").glob("*.mcs")):
        for c in parse_file(p).contracts:
            yield f"{p.stem}.{c.name}", write_gr1c(c)
    from mcsynth.robots.scenario import load_scenario
    from mcsynth.robots.system import contract_files
    for name in ("paper_fig2.toml", "table1_9_2_2.toml"):
        sc = load_scenario(ENCODINGS / "scenarios" / name)
        files = contract_files(sc, robust=True, formats=("gr1c",))
        for fname, text in sorted(files.items()):
            if fname.endswith(".spc"):
                yield f"{name}.{fname}", text


WRITTEN = list(_written_contracts())


@pytest.mark.parametrize("label,text", WRITTEN, ids=[w[0] for w in WRITTEN])
def test_written_gr1c_reads_the_same_on_both_paths(label: str, text: str) -> None:
    got = assert_same(text, f"{label}.spc")
    assert got[0] == "ok"
    assert takes(text, f"{label}.spc")


def test_fast_path_declines_what_it_does_not_handle() -> None:
    base = "ENV: x;\nSYS: y [0,2];\nSYSINIT: y = 0;\nSYSTRANS: [](x -> y' = 1);\n"
    assert takes(base)
    deep = "(" * 80 + "x" + ")" * 80
    later = "SYSTRANS: [](x -> y' = 1);\nENV: x;\nSYS: y [0,2];\n"
    cases = [
        base.replace("SYSINIT: y = 0;", "SYSINIT: " + deep + ";"),   # nesting: careful path
        later,                                                       # use before declaration
        base + "#@mcsynth var y frob\n",                             # malformed pragma
        base.replace("y = 0", "y = 0.5"),
        base.replace(";\nSYSTRANS", "\nSYSTRANS"),
        base + "ENVGOAL: []<>(x) & [] <>(x);\n",
        base + " SYSGOAL: []<>y = 1;\n",
        base.replace("x;", "x\f;"),
        "",
    ]
    for text in cases:
        assert not takes(text)
        assert_same(text)
    # the careful path reads what the fast one declined
    assert assert_same(later)[0] == "ok"
    assert assert_same(base.replace("SYSINIT: y = 0;", "SYSINIT: " + deep + ";"))[0] == "ok"


def test_pragmas_and_line_endings_agree() -> None:
    text = ("#@mcsynth contract Door\r\n#@mcsynth var m enum up down stay\r\n"
            "#@mcsynth var k int -2 3\r\n# plain comment: ENV: & | ->\r\n"
            "ENV: a\tb;\r\nSYS: m [0,2] k [0,5];\r\n"
            "ENVINIT: a & !b;\r\nSYSINIT: m = 0 & (k = 2 | k < 1);\r\n"
            "SYSTRANS: [](a -> m' != 2) & [](k' >= 4 <-> b' -> a)\r\n  & [](k = 9);\r\n"
            "SYSGOAL: []<>(m = 1) & []<>k > 3;  # trailing\r\n")
    got = assert_same(text, "door.spc")
    assert got[0] == "ok" and got[2].contracts[0].name == "Door"
    assert takes(text, "door.spc")
    bad = text.replace("k [0,5]", "k [0,4]")      # the pragma's range has 6 values
    assert assert_same(bad, "door.spc")[0] == "error"


# ---------------------------------------------------------------- random text

_NAMES = ["x", "y", "Y_0_1", "a.b", "z9", "ENV", "True"]


@st.composite
def specs(draw: st.DrawFn) -> str:
    """gr1c text: declarations first, then sections in any order, random layout."""
    names = draw(st.lists(st.sampled_from(_NAMES[:-1]), min_size=1, max_size=5, unique=True))
    ranges = {n: draw(st.one_of(st.none(), st.integers(0, 4))) for n in names}
    owners = {n: draw(st.sampled_from(["ENV", "SYS"])) for n in names}

    def ws() -> str:
        return draw(st.sampled_from(["", " ", "  ", "\n", "\t", " \r\n  ", "\n# c\n"]))

    def sep() -> str:
        return draw(st.sampled_from([" ", "\n", "\t ", " # note & | ( \n"]))

    def atom() -> str:
        n = draw(st.sampled_from(names + ["True", "False"]))
        if n in ("True", "False"):
            return n
        primed = "'" if draw(st.booleans()) else ""
        if draw(st.booleans()) or ranges[n] is not None:
            op = draw(st.sampled_from(["=", "!=", "<", "<=", ">", ">="]))
            return f"{n}{primed}{ws()}{op}{ws()}{draw(st.integers(0, 6))}"
        return n + primed

    def formula(depth: int) -> str:
        if depth <= 0 or draw(st.integers(0, 3)) == 0:
            return atom()
        pick = draw(st.integers(0, 4))
        if pick == 0:
            return "!" + ws() + formula(depth - 1)
        if pick == 1:
            return "(" + ws() + formula(depth - 1) + ws() + ")"
        op = draw(st.sampled_from(["&", "|", "&", "->", "<->", "|"]))
        return formula(depth - 1) + ws() + op + ws() + formula(depth - 1)

    out: list[str] = []
    for pragma in draw(st.lists(st.sampled_from(
            ["contract Foo", "var x enum p q", "var y int -1 2", "var x int 3 4"]), max_size=2)):
        out.append(f"#@mcsynth {pragma}\n")
    for owner in ("ENV", "SYS"):
        if draw(st.booleans()) or owner == "SYS":
            decl = [n + (f"{ws()}[{ws()}0{ws()},{ws()}{ranges[n]}{ws()}]"
                         if ranges[n] is not None else "")
                    for n in names if owners[n] == owner]
            out.append(f"{owner}:{sep()}" + sep().join(decl) + f"{ws()};\n")
        else:
            for n in names:
                owners[n] = "SYS" if owners[n] == "ENV" else owners[n]
    sections = draw(st.permutations(["ENVINIT", "ENVTRANS", "ENVGOAL",
                                     "SYSINIT", "SYSTRANS", "SYSGOAL"]))
    for sec in sections[:draw(st.integers(0, 6))]:
        k = draw(st.integers(0, 3))
        if sec.endswith("INIT"):
            body = formula(3) if k else ""
        else:
            wrap = "[]" if sec.endswith("TRANS") else "[]<>"
            body = (ws() + "&" + ws()).join(wrap + ws() + formula(3) for _ in range(k))
        out.append(f"{sec}:{ws()}{body}{ws()};{ws()}\n")
    return "".join(out)


_JUNK = list("()&|!=';,<>[]:#.-_@ \t\r\n\f0123456789xyzé") + [
    "ENV:", "\nSYS:", "[]", "[]<>", "<>", "->", "<->", "True", "'", "x [0,2]", "\nENVINIT:"]


@st.composite
def broken(draw: st.DrawFn) -> str:
    text = draw(specs())
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(text)))
        j = draw(st.integers(i, min(len(text), i + 4)))
        text = text[:i] + draw(st.sampled_from(_JUNK + [""])) + text[j:]
    return text


_SETTINGS = settings(max_examples=300, deadline=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@_SETTINGS
@given(specs())
def test_random_specs_read_the_same_on_both_paths(text: str) -> None:
    got = assert_same(text)
    if got[0] == "ok":
        # declared before use and shallow: nothing for the fast path to doubt
        assert takes(text)


@_SETTINGS
@given(broken())
def test_random_broken_text_fails_the_same_on_both_paths(text: str) -> None:
    assert_same(text)


def test_bench_gr1c_times_both_paths_on_a_file(tmp_path: Path) -> None:
    from mcsynth.bench.parse import bench_gr1c
    p = tmp_path / "door.spc"
    p.write_text("ENV: a;\nSYS: b [0,3];\nSYSINIT: b = 0;\nSYSTRANS: [](a -> b' != 3);\n"
                 "SYSGOAL: []<>(b = 2);\n")
    bad = tmp_path / "bad.spc"
    bad.write_text("SYS: b;\nSYSTRANS: [](b -> );\n")
    rows = bench_gr1c([p, bad], repeat=1)
    assert [r["file"] for r in rows] == ["door.spc"]    # a file that does not parse is skipped
    assert rows[0]["fast_path"] and rows[0]["careful_ms"] > 0 and rows[0]["fast_ms"] > 0
