"""Rough edges of the CLI, each as a person meets it: messages, labels, stdin, choices, JSON.

Every test runs the real command (click's runner or a real process) on a
real file and checks the text a person reads.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from mcsynth.cli.main import cli
from tests.conftest import ENCODINGS, ROOT

PIPELINE = ENCODINGS / "systems" / "pipeline.mcs"
FIG2 = ENCODINGS / "scenarios" / "paper_fig2.toml"
DOOR = """contract Door {
  input  open : bool;
  output pass : bool;
  assume { infinitely often open; }
  guarantee { always pass' -> open'; infinitely often pass; }
}
"""


def test_explain_says_the_semantics_paragraph_only_when_asked(tmp_path: Path) -> None:
    from mcsynth.engines.base import InitSemantics
    from mcsynth.explain.core import SEMANTICS_NOTE
    spec = tmp_path / "door.mcs"
    spec.write_text(DOOR)
    note = SEMANTICS_NOTE[InitSemantics.ALL_ENV_EXIST_SYS_INIT]
    plain = CliRunner().invoke(cli, ["explain", str(spec)])
    assert plain.exit_code == 0, plain.output
    assert note not in plain.output and "ALL_ENV_EXIST_SYS_INIT" in plain.output.upper()
    verbose = CliRunner().invoke(cli, ["explain", str(spec), "--verbose"])
    assert verbose.exit_code == 0 and note in verbose.output


def test_check_labels_each_decomposition_as_written() -> None:
    r = CliRunner().invoke(cli, ["check", str(PIPELINE)])
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    # pipeline.mcs checks the decomposition in both orders: each is shown as written
    assert sum("  Sys <= Ctrl || Plant: " in x for x in lines) == 3
    assert sum("  Ctrl || Plant <= Sys: " in x for x in lines) == 3


def test_show_reads_standard_input() -> None:
    r = subprocess.run([sys.executable, "-m", "mcsynth", "show", "-"], input=DOOR,
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("contract Door: 1 input(s), 1 output(s)")
    bad = subprocess.run([sys.executable, "-m", "mcsynth", "show", "-"],
                         input="contract A { output b : bool; guarantee { init (b; }}\n",
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert bad.returncode == 1 and bad.stderr.startswith("<stdin>:1:48: ")


def test_unknown_and_write_only_extensions(tmp_path: Path) -> None:
    ltl = tmp_path / "spec.ltl"
    ltl.write_text("[] p\n")
    txt = tmp_path / "spec.txt"
    txt.write_text(DOOR)
    r = CliRunner().invoke(cli, ["synth", str(ltl)])
    assert r.exit_code == 1 and "writes spin files but does not read them" in r.output
    reads = r.output.split("it reads ")[1]
    assert ".mcs" in reads and ".ltl" not in reads and ".pml" not in reads
    # synth has no --from: the message does not suggest one
    r = CliRunner().invoke(cli, ["synth", str(txt)])
    assert r.exit_code == 1 and "cannot tell the format" in r.output
    assert "--from" not in r.output and "explicitly" not in r.output and ".ltl" not in r.output
    # show has one, and says so
    r = CliRunner().invoke(cli, ["show", str(txt)])
    assert r.exit_code == 1 and "--from" in r.output
    r = CliRunner().invoke(cli, ["show", str(txt), "--from", "native"])
    assert r.exit_code == 0 and "contract Door" in r.output


@pytest.mark.parametrize("command", [["synth"], ["flow"], ["check"]])
def test_engine_is_a_choice(command: list[str]) -> None:
    r = CliRunner().invoke(cli, command + ["--help"])
    assert r.exit_code == 0
    assert "--engine [explicit|" in r.output


def test_flow_says_one_initial_condition_and_json_is_indented_by_one(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["flow", str(FIG2), "-o", str(tmp_path / "d"), "--no-ros", "-q"])
    assert r.exit_code == 0, r.output
    assert "(1 initial condition simulated" in r.output
    outs = [CliRunner().invoke(cli, ["scenario", "show", str(FIG2), "--json"]).output,
            CliRunner().invoke(cli, ["show", str(PIPELINE), "--json"]).output,
            (tmp_path / "d" / "flow.json").read_text(),
            (tmp_path / "d" / "trace.json").read_text()]
    for text in outs:
        json.loads(text)
        second = text.splitlines()[1]
        assert second.startswith(' "'), second


def test_bench_smoke_help_states_units_and_default_folder() -> None:
    r = CliRunner().invoke(cli, ["bench", "smoke", "--help"])
    assert r.exit_code == 0
    text = " ".join(r.output.split())
    assert "[default: results/smoke]" in text and "--json" in text and "seconds" in text
    assert "required" not in text
