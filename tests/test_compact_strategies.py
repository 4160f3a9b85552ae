"""Robots' machines written as instances of the shared machine (issue 18).

The flow writes the robots' shared machine once (``strategies/rshared.json``)
and each robot as an instance of it; reading a robot's file gives back the
flow's own machine, array for array, and ``mcsynth verify`` model-checks it
against the robot's own contract.  The ROS controllers share one table.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from conftest import ENCODINGS
from mcsynth.codegen.table import MealyTable, build_table
from mcsynth.flow.pipeline import FlowOptions, run_flow
from mcsynth.flow.report import generate_ros, write_design
from mcsynth.formats.strategy_json import read_strategy
from mcsynth.robots.scenario import load_scenario
from mcsynth.strategy.instance import shared_view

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


def _step(t: MealyTable, node: int, key: int) -> int:
    """The table's successor of ``node`` (-1: initial) for input ``key``, -1 if none."""
    keys, nodes = ((t.init_key, t.init_node) if node < 0 else
                   (t.succ_key[t.ptr[node]:t.ptr[node + 1]], t.succ_node[t.ptr[node]:t.ptr[node + 1]]))
    i = int(np.searchsorted(keys, key))
    return int(nodes[i]) if i < keys.size and keys[i] == key else -1


def test_generated_controllers_share_one_table_that_acts_as_each_robots_machine(
        tmp_path: Path) -> None:
    """One strategy table for all robots; driven by any robot's admissible inputs (walks of
    its own machine) the shared table answers the commands the robot's machine answers."""
    s = load_scenario(SCENARIO)
    res = run_flow(s, FlowOptions())
    write_design(res, tmp_path, SCENARIO.read_text(encoding="utf-8"))
    info = generate_ros(tmp_path, res.machines, res)
    assert info["status"] == "generated", info
    tables = sorted((tmp_path / "ros" / "src" / "mcsynth_control" / "src" / "strategies").glob("*.cpp"))
    assert [p.name for p in tables] == ["s0.cpp"]
    (tname,) = res.templates
    rng = np.random.default_rng(7)
    for r, m in res.machines.items():
        own = build_table(m, r)
        shared = build_table(shared_view(res.templates[tname], m.meta["instance"]), r)
        for _ in range(40):
            a = int(rng.choice(m.initial))
            b = _step(shared, -1, int(own.node_key[a]))
            assert b >= 0 and shared.command[b] == own.command[a]
            for _ in range(30):
                succ = own.succ_node[own.ptr[a]:own.ptr[a + 1]]
                if not succ.size:
                    break
                a = int(rng.choice(succ))
                b = _step(shared, b, int(own.node_key[a]))
                assert b >= 0 and shared.command[b] == own.command[a], (r, a, b)
