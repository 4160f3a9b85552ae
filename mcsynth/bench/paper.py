"""``mcsynth bench paper``: the paper's Tables 1-3, holistic against decomposed.

For every row of Table 1 of Spellini et al. (CODES+ISSS 2019) -- grids of
9, 16 and 25 cells, 1 to 5 robots, 2 to 15 targets, the scenarios
``encodings/scenarios/table1_<cells>_<robots>_<targets>.toml`` -- this
measures, in one run on one machine:

* holistic: synthesis of the system contract C_S as ONE GR(1) game, per
  engine, each in its own process with a time-out (the paper's
  "non-decomposed" columns);
* decomposed: the flow of :mod:`mcsynth.flow.pipeline` (synthesis of every
  C_R, simulation, allocation, validation) plus ROS code generation; where
  the paper's (plain) robot contracts fail validation, the flow again with
  the robust ones (``FlowOptions.robust``), reported separately;
* Table 3: the validated design of each row (plain robots, else robust;
  the table says which) as generated C++ ROS packages, built with
  ``catkin_make`` and run under a real roscore
  (:func:`mcsynth.bench.codegen_bench.ros_mission`): steps, rounds, ROS
  messages and mission wall time, with the flow's own simulation of the
  same run beside them.  Where ROS 1 is not installed the table says so and
  shows the simulated steps only.  The paper ran Gazebo; our lock-step
  system has no physics, so its mission time is message latency, not
  driving time (the table's note says so).

The paper's own figures stand beside ours (they are data from its
Tables 1-3, quoted, not results of this program).  Ratios are taken
within this run only.  The rows are fixed scenario files and every step is
deterministic; ``--seed`` is recorded for uniformity with the scaling sweep
(:mod:`mcsynth.bench.scaling`), whose instances it generates.
"""

from __future__ import annotations

import math
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

from mcsynth.bench.harness import (
    Measured, machine_info, markdown_table, provenance_header, run_isolated, write_atomic,
    write_csv,
)

if TYPE_CHECKING:
    from mcsynth.flow.pipeline import FlowResult

__all__ = ["PAPER_TABLE1", "PAPER_TABLE2", "PAPER_TABLE3", "TABLE1_ROWS", "TABLE3_COLUMNS",
           "scenario_path", "warm_up", "holistic_run", "holistic_row", "decomposed_row", "ros_row",
           "bench_paper", "PaperOptions"]

# (cells, robots, targets) of Table 1, in the paper's order
TABLE1_ROWS: tuple[tuple[int, int, int], ...] = (
    (9, 2, 2), (16, 1, 2), (16, 2, 2), (16, 2, 4), (16, 2, 6), (16, 3, 6), (16, 4, 6),
    (16, 4, 8), (25, 2, 4), (25, 2, 6), (25, 3, 9), (25, 4, 12), (25, 5, 15),
)

TIMEOUT_6H = math.inf  # the paper's "Time Out (6 hours)"

# Table 1 of the paper: holistic synthesis / codegen / total, decomposed synthesis /
# codegen / validation / total, in seconds (inf = timed out after 6 h).
PAPER_TABLE1: dict[tuple[int, int, int], tuple[float, ...]] = {
    (9, 2, 2): (20.36, 20.47, 40.83, 6.85, 37.31, 0.01, 44.17),
    (16, 1, 2): (31.48, 25.83, 57.31, 20.54, 40.46, 0.03, 61.21),
    (16, 2, 2): (3924.18, 1906.16, 5831.37, 33.13, 244.48, 0.02, 277.63),
    (16, 2, 4): (3924.22, 1910.79, 5835.01, 33.17, 247.97, 0.04, 281.18),
    (16, 2, 6): (3924.60, 1913.95, 5838.55, 33.17, 247.96, 0.07, 281.20),
    (16, 3, 6): (TIMEOUT_6H, TIMEOUT_6H, TIMEOUT_6H, 71.59, 380.86, 0.04, 452.49),
    (16, 4, 6): (TIMEOUT_6H, TIMEOUT_6H, TIMEOUT_6H, 184.35, 810.34, 0.05, 994.74),
    (16, 4, 8): (TIMEOUT_6H, TIMEOUT_6H, TIMEOUT_6H, 184.35, 814.56, 0.06, 998.97),
    (25, 2, 4): (TIMEOUT_6H, TIMEOUT_6H, TIMEOUT_6H, 55.54, 292.94, 0.08, 348.56),
    (25, 2, 6): (TIMEOUT_6H, TIMEOUT_6H, TIMEOUT_6H, 55.54, 295.08, 0.09, 350.71),
    (25, 3, 9): (TIMEOUT_6H, TIMEOUT_6H, TIMEOUT_6H, 142.79, 504.25, 0.12, 647.16),
    (25, 4, 12): (TIMEOUT_6H, TIMEOUT_6H, TIMEOUT_6H, 238.83, 943.75, 0.17, 1182.75),
    (25, 5, 15): (TIMEOUT_6H, TIMEOUT_6H, TIMEOUT_6H, 312.64, 1351.49, 0.21, 1664.34),
}

