"""Promises of the command line about its outputs and numbers (issue 17, item 8), by real
``python -m mcsynth`` processes: ``-o -`` is standard output or refused (never a file or
folder named ``-``), numeric options are range-checked, an error on a 2 MB line is a
short message, and ``codegen ros`` refuses a design that did not pass validation."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "encodings" / "specs" / "door.mcs"
SCEN = ROOT / "encodings" / "scenarios"


def mcsynth(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mcsynth", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300, env={**os.environ, "MCSYNTH_DEBUG": ""})


def no_dash(cwd: Path) -> None:
    assert not (cwd / "-").exists(), "a file or folder named - was written"


def test_synth_dash_writes_the_strategy_on_stdout(tmp_path: Path) -> None:
    r = mcsynth("synth", str(SPEC), "-o", "-", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)            # stdout is the strategy and nothing else
    assert data["version"] == 1 and data["nodes"]
    assert r.stderr.startswith("realizable")
    # the same strategy as the one written to a file
    assert mcsynth("synth", str(SPEC), "-o", "s.json", cwd=tmp_path).returncode == 0
    on_disk = json.loads((tmp_path / "s.json").read_text())
    assert on_disk["nodes"] == data["nodes"]
    r = mcsynth("synth", str(SPEC), "--dot", "-", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.lstrip().startswith("digraph"), r.stdout[:200]
    for extra in (["--dot", "-"], ["--json"]):
        r = mcsynth("synth", str(SPEC), "-o", "-", *extra, cwd=tmp_path)
        assert r.returncode == 2 and "standard output" in r.stderr
    no_dash(tmp_path)


def test_convert_dash_prints_the_spec(tmp_path: Path) -> None:
    r = mcsynth("convert", str(SPEC), "-", "--to", "gr1c", cwd=tmp_path)
    assert r.returncode == 0 and "SYS:" in r.stdout and "ENV:" in r.stdout, r.stderr
    r = mcsynth("convert", str(SPEC), "-", cwd=tmp_path)
    assert r.returncode == 2 and "--to" in r.stderr
    no_dash(tmp_path)


@pytest.mark.parametrize("args", [
    ["flow", str(SCEN / "flow_two_rooms.toml"), "-o", "-", "-q"],
    ["scenario", "contracts", str(SCEN / "flow_two_rooms.toml"), "-o", "-"],
    ["scenario", "show", str(SCEN / "flow_two_rooms.toml"), "--png", "-"],
    ["codegen", "ros", str(SCEN), "-o", "-"],
    ["bench", "smoke", "-o", "-"],
], ids=["flow", "scenario-contracts", "scenario-png", "codegen", "bench"])
def test_dash_refused_for_folders_and_images(tmp_path: Path, args: list[str]) -> None:
    r = mcsynth(*args, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert '"-" (standard output) cannot take' in r.stderr
    assert "Traceback" not in r.stderr
    no_dash(tmp_path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, option", [
    (["flow", str(SCEN / "flow_two_rooms.toml"), "-o", "d", "--smt-budget", "-3"], "--smt-budget"),
    (["flow", str(SCEN / "flow_two_rooms.toml"), "-o", "d", "--smt-budget", "nan"], "--smt-budget"),
    (["flow", str(SCEN / "flow_two_rooms.toml"), "-o", "d", "--max-allocations", "0"],
     "--max-allocations"),
    (["flow", str(SCEN / "flow_two_rooms.toml"), "-o", "d", "--workers", "-1"], "--workers"),
    (["synth", str(SPEC), "--timeout", "-1"], "--timeout"),
    (["synth", str(SPEC), "--timeout", "nan"], "--timeout"),
    (["explain", str(SPEC), "--timeout", "nan"], "--timeout"),
    (["check", str(SPEC), "--timeout", "nan"], "--timeout"),
    (["flow", str(SCEN / "flow_two_rooms.toml"), "-o", "d", "--timeout", "nan"], "--timeout"),
    (["scenario", "contracts", str(SCEN / "flow_two_rooms.toml"), "-o", "d",
      "--steps-bound", "-2"], "--steps-bound"),
    (["bench", "smoke", "-o", "d", "--seed", "-1"], "--seed"),
    (["bench", "smoke", "-o", "d", "--timeout", "nan"], "--timeout"),
    (["bench", "codegen", "-o", "d", "--repeats", "0"], "--repeats"),
], ids=lambda v: " ".join(v) if isinstance(v, list) else v)
def test_numeric_options_are_range_checked(tmp_path: Path, args: list[str], option: str) -> None:
    r = mcsynth(*args, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert f"Invalid value for '{option}'" in r.stderr
    assert list(tmp_path.iterdir()) == []     # refused before anything ran


def test_error_on_a_2mb_line_is_short(tmp_path: Path) -> None:
    head = "contract C { input x : bool; output y : bool; guarantee { always "
    pad = " " * 2_000_000
    (tmp_path / "wide.mcs").write_text(head + pad + "q; } }\n")
    (tmp_path / "token.mcs").write_text(head + "q" * 2_000_000 + "; } }\n")
    for name, col in (("wide.mcs", len(head + pad) + 1), ("token.mcs", len(head) + 1)):
        r = mcsynth("synth", name, cwd=tmp_path)
        assert r.returncode == 1
        assert len(r.stderr) < 1000, len(r.stderr)
        first, text, caret = r.stderr.splitlines()
        assert first.startswith(f"{name}:1:{col}: undeclared variable")
        assert len(text) <= 210 and "..." in text
        # the caret still points at the variable in the excerpt
        assert caret.endswith("^") and text[len(caret) - 1] == "q"


@pytest.fixture(scope="module")
def failed_design(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("failed") / "design"
    r = mcsynth("flow", str(SCEN / "flow_corridor_starts.toml"), "-o", str(d), "-q", "--no-ros",
                "--max-allocations", "1", cwd=d.parent)
    assert r.returncode == 3, r.stderr
    assert json.loads((d / "flow.json").read_text())["verdict"] == "fails"
    return d


def test_codegen_refuses_a_failed_design_unless_forced(failed_design: Path,
                                                       tmp_path: Path) -> None:
    r = mcsynth("codegen", "ros", str(failed_design), "-o", "ws/src", cwd=tmp_path)
    assert r.returncode == 3, (r.stdout, r.stderr)
    assert r.stderr.count("\n") == 1 and "did not pass validation" in r.stderr
    assert "--force" in r.stderr and not (tmp_path / "ws").exists()
    r = mcsynth("codegen", "ros", str(failed_design), "-o", "ws/src", "--force", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "warning" in r.stderr
    readme = (tmp_path / "ws" / "src" / "README.md").read_text()
    assert "did NOT pass validation" in readme and "verdict: fails" in readme
    assert (tmp_path / "ws" / "src" / "mcsynth_control" / "package.xml").is_file()


def test_codegen_refuses_a_design_without_flow_json(failed_design: Path, tmp_path: Path) -> None:
    import shutil
    d = tmp_path / "partial"
    shutil.copytree(failed_design, d)
    (d / "flow.json").unlink()
    r = mcsynth("codegen", "ros", str(d), "-o", "ws/src", cwd=tmp_path)
    assert r.returncode == 1 and "no readable flow.json" in r.stderr
    assert not (tmp_path / "ws").exists()


def test_codegen_help_names_the_exit_code() -> None:
    r = mcsynth("codegen", "ros", "--help", cwd=ROOT)
    assert "--force" in r.stdout and "exit 3" in r.stdout


def test_excerpt_and_shorten_keep_short_text_and_the_caret() -> None:
    from mcsynth.errors import Loc, SpecError, excerpt, shorten
    assert excerpt("always x;", 8) == ("always x;", 8)
    line = "a" * 1000 + "X" + "b" * 1000
    text, col = excerpt(line, 1001)
    assert text[col - 1] == "X" and text.startswith("...") and text.endswith("...")
    assert len(text) == 206
    text, col = excerpt(line, 1)                 # caret at the start: cut at the end only
    assert col == 1 and not text.startswith("...") and text.endswith("...")
    text, col = excerpt(line, 5000)              # a column past the end of the line
    assert col == len(text) + 1 and text.startswith("...")
    assert shorten("short message") == "short message"
    long = shorten('undeclared variable "' + "q" * 10_000 + '"')
    assert len(long) < 200 and "..." in long and long.startswith('undeclared variable "q')
    assert len(shorten("x " * 5000)) == 1000
    e = SpecError("bad", Loc("f.mcs", 1, 1501, "z" * 3000))
    caret = e.caret()
    assert caret is not None and all(len(x) <= 210 for x in caret.splitlines())
