"""Benchmarks of the compositional flow (issue 6): whole-flow times and validation throughput.

* ``flow``: the whole ``mcsynth flow`` on a scenario
  (:func:`mcsynth.flow.pipeline.run_flow`, then the design directory and
  the ROS packages), the seconds of every step (the paper's Table 1
  columns: contracts, synthesis, composition, travel times, allocation,
  validation; then write and codegen), wall and CPU totals, and the
  verdict; robots share one synthesis unless ``shared=False``.  Targets of
  issue 6: 25 cells / 5 robots / 15 targets under 1 s, 20x20 with 10 robots
  and 30 targets under 30 s; issue 18: the 30x30 open floor with 12
  robots and 40 targets and the 32x32 warehouse with 20 robots and 60
  targets under 20 s, the 64x64 warehouse with 50 robots and 200 targets
  under 120 s (:data:`LARGE_FLOORS`, rows skipped while a file is missing).
* ``validation``: initial conditions validated per second on one core, on
  a generated scenario of separate rooms (every run completes its mission,
  so each run is simulated to the end): target >= 100,000 per second.

Run with ``mcsynth bench flow [-o results/]``; results go to
``flow_bench.csv`` and ``flow_bench.md`` (written atomically).
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

from mcsynth.atomic import write_text

__all__ = ["LARGE_FLOORS", "bench_flow", "bench_composition", "bench_validation", "rooms_scenario", "run_all"]

_ROOT = Path(__file__).resolve().parent.parent.parent
SCENARIOS = _ROOT / "encodings" / "scenarios"
#: the large floors of issue 18 (``encodings/scenarios``), benchmarked when present
LARGE_FLOORS = ("open_30x30_12_40.toml", "warehouse_32x32_20_60.toml",
                "warehouse_64x64_50_200.toml")


def _cpu() -> float:
    """CPU seconds of this process and of its finished children (pool workers)."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def bench_flow(path: str | Path, *, robust: bool = False, allocator: str = "greedy",
               timeout: float | None = None, shared: bool = True,
               design: bool = True) -> dict[str, Any]:
    """One whole ``mcsynth flow``: seconds per step, totals, verdict.

    With ``design`` the design directory is written (``write``: contracts,
    strategies, tables, report) into a temporary folder and, when the flow
    validates, the ROS packages generated (``codegen``, from the flow's
    result, not read back from the files), as ``mcsynth flow -o DIR`` does.  ``total_s`` is the wall time of all of it, ``cpu_s`` the
    CPU time of this process and of the worker processes it waited for
    (steadier on a shared machine), ``synth_cpu_s`` that of the contracts
    and synthesis steps alone.
    """
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.flow.report import generate_ros, write_design
    from mcsynth.robots import load_scenario

    s = load_scenario(path)
    cpu: dict[str, float] = {}

    def progress(step: str, done: int, total: int | None) -> None:
        # the CPU clock when the composition starts: steps 1-3 are behind (3 takes ~ms)
        if step == "compose" and "compose" not in cpu:
            cpu["compose"] = _cpu()

    c0, t0 = _cpu(), time.perf_counter()
    r = run_flow(s, FlowOptions(robust=robust, allocator=allocator, timeout=timeout,  # type: ignore[arg-type]
                                max_allocations=1, shared=shared), progress=progress)
    if design:
        with tempfile.TemporaryDirectory(prefix="mcsynth-flow-bench-") as tmp:
            write_design(r, tmp, Path(path).read_text(encoding="utf-8"))
            if r.verdict == "validated":
                # from the flow's own result and machines, as the command does
                ros = generate_ros(tmp, r.machines, r)
                if "seconds" in ros:
                    r.seconds["codegen"] = float(ros["seconds"])
    total = time.perf_counter() - t0
    g = s.grid
    row: dict[str, Any] = {
        "bench": "flow", "scenario": s.name, "cells": g.ncells, "robots": len(s.robots),
        "targets": len(s.targets), "robust": robust, "allocator": allocator, "shared": shared,
        "verdict": r.verdict, "failure": r.validation.failure.kind
        if r.validation and r.validation.failure else "",
        "initial_conditions": r.validation.initial_conditions if r.validation else 0,
        "total_s": round(total, 4),
        "cpu_s": round(_cpu() - c0, 4),
        "synth_cpu_s": round(cpu.get("compose", _cpu()) - c0, 4),
        "own_s": round(sum(r.seconds.get(k, 0.0) for k in
                           ("environment", "compose", "travel", "allocate", "validate")), 4),
        "strategy_states": max((int(x.get("strategy_states", 0)) for x in r.synthesis.values()),
                               default=0),
    }
    for k, v in r.seconds.items():
        row[f"{k}_s"] = round(v, 4)
    return row


def bench_composition(path: str | Path, *, robust: bool = False) -> dict[str, Any]:
    """Steps 3-7 alone (world, composition, travel times, allocation, validation).

    The robots run the reference shortest-path machines of
    :mod:`mcsynth.flow.reference` instead of synthesized ones, and no
    contract is generated, so this measures the flow's own machinery on
    scenarios whose synthesis takes long.
    """
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.flow.reference import policy_mealy
    from mcsynth.robots import load_scenario

    s = load_scenario(path)
    t0 = time.perf_counter()
    machines = {r: policy_mealy(s.grid, s.allowed_targets(r), robust=robust, suffix=r)
                for r in s.robot_names}
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = run_flow(s, FlowOptions(contracts=False, max_allocations=1), machines=machines)
    total = time.perf_counter() - t0
    row: dict[str, Any] = {
        "bench": "composition", "scenario": s.name, "cells": s.grid.ncells,
        "robots": len(s.robots), "targets": len(s.targets), "robust": robust,
        "verdict": r.verdict, "failure": r.validation.failure.kind
        if r.validation and r.validation.failure else "",
        "initial_conditions": r.validation.initial_conditions if r.validation else 0,
        "machines_s": round(build, 4), "total_s": round(total, 4)}
    for k, v in r.seconds.items():
        row[f"{k}_s"] = round(v, 4)
    return row


