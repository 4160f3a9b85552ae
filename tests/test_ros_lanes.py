"""The generated ROS system on one-way lanes: the environment node follows the flow's rules.

encodings/scenarios/flow_lanes.toml (``traffic = "lanes"``) goes through
``mcsynth flow --robust`` and ``mcsynth codegen ros``; the C++ and the rospy
workspaces are built and run under a real roscore.  The run must be the flow's simulation
round for round: the same positions and targets, so the environment node
reads lane-closed directions as walls and raises ``make_way`` (a robot on
its target with another robot behind it) exactly where the simulator does
-- the simulated run uses make-way at least once, so a node that never
raised it would diverge.  Skipped where ROS 1 is not installed.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from click.testing import CliRunner

from mcsynth.cli.main import cli
from mcsynth.codegen.design import load_design
from mcsynth.codegen.ros import topics
from ros_helpers import (RosMaster, analyse_bag, build_workspace, design_dir_trace, read_bag,
                         ros_available, run_launch, tmp_home)

ROOT = Path(__file__).resolve().parent.parent
LANES = ROOT / "encodings" / "scenarios" / "flow_lanes.toml"

pytestmark = [
    pytest.mark.ros,
    pytest.mark.slow,   # two catkin builds, in parallel
    pytest.mark.skipif(not ros_available(), reason="ROS 1 (catkin_make, roscore) not installed"),
]


def test_lanes_mission_runs_as_simulated(tmp_path: Path) -> None:
    design_dir = tmp_path / "design"
    r = CliRunner().invoke(cli, ["flow", str(LANES), "-o", str(design_dir), "--robust",
                                 "--no-ros"])
    assert r.exit_code == 0, r.output
    ws = {lang: tmp_path / f"ws_{lang}" for lang in ("cpp", "python")}
    for lang, w in ws.items():
        r = CliRunner().invoke(cli, ["codegen", "ros", str(design_dir), "-o", str(w / "src"),
                                     "--lang", lang])
        assert r.exit_code == 0, r.output
    with ThreadPoolExecutor(2) as pool:
        for f in [pool.submit(build_workspace, w, tmp_path / f"build_{k}.log")
                  for k, w in ws.items()]:
            f.result()
    design = load_design(design_dir)
    assert design.closed, "a lanes scenario closes moves"
    trace = design_dir_trace(design_dir, [rb.initial for rb in design.robots])
    assert trace.make_way is not None and trace.make_way.any(), "the run should make way"
    for lang, w in ws.items():
        home = tmp_home()
        with RosMaster(home) as master:
            res = run_launch(master, w, "system.launch", home / "run.bag", topics(design, False),
                             timeout=90.0)
            data = read_bag(res.bag, master.env)
        run = analyse_bag(design, data)
        assert run.done, (lang, res.log[-4000:])
        assert run.positions == trace.cells.tolist(), lang
        assert run.targets == trace.targets.tolist(), lang
        assert run.deviations == 0, lang
        for i, rb in enumerate(design.robots):
            assert run.reached[i] == len(rb.tasks), lang
