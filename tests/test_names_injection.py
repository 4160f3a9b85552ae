"""Names are data, never code or syntax; the readers take long chains in linear time.

Hostile names (newlines, ``*/``, ``//``, quotes, backslashes, ``<``/``&``,
``$(...)``, unicode, line separators, escape sequences, 5,000 characters)
go through every writer: the scenario's contract files (then the set of
contracts and checks, and ``mcsynth check``'s verdict lines, must be the
benign name's), the flow's ``validation.md``, and the generated ROS
package (Python compiles, XML and launch files parse, no name outside a
C++ string literal).  The catkin build of hostile names is test_ros.py's.
The scenario loader refuses what it cannot keep apart or store: control
characters in the name, long identifiers, names equal ignoring case and
underscores.  The parsers build an n-term ``&&`` chain with O(n) operand
copies (counted, not timed), and a too-deep formula is a located error.
"""

from __future__ import annotations

import dataclasses
import io
import json
import re
import subprocess
import sys
import tokenize
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcsynth.errors import ScenarioError, SpecError
from mcsynth.formats.gr1c import parse_gr1c
from mcsynth.formats.slugs import parse_structuredslugs
from mcsynth.logic import parser as mcs_parser
from mcsynth.logic.lalr import lalr_parser
from mcsynth.logic.ast import Op
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import ContractOp, Module
from mcsynth.robots.scenario import MAX_IDENT, parse_scenario
from mcsynth.robots.system import contract_files
from mcsynth.text import file_slug, markdown_text, one_line

ROW_TOML = '''
name = "row"
map = """
A 1 . 2 B
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
t1 = "1"
t2 = { at = "2", after = ["t1"] }
'''

INJECTED = "x\ncontract Pwn { input a : bool; guarantee { g: always a; } }\ncheck Pwn <= Pwn;\n// "
HOSTILE = (
    INJECTED,
    "*/ contract Q { } /* // check consistent C_S;",
    "\"quoted\" 'single' \\back\\slash\\",
    "<script>alert(1)</script> & &amp; <!-- --> ]]>",
    "$(touch /tmp/pwned) `id` ${HOME}",
    "# heading\r\n## second\u2028third\u2029\x85\x1b[31mred\x00",
    "ä☃ 漢字 \u202e mirrored",
    "[link](javascript:alert(1)) | cell | *em* _u_",
    "x" * 5000,
)
# what a TOML file may carry in ``name`` (one line, no control characters)
TOML_HOSTILE = ("*/ // # [x](javascript:alert(1)) | <b>&amp; \"q\" \\ $(touch pwned) `id` "
                "☃ --> ]]> ${HOME}")