# Table 2: strategy states holistic / decomposed (per robot), ROS messages holistic / decomposed
PAPER_TABLE2: dict[tuple[int, int, int], tuple[int, str, int, int]] = {
    (9, 2, 2): (10704291, "2664 * 2", 15, 19),
    (16, 1, 2): (3435704, "8432", 35, 39),
    (16, 2, 2): (72938223, "8432 * 2", 20, 24),
    (16, 2, 4): (72938223, "8432 * 2", 40, 48),
    (16, 2, 6): (72938223, "8432 * 2", 55, 67),
}

# Table 3 (Gazebo): steps, ROS messages, simulation time (s)
PAPER_TABLE3: dict[tuple[int, int, int], tuple[int, int, float]] = {
    (9, 2, 2): (3, 19, 20.53), (16, 1, 2): (7, 39, 98.21), (16, 2, 2): (4, 24, 34.78),
    (16, 2, 4): (8, 48, 85.67), (16, 2, 6): (11, 67, 110.24), (16, 3, 6): (8, 52, 75.27),
    (16, 4, 6): (7, 47, 60.02), (16, 4, 8): (10, 66, 82.86), (25, 2, 4): (12, 68, 104.13),
    (25, 2, 6): (15, 87, 119.44), (25, 3, 9): (17, 103, 133.26), (25, 4, 12): (20, 124, 94.86),
    (25, 5, 15): (19, 125, 70.32),
}


def scenario_path(row: tuple[int, int, int], root: Path | None = None) -> Path:
    root = root or Path(__file__).resolve().parents[2] / "encodings" / "scenarios"
    return root / f"table1_{row[0]}_{row[1]}_{row[2]}.toml"


@dataclass(frozen=True)
class PaperOptions:
    rows: tuple[tuple[int, int, int], ...] = TABLE1_ROWS
    engines: tuple[str, ...] = ("explicit",)
    holistic_timeout: float = 600.0
    out: Path = Path("results")
    scenarios: Path | None = None
    seed: int = 0
    plots: bool = True
    executor: str = "local"
    # Table 3: run each validated design on a real roscore (when ROS 1 is installed)
    ros: bool = True
    ros_timeout: float = 120.0
    # Table 3 also deploys on simulated Turtlebot3s (driving time beside the paper's Gazebo)
    turtlebot: bool = True
    # robust robot contracts where the plain ones fail validation (Table 1 shows both)
    robust_fallback: bool = True
    # holistic: skip a row at least as large (cells, robots, targets) as one the engine
    # did not solve within the time-out -- one time-out per engine instead of ten
    skip_covered: bool = True


