"""The generated ROS system under priority make-way: the nodes follow the flow's rules.

encodings/scenarios/corridor_make_way.toml deadlocks with robots that only
wait (r2 rests on r1's way in a one-wide corridor); the flow's repair
synthesizes the robots again with priority make-way
(:mod:`mcsynth.robots.traffic`), and that design is built and run under a
real roscore.  The run must be the flow's simulation round for round: the
environment node raises ``make_way`` by the priority rule (a robot listed
before r waits beside it, or r rests on its target beside a waiting robot)
and the mission node sends a pushed-off robot back to the cell it last held
on, exactly where the simulator does -- r2 is asked, leaves its cell and
comes back, so a node with the lanes rule would diverge.  Skipped where
ROS 1 is not installed.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from mcsynth.cli.main import cli
from mcsynth.codegen.design import load_design
from mcsynth.codegen.ros import topics
from ros_helpers import (RosMaster, analyse_bag, build_workspace, design_dir_trace, read_bag,
                         ros_available, run_launch, tmp_home)

ROOT = Path(__file__).resolve().parent.parent
CORRIDOR = ROOT / "encodings" / "scenarios" / "corridor_make_way.toml"

pytestmark = [
    pytest.mark.ros,
    pytest.mark.slow,   # one catkin build
    pytest.mark.skipif(not ros_available(), reason="ROS 1 (catkin_make, roscore) not installed"),
]


def test_make_way_mission_runs_as_simulated(tmp_path: Path) -> None:
    design_dir = tmp_path / "design"
    # one allocation (Algorithm 1's: r1 passes r2), so the repair is making way
    r = CliRunner().invoke(cli, ["flow", str(CORRIDOR), "-o", str(design_dir), "--no-ros",
                                 "--max-allocations", "1"])
    assert r.exit_code == 0, r.output
    assert "repair:" in r.output
    assert json.loads((design_dir / "flow.json").read_text())["traffic"] == "priority make-way"
    ws = tmp_path / "ws"
    r = CliRunner().invoke(cli, ["codegen", "ros", str(design_dir), "-o", str(ws / "src"),
                                 "--lang", "cpp"])
    assert r.exit_code == 0, r.output
    build_workspace(ws, tmp_path / "build.log")
    design = load_design(design_dir)
    assert design.make_way_rule == "priority" and not design.closed
    trace = design_dir_trace(design_dir, [rb.initial for rb in design.robots])
    assert trace.make_way is not None and trace.make_way.any(), "the run should make way"
    home = tmp_home()
    with RosMaster(home) as master:
        res = run_launch(master, ws, "system.launch", home / "run.bag", topics(design, False),
                         timeout=90.0)
        data = read_bag(res.bag, master.env)
    run = analyse_bag(design, data)
    assert run.done, res.log[-4000:]
    assert run.positions == trace.cells.tolist()
    assert run.targets == trace.targets.tolist()
    assert run.deviations == 0
    for i, rb in enumerate(design.robots):
        assert run.reached[i] == len(rb.tasks)