def _mcsynth(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mcsynth", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd)


def _code_lines(text: str) -> list[str]:
    """The lines of spec text that are not comments (what a reader sees)."""
    return [ln for ln in text.split("\n") if not ln.lstrip().startswith(("#", "//"))]


def _shape(m: Module) -> tuple[Any, ...]:
    return (tuple(c.name for c in m.contracts), m.contracts, m.checks)


@pytest.fixture(scope="module")
def row() -> Any:
    return parse_scenario(ROW_TOML, "row.toml")


# ------------------------------------------------------------------ contract files

@pytest.mark.parametrize("name", HOSTILE, ids=range(len(HOSTILE)))
def test_contract_files_carry_hostile_names_as_comments(row: Any, name: str) -> None:
    benign = contract_files(row)
    evil = contract_files(dataclasses.replace(row, name=name, path=name + ".toml"))
    assert evil.keys() == benign.keys()
    for fname, text in evil.items():
        # the name and path add no line and change no line that a reader reads
        assert len(text.split("\n")) == len(benign[fname].split("\n")), fname
        assert _code_lines(text) == _code_lines(benign[fname]), fname
        assert not re.search(r"[\x00-\x09\x0b-\x1f\x7f-\x9f\u2028\u2029]", text), fname
        if fname.endswith(".mcs"):
            assert _shape(parse_text(text, fname)) == _shape(parse_text(benign[fname], fname))
        elif fname.endswith(".spc"):
            assert parse_gr1c(text, fname).contracts == parse_gr1c(benign[fname], fname).contracts
        else:
            assert (parse_structuredslugs(text, fname).contracts
                    == parse_structuredslugs(benign[fname], fname).contracts)
    assert "Pwn" not in {c.name for c in parse_text(evil["system.mcs"]).contracts}


def _verdicts(d: Path) -> list[str]:
    r = _mcsynth("check", str(d / "system.mcs"), cwd=d)
    assert r.returncode == 0, r.stderr
    return sorted(ln.split(":")[0] for ln in r.stdout.splitlines() if ln.strip())


def test_mcsynth_check_runs_no_injected_check(row: Any, tmp_path: Path) -> None:
    for label, sc in (("benign", row),
                      ("evil", dataclasses.replace(row, name=INJECTED, path=INJECTED))):
        d = tmp_path / label
        d.mkdir()
        for fname, text in contract_files(sc).items():
            (d / fname).write_text(text, encoding="utf-8")
    got, want = _verdicts(tmp_path / "evil"), _verdicts(tmp_path / "benign")
    assert got == want and want and not any("Pwn" in v for v in got)


def test_a_toml_name_with_a_newline_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "inj.toml"
    f.write_text(ROW_TOML.replace('name = "row"', 'name = "x\\ncontract Pwn { }"'))
    r = _mcsynth("scenario", "contracts", str(f), "-o", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert re.match(r".*inj\.toml:\d+:\d+: name must be one line", r.stderr.splitlines()[0])
    assert not (tmp_path / "out").exists()


def test_a_file_name_with_a_newline_makes_a_one_line_default_name(tmp_path: Path) -> None:
    from mcsynth.robots.scenario import load_scenario
    f = tmp_path / "evil\ncontract Pwn { }.toml"
    f.write_text(ROW_TOML.replace('name = "row"\n', ""))
    s = load_scenario(f)
    assert s.name == "evil\\ncontract Pwn { }"
    files = contract_files(s)
    assert "Pwn" not in {c.name for c in parse_text(files["system.mcs"]).contracts}


# ------------------------------------------------------------------ the loader's limits

def test_a_5000_character_robot_name_is_refused_before_any_file(tmp_path: Path) -> None:
    f = tmp_path / "long.toml"
    f.write_text(ROW_TOML.replace('r1 = "A"', "r" + "x" * 4999 + ' = "A"'))
    r = _mcsynth("scenario", "contracts", str(f), "-o", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    first = r.stderr.splitlines()[0]
    assert "long.toml:7:1: robot name" in first and f"at most {MAX_IDENT}" in first
    assert len(first) < 300
    assert not (tmp_path / "out").exists()


def test_identifiers_up_to_the_limit_are_accepted() -> None:
    ok = "t" * MAX_IDENT
    text = ROW_TOML.replace('t1 = "1"', f'{ok} = "1"').replace('["t1"]', f'["{ok}"]')
    assert parse_scenario(text).target_names == (ok, "t2")
    with pytest.raises(ScenarioError, match=f"is {MAX_IDENT + 1} characters long"):
        parse_scenario(text.replace(ok, ok + "t"))


@pytest.mark.parametrize("a, b, section", [
    ("robot_1", "robot1", "robots"), ("R1", "r1", "robots"), ("_r1", "r1", "robots"),
    ("T_1", "T__1", "targets"), ("t_2", "T2_", "targets"),
])
def test_names_that_collide_after_sanitizing_are_refused(a: str, b: str, section: str) -> None:
    if section == "robots":
        text = ROW_TOML.replace('r1 = "A"', f'{a} = "A"').replace('r2 = "B"', f'{b} = "B"')
    else:
        text = (ROW_TOML.replace('t1 = "1"', f'{a} = "1"')
                .replace('t2 = { at = "2", after = ["t1"] }', f'{b} = "2"'))
    with pytest.raises(ScenarioError) as e:
        parse_scenario(text, "c.toml")
    msg = str(e.value).splitlines()[0]
    assert f'"{a}" and "{b}"' in msg and "case or underscores" in msg
    line = text.split("\n").index(next(ln for ln in text.split("\n") if ln.startswith(b)))
    assert msg.startswith(f"c.toml:{line + 1}:1:")


# ------------------------------------------------------------------ the flow and codegen

@pytest.fixture(scope="module")
def flow_result(row: Any) -> Any:
    from mcsynth.flow.pipeline import run_flow
    res = run_flow(row)
    assert res.validation is not None and res.validation.passed
    return res


@pytest.mark.parametrize("name", HOSTILE, ids=range(len(HOSTILE)))
def test_validation_md_shows_a_hostile_name_as_text(flow_result: Any, name: str) -> None:
    from mcsynth.flow.report import validation_markdown
    benign = validation_markdown(flow_result).split("\n")
    evil_res = dataclasses.replace(flow_result,
                                   scenario=dataclasses.replace(flow_result.scenario, name=name))
    evil = validation_markdown(evil_res).split("\n")
    # one heading, every other line unchanged: the name starts no heading, row or tag
    assert len(evil) == len(benign) and evil[1:] == benign[1:]
    head = evil[0]
    assert head.startswith("# Validation of ") and "<" not in head
    assert not re.search(r"(?<!\\)[\[\]()|*`_#]", head[len("# Validation of "):])
    shown = re.sub(r"\\(.)", r"\1", head[len("# Validation of "):])
    shown = shown.replace("&lt;", "<").replace("&amp;", "&")
    assert shown == one_line(name)


def _code(path: str, text: str) -> Any:
    """What a build reads of a generated file: no comments, no string contents.

    Parsing it is part of the test (Python compiles, XML parses); a name can
    then only differ from the benign package inside comments and literals.
    """
    if path.endswith((".cpp", ".h")):
        code = re.sub(r'"(?:[^"\\\n]|\\[0-7]{3})*"', '""', text)
        assert "\\" not in code.replace("'\\0'", ""), path   # no escape outside a literal
        return re.sub(r"//[^\n]*", "", code)
    if path.endswith(".py") or "/scripts/" in path:
        compile(text, path, "exec")
        toks = tokenize.generate_tokens(io.StringIO(text).readline)
        return [(t.type, t.string) for t in toks
                if t.type not in (tokenize.COMMENT, tokenize.STRING, tokenize.NL)]
    if path.endswith((".launch", ".xml")):
        return ET.tostring(ET.fromstring(text))   # the parser drops comments
    if path.endswith(".json"):
        data = json.loads(text)   # data, escaped by the json module
        return {k: v for k, v in data.items() if k != "scenario"}
    if path.endswith(".md"):
        # Markdown shows names as escaped text (markdown_text): no tag, no link, no line
        assert "<script" not in text and "<b>" not in text and "](javascript" not in text
        return len(text.split("\n"))
    if path.endswith(".txt") or path.endswith(".cmake"):
        return re.sub(r"#[^\n]*", "", text)
    return text


def test_generated_ros_package_keeps_hostile_names_out_of_the_code(flow_result: Any) -> None:
    from mcsynth.codegen.design import design_from_scenario
    from mcsynth.codegen.ros import generate_files
    alloc = {r: tuple(ts) for r, ts in flow_result.allocation.robots.items()}
    benign_design = design_from_scenario(flow_result.scenario, flow_result.machines, alloc)
    for lang in ("cpp", "python"):
        opts: dict[str, Any] = {"language": lang, "turtlebot": lang == "cpp"}
        benign = {k: _code(k, v) for k, v in generate_files(benign_design, **opts).items()}
        for name in HOSTILE:
            sc = dataclasses.replace(flow_result.scenario, name=name)
            files = generate_files(design_from_scenario(sc, flow_result.machines, alloc), **opts)
            assert {k: _code(k, v) for k, v in files.items()} == benign, name
            data = json.loads(files["mcsynth_control/config/mission.json"])
            assert data["scenario"] == name


def test_flow_and_codegen_cli_with_a_hostile_toml_name(tmp_path: Path) -> None:
    f = tmp_path / "evil.toml"
    desc = 'two lines\\n# not a heading\\n<script>x</script> \\"q\\"'
    f.write_text(ROW_TOML.replace('name = "row"', 'name = ' + json.dumps(TOML_HOSTILE)
                                  + f'\ndescription = "{desc}"'), encoding="utf-8")
    design = tmp_path / "design"
    r = _mcsynth("flow", str(f), "-o", str(design), "--no-ros", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads((design / "flow.json").read_text())["scenario"] == TOML_HOSTILE
    md = (design / "validation.md").read_text(encoding="utf-8").split("\n")
    assert [ln for ln in md if ln.startswith("#")] == [md[0]] + [
        ln for ln in md[1:] if ln.startswith("## ")]
    assert "<b>" not in md[0] and "](javascript" not in md[0]
    for p in (design / "contracts").glob("*.mcs"):
        names = {c.name for c in parse_text(p.read_text(encoding="utf-8"), str(p)).contracts}
        # the robust contracts (the default) are named C_Rrobust_<robot>
        assert names <= {"C_S", "C_E", "C_M", "C_R_r1", "C_R_r2", "C_Rrobust_r1",
                         "C_Rrobust_r2"}, p
    for p in (design / "strategies").glob("*.json"):
        json.loads(p.read_text())
    ws = tmp_path / "ws" / "src"
    r = _mcsynth("codegen", "ros", str(design), "-o", str(ws), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    files = {str(p.relative_to(ws)): p.read_text(encoding="utf-8")
             for p in ws.rglob("*") if p.is_file()}
    assert files
    for path, text in files.items():
        code = _code(path, text)
        if isinstance(code, str):
            for frag in ("*/ //", "<b>", "$(touch", "`id`", "](javascript"):
                assert frag not in code, (path, frag)
    r = _mcsynth("scenario", "show", str(f), cwd=tmp_path)
    assert r.returncode == 0 and "<script>" in r.stdout   # shown as text, on its own line
    assert "\x1b" not in r.stdout


# ------------------------------------------------------------------ text helpers

@settings(max_examples=300, deadline=None)
@given(st.text(max_size=60))
def test_one_line_is_one_line_and_markdown_text_is_literal(text: str) -> None:
    line = one_line(text, None)
    assert len(line.splitlines()) <= 1 and "\n" not in line
    md = markdown_text(text, None)
    assert "<" not in md and len(md.splitlines()) <= 1
    back = re.sub(r"\\(.)", r"\1", md).replace("&lt;", "<").replace("&amp;", "&")
    assert back == line


# ------------------------------------------------------------------ linear-time parsing

class _OperandCount:
    """Sum of the operand tuples' lengths of every Op (and ContractOp) built."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.total = 0
        op_init = Op.__init__
        cop_init = ContractOp.__init__

        def counted_op(node: Op, op: str, args: tuple[Any, ...], loc: Any = None) -> None:
            self.total += len(args)
            op_init(node, op, args, loc)

        def counted_cop(node: ContractOp, op: Any, args: tuple[Any, ...], loc: Any = None
                        ) -> None:
            self.total += len(args)
            cop_init(node, op, args, loc)
        monkeypatch.setattr(Op, "__init__", counted_op)
        monkeypatch.setattr(ContractOp, "__init__", counted_cop)


N = 20_000


@pytest.fixture
def counter(monkeypatch: pytest.MonkeyPatch) -> Iterator[_OperandCount]:
    yield _OperandCount(monkeypatch)


def _mcs(body: str) -> str:
    return "contract C {\n  input x : bool;\n  guarantee { g: always " + body + "; }\n}\n"


@pytest.mark.parametrize("op", ["&&", "||"])
def test_mcs_chain_with_an_undeclared_name_copies_operands_linearly(
        counter: _OperandCount, op: str) -> None:
    # the undeclared q sends the text through the LALR path, which reports it
    with pytest.raises(SpecError, match='undeclared variable "q"'):
        parse_text(_mcs(f" {op} ".join(["q"] * N)))
    assert counter.total <= 4 * N   # the quadratic build copied ~N^2/2 operands


def test_lalr_path_builds_one_flat_chain(counter: _OperandCount) -> None:
    text = _mcs(" && ".join(["x"] * N))
    lalr = mcs_parser._module(lalr_parser(), text, "c.mcs")
    f = lalr.contracts[0].guarantees.safety[0].formula
    assert isinstance(f, Op) and f.op == "&" and len(f.args) == N
    assert counter.total <= 4 * N
    assert lalr.contracts == parse_text(text).contracts


def test_contract_chain_in_a_check_copies_operands_linearly(counter: _OperandCount) -> None:
    text = ("contract C { input x : bool; }\ncheck " + " || ".join(["C"] * N)
            + " <= C;\ncontract contract\n")
    with pytest.raises(SpecError, match="expected a name"):
        parse_text(text)
    assert counter.total <= 4 * N


def test_gr1c_and_slugs_chains_copy_operands_linearly(counter: _OperandCount) -> None:
    chain = " & ".join(["q"] * N)
    spc = (f"ENV: x;\nSYS: y;\nENVINIT: x;\nENVTRANS: []({chain});\nENVGOAL: []<>x;\n"
           "SYSINIT: y;\nSYSTRANS: [](y);\nSYSGOAL: []<>y;\n")
    with pytest.raises(SpecError, match='undeclared variable "q"'):
        parse_gr1c(spc, "c.spc")
    assert counter.total <= 4 * N
    slugs = f"[INPUT]\nx\nq\n[OUTPUT]\ny\n[ENV_TRANS]\n{' | '.join(['x'] * N)}\n[SYS_TRANS]\ny\n"
    counter.total = 0
    m = parse_structuredslugs(slugs, "c.structuredslugs")
    assert counter.total <= 4 * N
    f = m.contracts[0].assumptions.safety[0].formula
    assert isinstance(f, Op) and f.op == "|" and len(f.args) == N


_DEEP = {
    "implies": " -> ".join(["x"] * 50_000),
    "iff": " <-> ".join(["x"] * 50_000),
    "not": "!" * 50_000 + "x",
    "parenthesized": "(x && " * 5_000 + "x" + ")" * 5_000,
}


@pytest.mark.parametrize("kind", list(_DEEP))
def test_too_deep_formulas_are_a_located_error(kind: str) -> None:
    body = _DEEP[kind]
    with pytest.raises(SpecError, match="nested too deeply") as e:
        parse_text(_mcs(body), "d.mcs")
    assert e.value.loc is not None and e.value.loc.line == 3
    gbody = body.replace("&&", "&")
    spc = (f"ENV: x;\nSYS: y;\nENVINIT: x;\nENVTRANS: []({gbody});\nENVGOAL: []<>x;\n"
           "SYSINIT: y;\nSYSTRANS: [](y);\nSYSGOAL: []<>y;\n")
    with pytest.raises(SpecError, match="nested too deeply"):
        parse_gr1c(spc, "d.spc")
    slugs = f"[INPUT]\nx\n[OUTPUT]\ny\n[ENV_TRANS]\n{gbody}\n[SYS_TRANS]\ny\n"
    with pytest.raises(SpecError, match="nested too deeply") as e:
        parse_structuredslugs(slugs, "d.structuredslugs")
    assert e.value.loc is not None and e.value.loc.line == 6


def test_show_of_a_deep_chain_is_one_clear_error(tmp_path: Path) -> None:
    f = tmp_path / "deep.mcs"
    f.write_text(_mcs(_DEEP["implies"]))
    r = _mcsynth("show", str(f), cwd=tmp_path, timeout=120)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert re.match(r".*deep\.mcs:3:\d+: formula nested too deeply \(50000 levels; at most 250\)",
                    r.stderr.splitlines()[0])


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=300))
def test_file_slug_is_one_safe_path_component(text: str) -> None:
    slug = file_slug(text)
    assert re.fullmatch(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}", slug)


def test_bench_files_stay_in_their_folder_whatever_the_name(tmp_path: Path) -> None:
    from mcsynth.bench.check_bench import bench_files
    f = tmp_path / "evil.toml"
    f.write_text(ROW_TOML.replace('name = "row"', 'name = "../../escaped ☃"'))
    out = tmp_path / "a" / "b"
    files = bench_files(f, out)
    assert all(p.parent == out and p.exists() for p in files.values())
    assert sorted(p.name for p in tmp_path.rglob("*.mcs")) == sorted(p.name for p in files.values())
