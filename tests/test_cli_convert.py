"""``mcsynth convert`` and ``mcsynth show`` through click's CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner, Result

from conftest import CORPUS
from mcsynth.cli.main import cli
from mcsynth.formats.load import load_module

NATIVE = """\
contract Door {
  input  door : bool;
  output pos  : 0..3;
  output cmd  : {stay, up};
  assume {
    init !door;
    always door -> !door';
    infinitely often !door;
  }
  guarantee {
    init pos = 0 && cmd = stay;
    always door -> pos' = pos;
    infinitely often pos = 3;
    infinitely often pos = 0;
  }
}
"""

TWO = NATIVE + "contract Other {\n  output y : bool;\n  guarantee { infinitely often y; }\n}\n"


def run(*args: str) -> Result:
    return CliRunner().invoke(cli, list(args))


@pytest.fixture
def door(tmp_path: Path) -> Path:
    p = tmp_path / "door.mcs"
    p.write_text(NATIVE)
    return p


@pytest.mark.parametrize("ext,fmt", [(".spc", "gr1c"), (".structuredslugs", "slugs")])
def test_convert_native_to_peer_and_back_gives_an_equal_spec(tmp_path: Path,
                                                              ext: str, fmt: str) -> None:
    door = tmp_path / "door.mcs"
    # gr1c has no `pos' = pos` (variable against variable): keep to what it can say
    door.write_text(NATIVE if fmt == "slugs" else NATIVE.replace("pos' = pos", "pos' = 2"))
    out = tmp_path / ("door" + ext)
    r = run("convert", str(door), str(out))
    assert r.exit_code == 0, r.output
    assert f"({fmt})" in r.output
    back = tmp_path / "back.mcs"
    r = run("convert", str(out), str(back))
    assert r.exit_code == 0, r.output
    assert load_module(back).contracts == load_module(door).contracts


def test_convert_with_to_and_stdout(door: Path) -> None:
    r = run("convert", str(door), "-", "--to", "spin")
    assert r.exit_code == 0
    assert "ltl Door {" in r.output
    r = run("convert", str(door), "-", "--to", "slugsin")
    assert r.exit_code == 0 and "pos@0.0.3" in r.output


def test_convert_json_report(door: Path, tmp_path: Path) -> None:
    out = tmp_path / "x.txt"
    r = run("convert", str(door), str(out), "--to", "gr1c", "--json")
    assert r.exit_code == 0
    rep = json.loads(r.output)
    assert rep["output_format"] == "gr1c" and rep["contracts"] == ["Door"]
    assert out.read_text().startswith("# gr1c specification")


def test_several_contracts_need_a_choice(tmp_path: Path) -> None:
    p = tmp_path / "two.mcs"
    p.write_text(TWO)
    out = tmp_path / "o.spc"
    r = run("convert", str(p), str(out))
    assert r.exit_code == 1
    assert "--contract" in r.output and "Traceback" not in r.output
    assert not out.exists()
    r = run("convert", str(p), str(out), "--contract", "Other")
    assert r.exit_code == 0 and "Other" in out.read_text()


def test_show_prints_variables_sizes_and_counts(door: Path) -> None:
    r = run("show", str(door))
    assert r.exit_code == 0
    text = r.output
    assert "contract Door" in text
    assert "pos" in text and "0..3" in text and "(4 values)" in text
    assert "guarantee init 1, always 1, infinitely often 2" in text
    assert "state space: 16 states" in text


def test_show_json(door: Path) -> None:
    r = run("show", str(door), "--json")
    assert r.exit_code == 0
    info = json.loads(r.output)
    (c,) = info["contracts"]
    assert c["name"] == "Door" and c["states"] == 2 * 4 * 2
    assert c["clauses"]["sys_justice"] == 2
    assert [v["size"] for v in c["variables"]] == [2, 4, 2]


@pytest.mark.skipif(not (CORPUS / "gr1c").is_dir(), reason="peer corpus not present")
def test_show_a_peer_file() -> None:
    r = run("show", str(CORPUS / "gr1c" / "gen_arbiter3.spc"), "--json")
    assert r.exit_code == 0
    (c,) = json.loads(r.output)["contracts"]
    assert c["inputs"] == 3 and c["outputs"] == 3 and c["states"] == 64


@pytest.mark.skipif(not (CORPUS / "gr1c").is_dir(), reason="peer corpus not present")
def test_bad_peer_file_gives_one_line_and_a_caret() -> None:
    p = CORPUS / "gr1c" / "tests_flawed_specs_invalidvarnames.spc"
    r = CliRunner().invoke(cli, ["show", str(p)])
    assert r.exit_code == 1
    lines = r.output.splitlines()
    assert lines[0].startswith(f"{p}:1:6: invalid variable name")
    assert lines[1] == "SYS: y[ [0,2];"
    assert lines[2] == "     ^"
    assert "Traceback" not in r.output


def test_bad_native_file_is_exit_1_with_caret(tmp_path: Path) -> None:
    p = tmp_path / "bad.mcs"
    p.write_text("contract C {\n  output y : bool;\n  guarantee { init z; }\n}\n")
    r = run("show", str(p))
    assert r.exit_code == 1
    first = r.output.splitlines()[0]
    assert first.startswith(f"{p}:3:") and "z" in first
    assert "^" in r.output and "Traceback" not in r.output


@pytest.mark.parametrize("args,code", [
    (["convert", "a.mcs"], 2),                      # missing OUT
    (["convert", "a.mcs", "b.spc", "--to", "x"], 2),  # bad choice
    (["show"], 2),
])
def test_usage_errors_exit_2(args: list[str], code: int) -> None:
    assert run(*args).exit_code == code


def test_missing_file_and_unknown_extension_exit_1(tmp_path: Path, door: Path) -> None:
    r = run("show", str(tmp_path / "nope.spc"))
    assert r.exit_code == 1 and "no such file" in r.output
    r = run("convert", str(door), str(tmp_path / "out.xyz"))
    assert r.exit_code == 1 and "extension" in r.output
    r = run("convert", str(door), "-")
    assert r.exit_code == 2


def test_failed_conversion_leaves_no_file(tmp_path: Path) -> None:
    p = tmp_path / "u.mcs"
    p.write_text("contract C {\n  output _y : bool;\n  guarantee { init _y; }\n}\n")
    if run("show", str(p)).exit_code != 0:
        pytest.skip("the native language does not accept this name")
    out = tmp_path / "u.spc"
    r = run("convert", str(p), str(out))
    assert r.exit_code == 1 and "not a valid gr1c name" in r.output
    assert list(tmp_path.iterdir()) == [p]


def test_strategy_json_converts_to_dot(tmp_path: Path) -> None:
    from mcsynth.synthesis.explicit import synthesize
    from mcsynth.formats.gr1c import parse_gr1c
    from mcsynth.formats.strategy_json import write_strategy
    spec = parse_gr1c("ENV: x;\nSYS: y;\nSYSTRANS: [](y' <-> x');\n").contracts[0].to_spec()
    m = synthesize(spec).strategy
    assert m is not None
    j = tmp_path / "s.json"
    write_strategy(m, j)
    r = run("convert", str(j), str(tmp_path / "s.dot"))
    assert r.exit_code == 0, r.output
    assert (tmp_path / "s.dot").read_text().count("[label=") == m.n_nodes
    j.write_text('{"version": 1}')
    r = run("convert", str(j), str(tmp_path / "t.dot"))
    assert r.exit_code == 1 and "malformed strategy" in r.output
    assert not (tmp_path / "t.dot").exists()
