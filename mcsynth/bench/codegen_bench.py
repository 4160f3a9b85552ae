"""Benchmark of ROS code generation (issue 7): generation time, and build and mission times.

* ``generate``: :func:`mcsynth.codegen.ros.generate_files` on the validated
  design of a scenario (steps 1-7 of the flow run first, untimed), best of
  ``repeats`` runs, for C++ and for rospy controllers, with the size of the
  strategies and of the generated text.  Target of issue 7: 25 cells /
  5 robots / 15 targets in under 0.5 s (the paper's Table 1: 1,351 s of
  code generation).
* with ``--ros``: ``catkin_make`` of the C++ workspace, then the mission
  under a real roscore (``system.launch``, recorded with rosbag): build
  seconds, mission seconds (first to last recorded message), robot steps
  and ROS messages -- the columns of the paper's Table 3 -- next to the
  paper's own message count model (5 per step + 2 per target).

Run with ``mcsynth bench codegen [-o results/] [--ros]``;
results go to ``codegen_bench.csv`` and ``codegen_bench.md`` (atomically).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

__all__ = ["DEFAULT_CASES", "bench_case", "run_all"]

_ROOT = Path(__file__).resolve().parent.parent.parent
SCENARIOS = _ROOT / "encodings" / "scenarios"

# (scenario file, robust C_R): the robust contracts are the ones 25/5/15 validates with
DEFAULT_CASES: tuple[tuple[str, bool], ...] = (
    ("paper_fig2.toml", False),
    ("table1_25_2_6.toml", False),
    ("table1_25_5_15.toml", True),
)

COLUMNS = ("scenario", "cells", "robots", "targets", "robust", "nodes", "transitions",
           "cpp_s", "python_s", "cpp_mb", "python_mb", "build_s", "mission_s", "steps",
           "messages", "paper_model_messages")


def _best(fn: Any, repeats: int) -> tuple[float, Any]:
    best, out = float("inf"), None
    for _ in range(max(repeats, 1)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def bench_case(path: str | Path, *, robust: bool = False, repeats: int = 5,
               ros: bool = False, timeout: float = 120.0) -> dict[str, Any]:
    """One scenario: flow (untimed), generation times, optionally build and mission."""
    from mcsynth.codegen.design import design_from_scenario
    from mcsynth.codegen.ros import generate_files, topics, write_tree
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
        from mcsynth.codegen.rosrun import (RosMaster, analyse_bag, build_workspace, read_bag,
                                            ros_available, run_launch, tmp_home)
        if not ros_available():
            row["build_s"] = float("nan")
            return row
        with tempfile.TemporaryDirectory(prefix="mcsynth-bench-") as tmp:
            ws = Path(tmp) / "ws"
            write_tree(files, ws / "src")
            row["build_s"] = round(build_workspace(ws, Path(tmp) / "build.log"), 2)
            home = tmp_home()
            with RosMaster(home) as master:
                lr = run_launch(master, ws, "system.launch", home / "run.bag", topics(design),
                                timeout=timeout)
                data = read_bag(lr.bag, master.env)
            run = analyse_bag(design, data)
            stamps = [m["t"] for msgs in data.values() for m in msgs]
            row.update(mission_s=round(max(stamps) - min(stamps), 3), launch_s=round(lr.wall_s, 2),
                       steps=sum(run.steps), messages=sum(run.messages.values()),
                       paper_model_messages=5 * sum(run.steps) + 2 * design.n_targets,
                       completed=run.done)
    return row


def run_all(cases: Sequence[tuple[str, bool]] = DEFAULT_CASES, *, repeats: int = 5,
            ros: bool = False) -> list[dict[str, Any]]:
    return [bench_case(SCENARIOS / name, robust=robust, repeats=repeats, ros=ros)
            for name, robust in cases]


def _markdown(rows: list[dict[str, Any]], info: dict[str, Any]) -> str:
    from mcsynth.bench.harness import markdown_table, provenance_header
    return ("# Code generation (issue 7)\n\n" + provenance_header(info) + "\n"
            "Generation: best of 5 runs of `generate_files` on the validated design "
            "(the paper's Table 1 gives 1,351 s of code generation for 25/5/15). "
            "Build: `catkin_make` of the C++ workspace. Mission: first to last recorded "
            "message of `system.launch` under a real roscore; steps and messages are the "
            "columns of the paper's Table 3, `paper_model_messages` its own count "
            "(5 per step + 2 per target) for comparison.\n\n"
            + markdown_table(rows, [(c, c) for c in COLUMNS]) + "\n")
