"""Robots' machines written as instances of the shared machine (issue 18).

The flow writes the robots' shared machine once (``strategies/rshared.json``)
and each robot as an instance of it; reading a robot's file gives back the
flow's own machine, array for array, and ``mcsynth verify`` model-checks it
against the robot's own contract.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from conftest import ENCODINGS
from mcsynth.flow.pipeline import FlowOptions, run_flow
from mcsynth.flow.report import write_design
from mcsynth.formats.strategy_json import read_strategy
from mcsynth.robots.scenario import load_scenario

SCENARIO = ENCODINGS / "scenarios" / "table1_16_2_4.toml"


def _mcsynth(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mcsynth", *args], capture_output=True,
                          text=True, timeout=600)


def test_robot_files_are_instances_that_read_back_as_the_flows_machines(tmp_path: Path) -> None:
    s = load_scenario(SCENARIO)
    res = run_flow(s, FlowOptions())
    assert res.templates and set(res.machines) == set(s.robot_names)
    write_design(res, tmp_path, SCENARIO.read_text(encoding="utf-8"))
    d = tmp_path / "strategies"
    (tname,) = res.templates
    full = (d / f"{tname}.json").stat().st_size
    for r, m in res.machines.items():
        f = d / f"{r}.json"
        assert f.stat().st_size < 4096 < full, (r, f.stat().st_size, full)
        back = read_strategy(f)
        assert [v.name for v in back.variables] == [v.name for v in m.variables]
        for a in ("state", "mode", "initial", "trans_ptr", "trans_to"):
            assert np.array_equal(getattr(back, a), getattr(m, a)), (r, a)
        assert back.meta.get("contract") == m.meta.get("contract")


def test_verify_checks_an_instance_file_against_its_robots_contract(tmp_path: Path) -> None:
    out = tmp_path / "d"
    r = _mcsynth("flow", str(SCENARIO), "-o", str(out), "-q", "--no-ros")
    assert r.returncode == 0, r.stderr
    strat = out / "strategies"
    assert (strat / "rshared.json").is_file()
    ok = _mcsynth("verify", str(out / "contracts" / "C_Rrobust_r1.mcs"), str(strat / "r1.json"))
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "holds" in ok.stdout
    # r1's machine is not r2's: the variables differ, a one-line error
    bad = _mcsynth("verify", str(out / "contracts" / "C_Rrobust_r2.mcs"), str(strat / "r1.json"))
    assert bad.returncode != 0 and "Traceback" not in bad.stderr
    assert "do not match" in bad.stderr
    # without its template an instance cannot be read: say which file is missing
    (strat / "rshared.json").unlink()
    gone = _mcsynth("verify", str(out / "contracts" / "C_Rrobust_r1.mcs"), str(strat / "r1.json"))
    assert gone.returncode == 1 and "rshared.json" in gone.stderr, gone.stderr
    assert "Traceback" not in gone.stderr