def _holistic(path: str, engine: str) -> dict[str, Any]:
    """Synthesize C_S of the scenario at ``path`` (runs in a child process)."""
    from mcsynth.synthesis.registry import get_engine
    from mcsynth.robots.contracts import system_contract
    from mcsynth.robots.scenario import load_scenario

    t0 = time.perf_counter()
    spec = system_contract(load_scenario(path)).to_spec()
    t_spec = time.perf_counter() - t0
    res = get_engine(engine).synthesize(spec, strategy=True)
    t_syn = time.perf_counter() - t0 - t_spec
    t1 = time.perf_counter()
    states = res.strategy.n_nodes if res.strategy is not None else None
    # holistic "code generation": the strategy as a transition table in C++
    codegen = float("nan")
    if res.strategy is not None:
        from mcsynth.codegen.mealy_cpp import emit_strategy_cpp
        from mcsynth.codegen.table import build_table
        from mcsynth.errors import McsynthError
        try:
            emit_strategy_cpp(build_table(res.strategy, "system"), "holistic", ["system"])
            codegen = time.perf_counter() - t1
        except McsynthError:
            # the table layout is the robots'; a holistic machine's codegen stays unmeasured
            pass
    return {"status": res.status.value, "spec_seconds": t_spec, "synthesis": t_syn,
            "strategy_states": states, "codegen": codegen,
            "game_states": res.stats.get("states")}


# a holistic run past this many GiB ends as MemoryError instead of swapping the shared machine
HOLISTIC_MEMORY_GIB = 8.0


def holistic_run(path: str | Path, engine: str, timeout: float,
                 memory_gib: float | None = HOLISTIC_MEMORY_GIB) -> dict[str, Any]:
    """Holistic C_S synthesis of the scenario at ``path``, isolated, with a time-out.

    ``run`` is ok / timeout / error (``error`` holds its first line);
    ``status`` the engine's verdict (realizable, unrealizable, unknown) when
    the run was ok, else ``run`` again; when ok, the synthesis fields of
    :func:`_holistic` and ``total``.
    """
    m: Measured = run_isolated(_holistic, str(path), engine, timeout=timeout,
                               memory_gib=memory_gib)
    out: dict[str, Any] = {"engine": engine, "run": m.status, "status": m.status,
                           "seconds": m.seconds}
    if m.status == "ok":
        out.update(m.value)
        out["total"] = m.value["spec_seconds"] + m.value["synthesis"] + (
            0.0 if m.value["codegen"] != m.value["codegen"] else m.value["codegen"])
    elif m.status == "error":
        out["error"] = m.error.splitlines()[0] if m.error else "error"
    return out


def warm_up(engines: Sequence[str]) -> None:
    """One tiny holistic synthesis per engine in this process, before any isolated run.

    The children of :func:`run_isolated` are forked from this process: with
    the engines' lazily imported modules already loaded they time the
    synthesis, not a second of imports.
    """
    from mcsynth.synthesis.registry import get_engine
    from mcsynth.robots.contracts import system_contract
    from mcsynth.robots.scenario import parse_scenario

    spec = system_contract(parse_scenario(
        'map = """\nA 1\n"""\n[robots]\nr1 = "A"\n[targets]\nT1 = "1"\n',
        default_name="warm_up")).to_spec()
    for eng in engines:
        try:
            get_engine(eng).synthesize(spec, strategy=True, timeout=30)
        except Exception:  # noqa: BLE001 -- a broken engine shows up in its own runs
            pass


def holistic_row(row: tuple[int, int, int], engine: str, timeout: float,
                 scenarios: Path | None = None) -> dict[str, Any]:
    """Holistic C_S synthesis of one row with one engine, isolated, with a time-out."""
    return holistic_run(scenario_path(row, scenarios), engine, timeout)


def _decomposed(row: tuple[int, int, int], scenarios: Path | None, executor: str,
                robust: bool) -> tuple[dict[str, Any], "FlowResult"]:
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import load_scenario

    t0 = time.perf_counter()
    scenario = load_scenario(scenario_path(row, scenarios))
    result = run_flow(scenario, FlowOptions(executor=executor, robust=robust))
    flow_total = time.perf_counter() - t0
    sec = dict(result.seconds)
    codegen = float("nan")
    if result.allocation is not None:
        from mcsynth.codegen.design import design_from_scenario
        from mcsynth.codegen.ros import generate_files
        t1 = time.perf_counter()
        design = design_from_scenario(scenario, result.machines, result.allocation.robots)
        generate_files(design)
        codegen = time.perf_counter() - t1
    states = [m.n_nodes for m in result.machines.values()]
    val = result.validation
    return {
        "verdict": result.verdict,
        "robust": robust,
        "synthesis": sec.get("synthesis", float("nan")),
        "validation": sec.get("validate", float("nan")),
        "codegen": codegen,
        "total": flow_total + (0.0 if codegen != codegen else codegen),
        "strategy_states": " + ".join(str(s) for s in states),
        "max_states": max(states) if states else None,
        "initial_conditions": getattr(val, "initial_conditions", None),
        "allocations_tried": len(result.tried),
        "seconds": sec,
    }, result


