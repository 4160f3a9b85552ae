"""``mcsynth check``: output lines, explanations, JSON and exit codes."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from conftest import ENCODINGS
from mcsynth.cli.main import cli

SYSTEMS = ENCODINGS / "systems"


def run(*args: str) -> tuple[int, str]:
    r = CliRunner().invoke(cli, ["check", *args])
    return r.exit_code, r.output


def test_all_ok_exits_zero() -> None:
    code, out = run(str(SYSTEMS / "pipeline.mcs"))
    assert code == 0, out
    lines = out.strip().splitlines()
    assert lines and all(line.startswith("OK") for line in lines)


def test_failure_explained_with_table_clause_kind_and_blame() -> None:
    code, out = run(str(SYSTEMS / "pipeline_env_fails.mcs"))
    assert code == 3
    assert "FAILS  Sys <= Ctrl || Plant: correct environment of Plant" in out
    assert "pipeline_env_fails.mcs:29" in out            # the failing clause, file:line
    assert "kind:   liveness" in out
    assert "blame:  the assumptions of Plant" in out
    assert "step |" in out and "loop |" in out            # the step-aligned lasso


def test_json_matches_text(tmp_path: Path) -> None:
    code, out = run(str(SYSTEMS / "pipeline_impl_fails.mcs"), "--json")
    assert code == 3
    data = json.loads(out)
    assert data["verdict"] == "FAILS"
    impl = [o for o in data["obligations"] if o["id"] == "impl"][0]
    assert impl["verdict"] == "FAILS" and impl["kind"] == "safety"
    assert impl["clause"]["contract"] == "Sys" and impl["clause"]["line"] == 11
    assert sorted(impl["blame"]) == ["Ctrl", "Plant"]
    assert impl["trace"] and impl["loop"] is not None
    assert set(impl["variables"]) >= {"ack", "req"}


def test_bad_input_exits_one(tmp_path: Path) -> None:
    f = tmp_path / "bad.mcs"
    f.write_text("contract A { output y : bool; guarantee { always y' <-> z; } }\n")
    code, out = run(str(f))
    assert code == 1
    assert "bad.mcs:1:" in out and "undeclared" in out


def test_unknown_exit_code(tmp_path: Path) -> None:
    f = tmp_path / "sep.mcs"
    f.write_text("contract A { output y : bool; guarantee { infinitely often y; } }\n"
                 "contract B { input y : bool; output z : bool; guarantee { always z' <-> y; } }\n"
                 "check well_separated A || B;\n")
    code, out = run(str(f))
    assert code == 4, out
    assert out.startswith("UNKNOWN")
