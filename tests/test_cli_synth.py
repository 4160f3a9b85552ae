"""``mcsynth synth``, ``verify`` and ``explain`` through the click CLI.

Exit codes (DESIGN.md): 0 realizable / holds, 1 bad input (one line, no
traceback), 3 unrealizable / fails, 4 timeout.  Outputs go to ``tmp_path``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from conftest import ENCODINGS
from mcsynth.cli.main import cli

# a shuttle behind a door (realizable), shared with the engine tests
DOOR = (ENCODINGS / "specs" / "door_shuttle.mcs").read_text(encoding="utf-8")

BAD = """\
contract Bad {
  input a : bool;
  output b : bool;
  assume { infinitely often a; }
  guarantee {
    always a' -> !b';
    always b -> b';
    infinitely often b;
    infinitely often !b;
  }
}
"""


@pytest.fixture
def door(tmp_path: Path) -> Path:
    p = tmp_path / "door.mcs"
    p.write_text(DOOR)
    return p


@pytest.fixture
def bad(tmp_path: Path) -> Path:
    p = tmp_path / "bad.mcs"
    p.write_text(BAD)
    return p


def test_synth_writes_verified_strategy(door: Path, tmp_path: Path) -> None:
    out, dot = tmp_path / "door.json", tmp_path / "door.dot"
    r = CliRunner().invoke(cli, ["synth", str(door), "-o", str(out), "--dot", str(dot)])
    assert r.exit_code == 0, r.output
    assert "realizable" in r.output
    data = json.loads(out.read_text())
    assert data["version"] == 1 and data["nodes"]
    assert dot.read_text().startswith("digraph")
    v = CliRunner().invoke(cli, ["verify", str(door), str(out)])
    assert v.exit_code == 0, v.output
    assert "holds" in v.output


def test_verify_rejects_a_strategy_for_another_spec(door: Path, tmp_path: Path) -> None:
    out = tmp_path / "door.json"
    assert CliRunner().invoke(cli, ["synth", str(door), "-o", str(out)]).exit_code == 0
    stricter = tmp_path / "stricter.mcs"
    stricter.write_text(DOOR.replace("init pos = 0;", "init pos = 0;\n    always pos != 2;"))
    v = CliRunner().invoke(cli, ["verify", str(stricter), str(out)])
    assert v.exit_code == 3, v.output
    assert "fails" in v.output


def test_synth_json_and_init_option(door: Path) -> None:
    r = CliRunner().invoke(cli, ["synth", str(door), "--json", "--init", "all_init"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["status"] == "realizable"
    assert data["stats"]["init"] == "ALL_INIT"
    assert data["stats"]["strategy_states"] >= 1


def test_unrealizable_exit_3_and_explain(bad: Path) -> None:
    r = CliRunner().invoke(cli, ["synth", str(bad)])
    assert r.exit_code == 3, r.output
    assert "unrealizable" in r.output
    e = CliRunner().invoke(cli, ["explain", str(bad)])
    assert e.exit_code == 3, e.output
    assert f"{bad}:7:" in e.output and f"{bad}:8:" in e.output and f"{bad}:9:" in e.output
    assert "step" in e.output and "loops back" in e.output
    j = CliRunner().invoke(cli, ["explain", str(bad), "--json"])
    data = json.loads(j.output)
    assert data["realizable"] is False and len(data["core"]) == 3


def test_explain_realizable(door: Path) -> None:
    e = CliRunner().invoke(cli, ["explain", str(door)])
    assert e.exit_code == 0 and e.output.startswith("realizable")
    assert "ALL_ENV_EXIST_SYS_INIT" in e.output


def test_unknown_engine_is_a_clean_error(door: Path) -> None:
    r = CliRunner().invoke(cli, ["synth", str(door), "--engine", "nosuch"])
    # a click.Choice: a usage error listing the engines (exit 2, as every other choice)
    assert r.exit_code == 2
    assert "'nosuch' is not one of" in r.output and "'explicit'" in r.output
    assert "Traceback" not in r.output


def test_missing_file_and_bad_spec(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["synth", str(tmp_path / "none.mcs")])
    assert r.exit_code == 1 and "Traceback" not in r.output
    broken = tmp_path / "broken.mcs"
    broken.write_text("contract X { input a : bool; guarantee { always b; } }\n")
    r = CliRunner().invoke(cli, ["synth", str(broken)])
    assert r.exit_code == 1 and "broken.mcs:1:" in r.output


def test_timeout_exit_4(tmp_path: Path) -> None:
    from mcsynth.bench.engine_bench import robot_spec
    from mcsynth.formats.load import save_module
    p = tmp_path / "robot.mcs"
    save_module(robot_spec(12), p)
    r = CliRunner().invoke(cli, ["synth", str(p), "--timeout", "0"])
    assert r.exit_code == 4, r.output
    assert "unknown" in r.output


def _rejected() -> list[str]:
    from tests.conftest import CORPUS
    manifest = CORPUS / "gr1c" / "VERDICTS.tsv"
    if not manifest.is_file():
        return []
    rows = [ln.split("\t") for ln in manifest.read_text().splitlines()[1:] if ln.strip()]
    return [r[0] for r in rows if len(r) > 3 and r[3] in ("reject", "reachability-game")]


@pytest.mark.parametrize("name", _rejected())
def test_synth_rejects_what_gr1c_rejects(name: str) -> None:
    from tests.conftest import CORPUS
    r = CliRunner().invoke(cli, ["synth", str(CORPUS / "gr1c" / name)])
    assert r.exit_code == 1, r.output
    assert f"{name}:" in r.output and "Traceback" not in r.output