def decomposed_row(row: tuple[int, int, int], scenarios: Path | None = None,
                   executor: str = "local", robust: bool = False) -> dict[str, Any]:
    """The decomposed flow of one row, in this process, with code generation.

    ``executor`` runs the validation step (see :mod:`mcsynth.parallel`);
    ``robust`` selects the robust robot contracts.
    """
    return _decomposed(row, scenarios, executor, robust)[0]


TABLE3_COLUMNS: tuple[tuple[str, str], ...] = (
    ("cells", "Blocks"), ("robots", "Robots"), ("targets", "Targets"),
    ("contracts", "robot contracts"), ("steps", "steps"), ("rounds", "rounds"),
    ("messages", "ROS messages"), ("model_messages", "paper's model (5/step + 2/target)"),
    ("mission_s", "mission (s)"), ("launch_s", "roslaunch wall (s)"),
    ("tb_driving_s", "Turtlebot3 driving, simulated (s)"), ("tb_launch_s", "Turtlebot3 wall (s)"),
    ("build_s", "build (s)"),
    ("sim_steps", "simulator steps"), ("agrees", "ROS = simulator"),
    ("paper_steps", "paper steps"), ("paper_messages", "paper messages"),
    ("paper_time", "paper Gazebo time (s)"), ("status", "status"),
)


def ros_row(row: tuple[int, int, int], result: "FlowResult", ws: Path | None, *,
            timeout: float = 120.0, turtlebot: bool = True) -> dict[str, Any]:
    """Table 3 for one row: the validated ``result`` simulated, and run on ROS into ``ws``.

    ``ws`` None: no ROS run (the simulated steps only).  A failed build or
    mission is reported in ``status``, not raised.
    """
    from mcsynth.codegen.design import design_from_scenario
    from mcsynth.errors import McsynthError
    from mcsynth.flow.simulate import run_trace

    p = PAPER_TABLE3[row]
    out: dict[str, Any] = {"cells": row[0], "robots": row[1], "targets": row[2],
                           "contracts": "robust" if result.options.robust else "plain",
                           "paper_steps": p[0], "paper_messages": p[1], "paper_time": p[2]}
    if result.allocation is None or result.verdict != "validated":
        out.update(contracts="–", status="no validated design")
        return out
    alloc = result.allocation
    design = design_from_scenario(result.scenario, result.machines, alloc.robots)
    trace = run_trace(result.system(alloc), [r.initial for r in design.robots], horizon=10_000)
    cells = trace.cells.tolist()
    out["sim_steps"] = sum(a != b for k in range(len(cells) - 1)
                           for a, b in zip(cells[k], cells[k + 1]))
    out["sim_rounds"] = len(cells) - 1
    if ws is None:
        out["status"] = "simulated only"
        return out
    from mcsynth.bench.codegen_bench import ros_mission
    try:
        m = ros_mission(design, ws, timeout=timeout, turtlebot=turtlebot)
    except (RuntimeError, OSError, McsynthError) as e:
        out["status"] = "ROS run failed: " + (str(e).splitlines() or ["?"])[0][:80]
        return out
    out.update(steps=m.moves, rounds=m.rounds, messages=m.messages,
               model_messages=5 * m.moves + 2 * design.n_targets,
               mission_s=m.mission_s, launch_s=m.launch_s, build_s=m.build_s,
               agrees="yes" if [list(x) for x in m.positions] == cells else "NO",
               status="completed" if m.completed else "mission incomplete")
    if turtlebot:
        out.update(tb_driving_s=m.tb_driving_s, tb_launch_s=m.tb_launch_s)
        if not m.tb_completed:
            out["status"] += "; Turtlebot3 run incomplete or off the lock-step cells"
    return out