def rooms_scenario(rooms: int = 4, size: int = 5) -> str:
    """TOML text: ``rooms`` square rooms side by side, one robot per room, any start cell.

    Each robot's admissible cells are its room's cells but the target, so
    there are ``(size * size - 1) ** rooms`` initial conditions; a robot's
    shortest way to its target stays in its room, so the robots never meet.
    """
    cols = rooms * size + (rooms - 1)
    rows = []
    for y in range(size):
        line = []
        for x in range(cols):
            # walls between the rooms, with a door in the top row
            line.append("#" if (x + 1) % (size + 1) == 0 and y > 0 else ".")
        rows.append(" ".join(line))
    robots, targets = [], []
    for k in range(rooms):
        x0 = k * (size + 1)
        tcell = (size - 1) * cols + x0 + size - 1          # the room's bottom-right corner
        cells = [y * cols + x0 + x for y in range(size) for x in range(size)]
        robots.append(f"r{k + 1} = {[c for c in cells if c != tcell]}")
        targets.append(f"t{k + 1} = {tcell}")
    return (f'name = "rooms_{rooms}x{size}"\nmap = """\n' + "\n".join(rows) + '\n"""\n\n'
            "[robots]\n" + "\n".join(robots) + "\n\n[targets]\n" + "\n".join(targets) + "\n")


def bench_validation(rooms: int = 4, size: int = 5, repeat: int = 3,
                     synthesized: bool = False) -> dict[str, Any]:
    """Initial conditions per second of :func:`mcsynth.flow.validate.validate` (best of ``repeat``).

    The robots run reference shortest-path machines unless ``synthesized``
    (synthesizing C_R with every room cell as a start takes minutes here).
    """
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.flow.reference import policy_mealy
    from mcsynth.flow.validate import validate
    from mcsynth.robots import parse_scenario

    s = parse_scenario(rooms_scenario(rooms, size), "rooms.toml")
    machines = None if synthesized else {
        r: policy_mealy(s.grid, s.allowed_targets(r), robust=False, suffix=r) for r in s.robot_names}
    r = run_flow(s, FlowOptions(max_allocations=1, contracts=synthesized), machines=machines)
    assert r.allocation is not None
    system = r.system(r.allocation)
    initial = [x.initial for x in s.robots]
    best = None
    for _ in range(repeat):
        v = validate(system, initial, horizon=200, robots=s.robot_names)
        if best is None or v.seconds < best.seconds:
            best = v
    assert best is not None
    return {"bench": "validation", "scenario": s.name, "cells": s.grid.ncells,
            "robots": len(s.robots), "targets": len(s.targets),
            "machines": "synthesized" if synthesized else "reference",
            "verdict": "validated" if best.passed else "fails",
            "initial_conditions": best.initial_conditions, "validate_s": round(best.seconds, 4),
            "initial_conditions_per_s": round(best.rate),
            "steps_per_run": max(best.worst_finish.values())}


def _atomic(path: Path, text: str) -> None:
    write_text(path, text)


def run_all(out_dir: str | Path | None = None, *, quick: bool = False) -> list[dict[str, Any]]:
    """Every benchmark of this module; with ``out_dir`` also the CSV and Markdown tables."""
    rows = [bench_flow(SCENARIOS / "paper_fig2.toml"),
            bench_flow(SCENARIOS / "table1_25_5_15.toml", robust=True),
            bench_flow(SCENARIOS / "table1_25_5_15.toml", robust=True, shared=False),
            bench_composition(SCENARIOS / "table1_25_5_15.toml"),
            bench_composition(SCENARIOS / "large_20x20_10_30.toml")]
    if not quick:
        rows.append(bench_flow(SCENARIOS / "large_10x10_10_30.toml", robust=True))
        rows.append(bench_flow(SCENARIOS / "large_20x20_10_30.toml", robust=True))
        # issue 18: open floors and warehouses in the default mode (targets: 20 s, 20 s, 120 s)
        for name in LARGE_FLOORS:
            if (SCENARIOS / name).exists():
                rows.append(bench_flow(SCENARIOS / name, robust=True))
    rows.append(bench_validation())
    if out_dir is not None:
        d = Path(out_dir)
        keys: list[str] = []
        for row in rows:
            keys += [k for k in row if k not in keys]
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        _atomic(d / "flow_bench.csv", buf.getvalue())
        _atomic(d / "flow_bench.md", _markdown(rows, keys))
    return rows


def _markdown(rows: Sequence[dict[str, Any]], keys: Sequence[str]) -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = ["# mcsynth flow benchmarks (issue 6)", "",
             "`flow` rows are the whole `mcsynth flow` (steps 1-7, then `write` of the design "
             "directory and `codegen` of the ROS packages when it validates); `*_s` columns are "
             "wall seconds per step, `cpu_s` the CPU seconds of the run (with its worker "
             "processes), `synth_cpu_s` those of contracts and synthesis.  `shared`: one robot "
             "synthesis for all robots.  Measured on "
             f"{os.cpu_count()} cores, load average {load:.1f} at the end.", "",
             "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for row in rows:
        lines.append("| " + " | ".join(str(row.get(k, "")) for k in keys) + " |")
    return "\n".join(lines) + "\n"
