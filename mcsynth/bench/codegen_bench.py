"""Benchmark of ROS code generation (issue 7) and the ROS missions behind the paper's Table 3.

* ``generate``: :func:`mcsynth.codegen.ros.generate_files` on the validated
  design of a scenario (steps 1-7 of the flow run first, untimed), best of
  ``repeats`` runs, for C++ and for rospy controllers, with the size of the
  strategies and of the generated text.  Target of issue 7: 25 cells /
  5 robots / 15 targets in under 0.5 s (the paper's Table 1: 1,351 s of
  code generation).
* with ``--ros``: :func:`ros_mission` -- ``catkin_make`` of the C++
  workspace, then the mission under a real roscore (``system.launch``,
  recorded with rosbag): build seconds, mission seconds (first to last
  recorded message), steps (cells moved, summed over the robots; the
  rounds of the lock-step system beside them) and ROS messages -- the
  columns of Table 3 of Spellini et al. (CODES+ISSS 2019) -- next to the
  paper's own message count model (5 per step + 2 per target).
  :func:`ros_mission` is also what ``mcsynth bench paper`` uses for its
  Table 3; one workspace serves a whole series of scenarios
  (:func:`sync_tree` rewrites only the files whose text changed, so make
  recompiles only what depends on them).

Run with ``mcsynth bench codegen [-o results/] [--ros]``;
results go to ``codegen_bench.csv`` and ``codegen_bench.md`` (atomically).
"""

from __future__ import annotations

import math
import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from mcsynth.atomic import write_text
from mcsynth.codegen.design import RosDesign
from mcsynth.errors import McsynthError

__all__ = ["DEFAULT_CASES", "COLUMNS", "RosMission", "bench_case", "run_all", "sync_tree",
           "ros_mission", "driving_seconds", "markdown"]

_ROOT = Path(__file__).resolve().parent.parent.parent
SCENARIOS = _ROOT / "encodings" / "scenarios"

# (scenario file, robust C_R): the robust contracts are the ones 25/5/15 validates with
DEFAULT_CASES: tuple[tuple[str, bool], ...] = (
    ("paper_fig2.toml", False),
    ("table1_25_2_6.toml", False),
    ("table1_25_5_15.toml", True),
)

COLUMNS = ("scenario", "cells", "robots", "targets", "robust", "nodes", "transitions",
           "cpp_s", "python_s", "cpp_mb", "python_mb", "build_s", "launch_s", "mission_s",
           "rounds", "steps", "messages", "paper_model_messages")