def _fmt_status(d: dict[str, Any], key: str) -> Any:
    if d.get("status") == "timeout":
        return "time-out"
    if d.get("status") == "error":
        return "error"
    return d.get(key)


def _covers(a: tuple[int, int, int], b: tuple[int, int, int]) -> bool:
    """Row ``a`` is at least as large as row ``b`` in cells, robots and targets."""
    return all(x >= y for x, y in zip(a, b))


def _ros_note(opts: PaperOptions) -> str | None:
    """Why Table 3 runs no ROS mission, or None when it does."""
    from mcsynth.codegen.rosrun import ros_available
    if not opts.ros:
        return "ROS missions not run (`--no-ros`): the steps below are the flow's simulation."
    if not ros_available():
        return ("ROS 1 is not installed here (`catkin_make`, `roscore` or Debian's "
                "`/usr/bin/python3` not found): no mission was run; the steps below are "
                "the flow's simulation. See shared/ROS.md for the install.")
    return None


def _ros_version() -> str:
    import subprocess
    try:
        r = subprocess.run(["dpkg-query", "-W", "-f", "${Version}", "python3-rospy"],
                           capture_output=True, text=True, timeout=10)
        return r.stdout.strip() if r.returncode == 0 else "unknown"
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"


def bench_paper(opts: PaperOptions, progress: Callable[[int, int, str], None] | None = None
                ) -> dict[str, Any]:
    """Run every requested row; write results/table1-3.md, their CSVs and table1.png."""
    # fail before hours of work, not after, when results cannot be written
    opts.out.mkdir(parents=True, exist_ok=True)
    write_atomic(opts.out / ".write-test", "")
    (opts.out / ".write-test").unlink()
    info = machine_info(seed=opts.seed)
    ros_note = _ros_note(opts)
    warm_up(opts.engines)
    rows: list[dict[str, Any]] = []
    rows3: list[dict[str, Any]] = []
    unsolved: dict[str, list[tuple[int, int, int]]] = {e: [] for e in opts.engines}
    n = len(opts.rows)
    # one catkin workspace for every row: later builds are incremental
    with tempfile.TemporaryDirectory(prefix="mcsynth-table3-") as tmp:
        ws = None if ros_note else Path(tmp) / "ws"
        for i, row in enumerate(opts.rows):
            label = f"{row[0]}/{row[1]}/{row[2]}"
            if progress:
                progress(i, n, label)
            dec, result = _decomposed(row, opts.scenarios, opts.executor, robust=False)
            entry: dict[str, Any] = {
                "cells": row[0], "robots": row[1], "targets": row[2],
                "dec_synthesis": dec["synthesis"], "dec_codegen": dec["codegen"],
                "dec_validation": dec["validation"], "dec_total": dec["total"],
                "dec_verdict": dec["verdict"], "dec_states": dec["strategy_states"],
                "initial_conditions": dec["initial_conditions"]}
            if dec["verdict"] != "validated" and opts.robust_fallback:
                rob, result = _decomposed(row, opts.scenarios, opts.executor, robust=True)
                entry.update(rob_total=rob["total"], rob_verdict=rob["verdict"],
                             rob_states=rob["strategy_states"],
                             rob_allocations=rob["allocations_tried"])
            paper = PAPER_TABLE1[row]
            entry.update({"paper_hol_total": paper[2], "paper_dec_total": paper[6]})
            for eng in opts.engines:
                block = next((b for b in unsolved[eng] if _covers(row, b)), None)
                if block is not None and opts.skip_covered:
                    entry[f"hol_{eng}_status"] = f"not run (≥ {block[0]}/{block[1]}/{block[2]})"
                    continue
                if progress:
                    progress(i, n, f"{label} {eng}")
                hol = holistic_row(row, eng, opts.holistic_timeout, opts.scenarios)
                if hol.get("status") not in ("realizable", "unrealizable"):
                    unsolved[eng].append(row)
                entry[f"hol_{eng}_synthesis"] = _fmt_status(hol, "synthesis")
                entry[f"hol_{eng}_total"] = _fmt_status(hol, "total")
                entry[f"hol_{eng}_states"] = _fmt_status(hol, "strategy_states")
                entry[f"hol_{eng}_status"] = hol.get("status")
                if hol.get("status") == "error":
                    entry[f"hol_{eng}_status"] = "error: " + str(hol.get("error", ""))[:40]
            entry["speedup_vs_paper"] = paper[6] / dec["total"] if dec["total"] else None
            rows.append(entry)
            if progress:
                progress(i, n, f"{label} ROS")
            rows3.append(ros_row(row, result, ws, timeout=opts.ros_timeout,
                                 turtlebot=opts.turtlebot))
            # what is measured so far, should the run be stopped before its end
            if i + 1 < n:
                note = f"{i + 1} of {n} rows"
                _write_tables(rows, opts, info, partial=note, rows3=rows3)
                _write_table3(rows3, info, ros_note, opts.out, partial=note,
                              turtlebot=opts.turtlebot)
    if progress:
        progress(n, n, "done")
    _write_tables(rows, opts, info, rows3=rows3)
    _write_table3(rows3, info, ros_note, opts.out, turtlebot=opts.turtlebot)
    if opts.plots:
        _plot(rows, opts, opts.out / "table1.png")
    return {"rows": rows, "table3": rows3, "info": info, "ros": ros_note or "ran"}


