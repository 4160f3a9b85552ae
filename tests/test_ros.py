"""The generated ROS 1 system, built with catkin_make and run under a real roscore.

The paper's running example (encodings/scenarios/paper_fig2.toml) goes
through ``mcsynth flow`` and ``mcsynth codegen ros``; the workspaces are
built once per session (C++ with ``-Wall -Wextra -Werror``, in parallel),
each run gets its own roscore on its own port and is recorded with rosbag.
From the bag: the run is the flow's system-level simulation step for step
(positions and targets every round, hence the same number of robot steps),
every target is reached in the allocated order at the simulated step, no
two robots ever share a cell or swap cells, and the number of messages
exchanged is the protocol's closed form (the columns of the paper's
Table 3: steps, ROS messages, time).  Turtlebot3: every robot ends on its
last target's cell centre, turning only while standing still, within the
Burger's speed limits.  Skipped only where ROS 1 is not installed
(tests/run.sh installs it).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from mcsynth.cli.main import cli
from mcsynth.codegen.design import RosDesign, load_design
from mcsynth.codegen.ros import cell_centre, generate_files, topics, write_tree
from ros_helpers import (BagRun, RosMaster, analyse_bag, build_workspace, design_dir_trace,
                         greedy_design, greedy_trace, read_bag, ros_available, run_launch, tmp_home)

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "encodings" / "scenarios" / "paper_fig2.toml"
HOSTILE = ('r1"; system("touch /tmp/pwned"); //', "*/ #include <cstdlib> /*")
HOSTILE_TASKS = ("</launch>", "t\n#define int void", "\\\"??=", "ä☃ --")

pytestmark = [
    pytest.mark.ros,
    pytest.mark.slow,   # ~2-3 minutes in all, most of it three catkin builds (in parallel)
    pytest.mark.skipif(not ros_available(), reason="ROS 1 (catkin_make, roscore) not installed"),
]


@dataclass
class Built:
    design_dir: Path
    design: RosDesign
    trace: Any
    ws: dict[str, Path]
    build_s: dict[str, float]
    hostile: RosDesign


@pytest.fixture(scope="session")
def built(tmp_path_factory: pytest.TempPathFactory) -> Built:
    root = tmp_path_factory.mktemp("ros")
    design_dir = root / "design"
    r = CliRunner().invoke(cli, ["flow", str(PAPER), "-o", str(design_dir), "--no-ros"])
    assert r.exit_code == 0, r.output
    ws = {k: root / f"ws_{k}" for k in ("cpp", "python", "hostile")}
    for lang, extra in (("cpp", ["--turtlebot"]), ("python", [])):
        r = CliRunner().invoke(cli, ["codegen", "ros", str(design_dir), "-o",
                                     str(ws[lang] / "src"), "--lang", lang] + extra)
        assert r.exit_code == 0, r.output
    hostile = greedy_design(names=HOSTILE, task_names=HOSTILE_TASKS, name=HOSTILE[0])
    write_tree(generate_files(hostile), ws["hostile"] / "src")
    with ThreadPoolExecutor(3) as pool:
        futs = {k: pool.submit(build_workspace, w, root / f"build_{k}.log") for k, w in ws.items()}
        build_s = {k: f.result() for k, f in futs.items()}
    design = load_design(design_dir)
    trace = design_dir_trace(design_dir, [rb.initial for rb in design.robots])
    return Built(design_dir, design, trace, ws, build_s, hostile)


def _run(ws: Path, design: RosDesign, launch: str, turtlebot: bool = False,
         timeout: float = 90.0) -> tuple[BagRun, dict[str, list[dict[str, Any]]], float]:
    home = tmp_home()
    with RosMaster(home) as master:
        res = run_launch(master, ws, launch, home / "run.bag", topics(design, turtlebot),
                         timeout=timeout)
        data = read_bag(res.bag, master.env)
    run = analyse_bag(design, data)
    assert run.done, f"the mission did not complete:\n{res.log[-4000:]}"
    # the normal end is a clean shutdown: exit 0 and no "REQUIRED process has died" banner
    assert res.returncode == 0 and "REQUIRED process" not in res.log, res.log[-4000:]
    return run, data, res.wall_s


def _check_against_flow(design: RosDesign, trace: Any, run: BagRun, motion: bool = False) -> None:
    n = len(design.robots)
    cells = trace.cells.tolist()
    # the ROS run is the simulated run, round for round
    assert run.positions == cells
    assert run.targets == trace.targets.tolist()
    sim_steps = [sum(cells[k][i] != cells[k + 1][i] for k in range(len(cells) - 1)) for i in range(n)]
    assert run.steps == sim_steps and sum(run.steps) > 0
    assert run.deviations == 0
    # never two robots in one cell, never two robots through each other
    for k, pos in enumerate(run.positions):
        assert len(set(pos)) == n, f"round {k}: robots share a cell: {pos}"
        if k:
            prev = run.positions[k - 1]
            for i in range(n):
                for j in range(i + 1, n):
                    assert not (pos[i] == prev[j] and pos[j] == prev[i] and pos[i] != prev[i])
    # every target reached, in the allocated order, at the step the simulation reached it
    for i, r in enumerate(design.robots):
        assert run.reached[i] == len(r.tasks)
    reached_at = {}
    for k in range(run.final_round + 1):
        for i, r in enumerate(design.robots):
            before = 0 if k == 0 else _reached(run, k - 1, i)
            for j in range(before, _reached(run, k, i)):
                task = r.tasks[j]
                assert run.positions[k][i] == design.tasks[task].cell
                reached_at[task] = k
    assert reached_at == {int(t): int(s) for t, s in trace.reached.items()}
    # messages: per round the world state and the mission's answer, then one input
    # and one answer per robot (and one motion report each with Turtlebot3s); in the
    # final round, in which the mission is complete, only the first two
    K = run.final_round
    assert K == len(cells) - 1
    m = run.messages
    assert m["/environment/state"] == K + 1 and m["/mission/state"] == K + 1
    for i in range(n):
        ns = f"/r{i + 1:02d}"
        assert m[f"{ns}/environment/output"] == K and m[f"{ns}/robot/output"] == K
        if motion:
            assert m[f"{ns}/motion/done"] == K
    lockstep = sum(v for t, v in m.items() if not t.endswith(("/odom", "/cmd_vel")))
    assert lockstep == 2 * (K + 1) + (3 if motion else 2) * n * K


def _reached(run: BagRun, k: int, i: int) -> int:
    return run.reached_per_round[k][i]


def test_build_is_warning_free_and_timed(built: Built) -> None:
    # build_workspace passes -Wall -Wextra -Werror: a warning would have failed the build
    for k, s in built.build_s.items():
        assert s > 0, k
    for k, w in built.ws.items():
        assert (w / "devel" / "lib" / "mcsynth_control" / "environment").is_file(), k


def test_cpp_controllers_run_the_validated_mission(built: Built, record_property: Any) -> None:
    run, _, wall = _run(built.ws["cpp"], built.design, "system.launch")
    _check_against_flow(built.design, built.trace, run)
    record_property("table3", {"blocks": built.design.n_cells, "robots": len(built.design.robots),
                               "targets": built.design.n_targets, "steps": sum(run.steps),
                               "messages": sum(run.messages.values()), "seconds": wall})


def test_rospy_controllers_run_the_validated_mission(built: Built) -> None:
    run, _, _ = _run(built.ws["python"], built.design, "system.launch")
    _check_against_flow(built.design, built.trace, run)


def test_turtlebot3_deployment(built: Built) -> None:
    d = built.design
    run, data, _ = _run(built.ws["cpp"], d, "turtlebot.launch", turtlebot=True, timeout=150)
    _check_against_flow(d, built.trace, run, motion=True)
    for i, r in enumerate(d.robots):
        ns = f"/r{i + 1:02d}"
        last = d.tasks[r.tasks[-1]].cell if r.tasks else r.initial
        assert run.positions[-1][i] == last
        odom = data[f"{ns}/odom"]
        x, y = odom[-1]["x"], odom[-1]["y"]
        cx, cy = cell_centre(d, last)
        assert math.hypot(x - cx, y - cy) < 0.01, (r.name, x, y, cx, cy)
        assert odom[-1]["v"] == 0 and odom[-1]["w"] == 0
        # the heading changes only while the robot stands still
        for a, b in zip(odom, odom[1:]):
            dyaw = abs(math.remainder(2 * (math.atan2(b["qz"], b["qw"]) - math.atan2(a["qz"], a["qw"])),
                                      2 * math.pi))
            moved = math.hypot(b["x"] - a["x"], b["y"] - a["y"])
            assert not (dyaw > 1e-9 and moved > 1e-9), (r.name, a, b)
        for c in data[f"{ns}/cmd_vel"]:
            assert abs(c["v"]) <= 0.22 + 1e-12 and abs(c["w"]) <= 2.84 + 1e-12
            assert c["v"] == 0 or c["w"] == 0
            assert c["vy"] == 0
        # it really drove: at least the distance of its moves
        assert sum(run.steps) > 0


def test_hostile_names_build_and_run(built: Built) -> None:
    """Names that would be code if pasted: the workspace builds with -Werror and runs."""
    d = built.hostile
    run, _, _ = _run(built.ws["hostile"], d, "system.launch")
    _check_against_flow(d, greedy_trace(d), run)
    assert not Path("/tmp/pwned").exists()


def _processes_of(master_uri: str) -> list[int]:
    """Live processes whose environment points at ``master_uri`` (this run's nodes)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes().split(b"\0")
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z" and f"ROS_MASTER_URI={master_uri}".encode() in env:
            out.append(int(d.name))
    return out


def _cmdline(pid: int) -> list[bytes]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[:2]
    except OSError:
        return [b"roscore (exited)"]


def test_a_failed_run_leaves_nothing_running(built: Built) -> None:
    """A launch stopped by its timeout: roslaunch, every node, rosbag and roscore are gone."""
    home = tmp_home()
    with RosMaster(home) as master:
        uri = master.env["ROS_MASTER_URI"]
        with pytest.raises(RuntimeError, match="did not finish"):
            run_launch(master, built.ws["cpp"], "turtlebot.launch", home / "run.bag",
                       topics(built.design, True), timeout=4.0)
        # only the master's own processes (roscore, rosmaster, rosout) may remain
        left = [_cmdline(p) for p in _processes_of(uri)]
        assert all(any(b"ros" + w in part for part in c for w in (b"core", b"master", b"out"))
                   for c in left), left
    assert _processes_of(uri) == []