def _best(fn: Any, repeats: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(max(repeats, 1)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def sync_tree(files: dict[str, str], src: Path) -> int:
    """Make ``src`` hold exactly ``files``; rewrite only files whose text differs.

    Unchanged files keep their modification time, so an incremental
    ``catkin_make`` of a reused workspace rebuilds only what depends on the
    changed ones (the message package, for one, never changes).  Files of
    ``src`` that are not in ``files`` are removed.  Returns how many files
    were written.
    """
    src = Path(src)
    wanted: set[Path] = set()
    written = 0
    for rel, text in files.items():
        p = Path(rel)
        if p.is_absolute() or ".." in p.parts or not p.parts:
            raise McsynthError(f"refusing to write {rel!r} outside {src}")
        dst = src / p
        wanted.add(dst)
        try:
            if dst.read_text(encoding="utf-8") == text:
                continue
        except (OSError, UnicodeDecodeError):
            pass
        write_text(dst, text)
        written += 1
    if src.is_dir():
        for p in sorted(src.rglob("*"), reverse=True):
            if p.is_file() and p not in wanted:
                p.unlink()
            elif p.is_dir() and not any(p.iterdir()):
                p.rmdir()
    return written


@dataclass(frozen=True)
class RosMission:
    """One mission of generated code on a real roscore, as recorded by rosbag.

    ``moves``: cells moved, summed over the robots (the paper's "steps": its
    message model, 5 per step + 2 per target, does not grow with the robot
    count); ``rounds``: rounds of the lock-step system until the mission was complete;
    ``messages``: every recorded message; ``mission_s``: first to last recorded
    message; ``launch_s``: wall time of ``roslaunch`` (node start-up included).
    With the Turtlebot3 deployment (``turtlebot=True``): ``tb_launch_s`` its
    launch wall time, ``tb_driving_s`` the simulated driving time
    (:func:`driving_seconds`), ``tb_completed`` whether it completed the same
    mission along the same cells; NaN / None without it.
    """

    build_s: float
    launch_s: float
    mission_s: float
    rounds: int
    moves: int
    messages: int
    completed: bool
    deviations: int
    positions: tuple[tuple[int, ...], ...]
    tb_launch_s: float = math.nan
    tb_driving_s: float = math.nan
    tb_completed: bool | None = None


def driving_seconds(data: dict[str, list[dict[str, Any]]], n_robots: int, dt: float) -> float:
    """Simulated driving time of a recorded Turtlebot3 run: per round, the busiest robot.

    ``unicycle_sim`` publishes odometry on every tick (``dt`` simulated
    seconds) while its robot moves, so a robot's moving odometry messages
    between two world states count its ticks in that round; the robots
    drive at the same time, so a round lasts as long as its busiest robot.
    Counting ticks, not wall time, keeps the figure independent of how
    loaded the machine was.
    """
    starts = np.sort(np.asarray([m["t"] for m in data.get("/environment/state", [])]))
    if starts.size == 0:
        return math.nan
    ticks = np.zeros((n_robots, starts.size), dtype=np.int64)
    for i in range(n_robots):
        odom = data.get(f"/r{i + 1:02d}/odom", [])
        t = np.asarray([m["t"] for m in odom if m.get("v", 0) != 0 or m.get("w", 0) != 0])
        if t.size:
            k = np.searchsorted(starts, t, side="right") - 1
            k = k[k >= 0]
            ticks[i] = np.bincount(k, minlength=starts.size)[:starts.size]
    return float(ticks.max(axis=0).sum() * dt)


def _launch_dt(files: dict[str, str]) -> float:
    """The simulator's ``dt`` parameter, as the generated Turtlebot3 launch file sets it."""
    for name, text in files.items():
        if name.endswith("turtlebot.launch"):
            m = re.search(r'<param name="dt" value="([0-9.eE+-]+)"', text)
            if m:
                return float(m.group(1))
    return math.nan


def ros_mission(design: RosDesign, ws: Path, *, language: str = "cpp",
                timeout: float = 120.0, build_timeout: float = 600.0,
                turtlebot: bool = False) -> RosMission:
    """Generate ``design``'s packages into ``ws/src``, build them, run ``system.launch``.

    ``ws`` may hold the workspace of an earlier design: only the changed
    files are rewritten (:func:`sync_tree`), and ``catkin_make`` rebuilds
    incrementally.  With ``turtlebot`` the Turtlebot3 deployment is built
    too and ``turtlebot.launch`` (unicycle simulator) runs after the
    lock-step mission.  Needs ROS 1
    (:func:`mcsynth.codegen.rosrun.ros_available`).
    """
    from mcsynth.codegen.ros import generate_files, topics
    from mcsynth.codegen.rosrun import (RosMaster, analyse_bag, build_workspace, read_bag,
                                        run_launch, tmp_home)

    files = generate_files(design, language=language, turtlebot=turtlebot)  # type: ignore[arg-type]
    ws.mkdir(parents=True, exist_ok=True)
    sync_tree(files, ws / "src")
    build_s = build_workspace(ws, ws / "build.log", timeout=build_timeout)
    home = tmp_home()
    with RosMaster(home) as master:
        lr = run_launch(master, ws, "system.launch", home / "run.bag", topics(design),
                        timeout=timeout)
        data = read_bag(lr.bag, master.env)
    run = analyse_bag(design, data)
    stamps = [m["t"] for msgs in data.values() for m in msgs]
    out = RosMission(build_s=build_s, launch_s=lr.wall_s,
                     mission_s=(max(stamps) - min(stamps)) if stamps else math.nan,
                     rounds=run.final_round, moves=sum(run.steps),
                     messages=sum(run.messages.values()), completed=run.done,
                     deviations=run.deviations,
                     positions=tuple(tuple(p) for p in run.positions))
    if not turtlebot:
        return out
    home = tmp_home()
    with RosMaster(home) as master:
        tb = run_launch(master, ws, "turtlebot.launch", home / "tb.bag",
                        topics(design, turtlebot=True), timeout=timeout)
        tdata = read_bag(tb.bag, master.env)
    trun = analyse_bag(design, tdata)
    return RosMission(**{**out.__dict__, "tb_launch_s": tb.wall_s,
                         "tb_driving_s": driving_seconds(tdata, len(design.robots),
                                                         _launch_dt(files)),
                         "tb_completed": trun.done and trun.positions == run.positions})


def bench_case(path: str | Path, *, robust: bool = False, repeats: int = 5,
               ros: bool = False, timeout: float = 120.0) -> dict[str, Any]:
    """One scenario: flow (untimed), generation times, optionally build and mission."""
    from mcsynth.codegen.design import design_from_scenario
    from mcsynth.codegen.ros import generate_files
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots import load_scenario

    s = load_scenario(path)
    res = run_flow(s, FlowOptions(robust=robust))
    row: dict[str, Any] = {"scenario": s.name, "cells": s.grid.ncells, "robots": len(s.robots),
                           "targets": len(s.targets), "robust": robust,
                           "verdict": res.verdict}
    if res.allocation is None or res.verdict != "validated":
        return row
    design = design_from_scenario(s, res.machines, res.allocation.robots)
    row["nodes"] = sum(r.strategy.n_nodes for r in design.robots)
    row["transitions"] = sum(r.strategy.n_transitions for r in design.robots)
    t_cpp, files = _best(lambda: generate_files(design, language="cpp"), repeats)
    t_py, pfiles = _best(lambda: generate_files(design, language="python"), repeats)
    row.update(cpp_s=round(t_cpp, 4), python_s=round(t_py, 4),
               cpp_mb=round(sum(len(v) for v in files.values()) / 1e6, 2),
               python_mb=round(sum(len(v) for v in pfiles.values()) / 1e6, 2))
    if ros:
        from mcsynth.codegen.rosrun import ros_available
        if not ros_available():
            row["build_s"] = float("nan")
            return row
        with tempfile.TemporaryDirectory(prefix="mcsynth-bench-") as tmp:
            m = ros_mission(design, Path(tmp) / "ws", timeout=timeout)
        row.update(build_s=round(m.build_s, 2), launch_s=round(m.launch_s, 2),
                   mission_s=round(m.mission_s, 3), rounds=m.rounds, steps=m.moves,
                   messages=m.messages,
                   paper_model_messages=5 * m.moves + 2 * design.n_targets,
                   completed=m.completed)
    return row


def run_all(cases: Sequence[tuple[str, bool]] = DEFAULT_CASES, *, repeats: int = 5,
            ros: bool = False) -> list[dict[str, Any]]:
    return [bench_case(SCENARIOS / name, robust=robust, repeats=repeats, ros=ros)
            for name, robust in cases]


def markdown(rows: list[dict[str, Any]], info: dict[str, Any]) -> str:
    """``codegen_bench.md``: the rows of :func:`run_all` under the provenance header."""
    from mcsynth.bench.harness import markdown_table, provenance_header
    return ("# Code generation (issue 7)\n\n" + provenance_header(info) + "\n"
            "Generation: best of 5 runs of `generate_files` on the validated design "
            "(the paper's Table 1 gives 1,351 s of code generation for 25/5/15). "
            "Build: `catkin_make` of the C++ workspace. Mission: first to last recorded "
            "message of `system.launch` under a real roscore; steps (cells moved, summed "
            "over the robots; `rounds` of the lock-step system beside them) and messages are "
            "the columns of the paper's Table 3, `paper_model_messages` its own count "
            "(5 per step + 2 per target) for comparison.\n\n"
            + markdown_table(rows, [(c, c) for c in COLUMNS]) + "\n")