def _partial(note: str | None) -> str:
    return (f"**Partial: {note} so far; the run is still going or was stopped.**\n\n"
            if note else "")


def _write_tables(rows: Sequence[dict[str, Any]], opts: PaperOptions, info: dict[str, Any],
                  partial: str | None = None,
                  rows3: Sequence[dict[str, Any]] = ()) -> None:
    out = opts.out
    cols1: list[tuple[str, str]] = [("cells", "Blocks"), ("robots", "Robots"), ("targets", "Targets")]
    for eng in opts.engines:
        cols1 += [(f"hol_{eng}_total", f"holistic {eng} (s)"),
                  (f"hol_{eng}_status", f"holistic {eng} verdict")]
    cols1 += [("paper_hol_total", "paper holistic total (s)"),
              ("dec_synthesis", "decomposed synthesis (s)"), ("dec_codegen", "code generation (s)"),
              ("dec_validation", "validation (s)"), ("dec_total", "decomposed total (s)"),
              ("paper_dec_total", "paper decomposed total (s)"),
              ("speedup_vs_paper", "paper / ours"), ("dec_verdict", "validation"),
              ("rob_total", "robust C_R: total (s)"), ("rob_verdict", "robust C_R: validation")]
    text = ("# Table 1: holistic against decomposed synthesis\n\n" + _partial(partial)
            + provenance_header(info) +
            f"\nHolistic runs: one process each, time-out {opts.holistic_timeout:.0f} s "
            "(the paper's was 6 h, shown as inf)"
            + ("; a row at least as large in blocks, robots and targets as one an engine did "
               "not solve is not run (`not run (≥ row)`)" if opts.skip_covered else "")
            + ". Holistic time: C_S generation plus synthesis of a strategy. An unrealizable "
            "holistic C_S and a failing validation with the paper's (plain) robot contracts "
            "are the same answer reached two ways: with the robots C_S asks for, the mission "
            "cannot be guaranteed on that map. Where the plain contracts fail, the last two "
            "columns give the flow with the robust ones (robots that wait instead of "
            "assuming a free way; the default of `mcsynth flow`, whose `--paper` runs the "
            "plain ones), which Table 3 then runs. Both drop the paper's initial `stay` command, so a "
            "robot d cells from its first target reaches it at step d. Written by `mcsynth bench "
            "paper`.\n\n" + markdown_table(rows, cols1))
    write_atomic(out / "table1.md", text)
    write_csv(out / "table1.csv", rows, [k for k, _ in cols1]
              + [f"hol_{eng}_synthesis" for eng in opts.engines])
    rows2 = []
    msgs = {(t["cells"], t["robots"], t["targets"]): t.get("messages") for t in rows3}
    for r in rows:
        key = (r["cells"], r["robots"], r["targets"])
        p = PAPER_TABLE2.get(key)
        rows2.append({**r, "paper_hol_states": p[0] if p else None,
                      "paper_dec_states": p[1] if p else None,
                      "paper_hol_msgs": p[2] if p else None,
                      "paper_dec_msgs": p[3] if p else None,
                      "dec_msgs": msgs.get(key),
                      **{f"hol_{e}_states": r.get(f"hol_{e}_states") for e in opts.engines}})
    cols2: list[tuple[str, str]] = [("cells", "Blocks"), ("robots", "Robots"), ("targets", "Targets")]
    cols2 += [(f"hol_{e}_states", f"holistic states ({e})") for e in opts.engines]
    cols2 += [("paper_hol_states", "paper holistic states"), ("dec_states", "decomposed states"),
              ("paper_dec_states", "paper decomposed states"),
              ("rob_states", "decomposed states (robust C_R)"),
              ("dec_msgs", "ROS messages (decomposed, Table 3)"),
              ("paper_hol_msgs", "paper ROS messages holistic"),
              ("paper_dec_msgs", "paper ROS messages decomposed")]
    text2 = ("# Table 2: strategy sizes, holistic against decomposed\n\n" + _partial(partial)
             + provenance_header(info) +
             "\nStates of the minimized Mealy machines (decomposed: one per robot); the "
             "holistic machine is one for the whole system, so no ROS messages of ours stand "
             "beside the paper's holistic count. Our message counts are those of Table 3's "
             "missions (empty where none ran).\n\n" +
             markdown_table(rows2, cols2))
    write_atomic(out / "table2.md", text2)
    write_csv(out / "table2.csv", rows2, [k for k, _ in cols2])


def _write_table3(rows3: Sequence[dict[str, Any]], info: dict[str, Any], ros_note: str | None,
                  out: Path | None = None, partial: str | None = None,
                  turtlebot: bool = False) -> None:
    """``table3.md`` / ``table3.csv``: missions of the generated ROS code."""
    out = out or Path("results")
    ran = [r for r in rows3 if r.get("status") == "completed"]
    if ros_note:
        how = f"**{ros_note}**"
    else:
        how = (f"ROS 1 from Debian (rospy {_ros_version()}; no Gazebo is packaged, so no "
               "physics): each row's C++ packages built with `catkin_make` (one workspace "
               "for all rows, so later builds are incremental), then `system.launch` under "
               "a real roscore, recorded with rosbag. "
               f"{len(ran)} of {len(rows3)} missions completed.")
    text = ("# Table 3: the generated ROS code on a real ROS master\n\n" + _partial(partial)
            + provenance_header(info)
            + "\n" + how + "\n\n"
            "*steps*: cells moved, summed over the robots (the paper's steps: its message "
            "count, 5 per step + 2 per target, does not grow with the robot count); "
            "*rounds*: rounds of the lock-step system until the mission was complete; "
            "*ROS messages*: every message on the system's topics (world state, mission "
            "answer, per robot its inputs and outputs), beside the paper's own model applied "
            "to our steps; *mission*: first to last recorded message; *roslaunch wall*: the "
            "whole launch, node start-up included. The paper's time is Gazebo's simulated "
            "mission; the lock-step system has no motion, so its mission time is message "
            "latency only. "
            + ("*Turtlebot3 driving*: the same packages deployed with `turtlebot.launch` "
               "(Turtlebot3 Burger limits 0.22 m/s and 2.84 rad/s, 0.5 m cells, our unicycle "
               "simulator in place of Gazebo, which Debian does not package): simulated "
               "seconds of driving, per round the busiest robot, counted from odometry "
               "ticks; that is the figure to set beside the paper's time. It varies from run "
               "to run by tens of percent: the adapters steer on wall-clock time, so on a "
               "loaded machine they correct more. "
               if turtlebot else "")
            + "*robot contracts*: "
            "plain where the paper's contracts validate, robust otherwise (Table 1). "
            "*ROS = simulator*: the recorded positions equal the flow's simulation of the "
            "same initial condition, round for round. Our maps and allocations are ours "
            "(the paper gives only the three dimensions), so steps differ from the paper's.\n\n"
            + markdown_table(rows3, TABLE3_COLUMNS))
    write_atomic(out / "table3.md", text)
    write_csv(out / "table3.csv", rows3, [k for k, _ in TABLE3_COLUMNS] + ["sim_rounds"])


def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and v == v and v != math.inf else float("nan")


def _status(v: Any, status: Any) -> str:
    if status == "timeout":
        return "timeout"
    return "ok" if isinstance(v, (int, float)) and v == v and v != math.inf else "other"


def _to_valid(r: dict[str, Any]) -> float:
    """Seconds of the flow until a validated design: plain, plus robust where plain failed."""
    return _num(r["dec_total"]) + (_num(r["rob_total"]) if "rob_total" in r else 0.0)


def _plot(rows: Sequence[dict[str, Any]], opts: PaperOptions, path: Path) -> None:
    from matplotlib.ticker import MaxNLocator

    from mcsynth.bench.harness import draw_series, figure, save_png

    plt = figure()
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6))
    labels = [f"{r['cells']}/{r['robots']}/{r['targets']}" for r in rows]
    xs = list(range(len(rows)))
    ok = ["ok"] * len(rows)
    ax = axes[0]
    draw_series(ax, "mcsynth decomposed (plain C_R)", xs, [r["dec_total"] for r in rows], ok,
                None, "o-")
    if any("rob_total" in r for r in rows):
        draw_series(ax, "mcsynth decomposed until validated (robust C_R where plain fail)", xs,
                    [_to_valid(r) for r in rows], ok, None, "o:")
    for eng, style in zip(opts.engines, ("s--", "D--", "P--", "X--", "s-.")):
        draw_series(ax, f"mcsynth holistic ({eng})", xs,
                    [r.get(f"hol_{eng}_total") for r in rows],
                    [_status(r.get(f"hol_{eng}_total"), r.get(f"hol_{eng}_status")) for r in rows],
                    opts.holistic_timeout, style)
    draw_series(ax, "paper decomposed", xs, [r["paper_dec_total"] for r in rows], ok, None, "^:")
    draw_series(ax, "paper holistic (its 6 h time-outs left out)", xs,
                [r["paper_hol_total"] for r in rows],
                [_status(r["paper_hol_total"], None) for r in rows], None, "v:")
    ax.axhline(opts.holistic_timeout, color="grey", linewidth=0.6, linestyle=":")
    ax.set_yscale("log")
    ax.set_xticks(xs, labels, rotation=60, fontsize=7)
    ax.set_ylabel("seconds (log)")
    ax.set_title("time per row (blocks/robots/targets; \u25b3 holistic time-out)", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    # against robot count: per grid size the slowest row of each robot count
    ax = axes[1]
    for cells, style in ((16, "o-"), (25, "s-")):
        sub = [r for r in rows if r["cells"] == cells]
        ks = sorted({r["robots"] for r in sub})
        if not ks:
            continue
        dec = [max(_to_valid(r) for r in sub if r["robots"] == k) for k in ks]
        draw_series(ax, f"decomposed until validated, {cells} blocks", ks, dec,
                    ["ok"] * len(ks), None, style)
        for eng in opts.engines:
            vals, sts = [], []
            for k in ks:
                rk = [r for r in sub if r["robots"] == k]
                st = [_status(r.get(f"hol_{eng}_total"), r.get(f"hol_{eng}_status")) for r in rk]
                if "timeout" in st:
                    vals.append(opts.holistic_timeout)
                    sts.append("timeout")
                elif "ok" in st:   # the slowest row that ran
                    vals.append(max(_num(r.get(f"hol_{eng}_total")) for r, x in zip(rk, st)
                                    if x == "ok"))
                    sts.append("ok")
                else:
                    vals.append(float("nan"))
                    sts.append("other")
            draw_series(ax, f"holistic {eng}, {cells} blocks", ks, vals, sts,
                        opts.holistic_timeout, style.replace("-", "--"))
    ax.axhline(opts.holistic_timeout, color="grey", linewidth=0.6, linestyle=":")
    ax.set_yscale("log")
    ax.set_xlabel("robots")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("seconds (log)")
    ax.set_title("against robot count (slowest row; \u25b3 holistic time-out)", fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    fig.tight_layout()
    save_png(fig, path)
