"""``mcsynth bench paper``: the paper's Tables 1-3, holistic against decomposed.

For every row of Table 1 of Spellini et al. (CODES+ISSS 2019) -- grids of
9, 16 and 25 cells, 1 to 5 robots, 2 to 15 targets, the scenarios
``encodings/scenarios/table1_<cells>_<robots>_<targets>.toml`` -- this
measures, in one run on one machine:

* holistic: synthesis of the system contract C_S as ONE GR(1) game, per
  engine, each in its own process with a time-out (the paper's
  "non-decomposed" columns);
* decomposed: the flow of :mod:`mcsynth.flow.pipeline` (synthesis of every
  C_R, simulation, allocation, validation) plus ROS code generation.

The paper's own figures stand beside ours (they are data from its
Tables 1-3, quoted, not results of this program).  Ratios are taken
within this run only.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from mcsynth.bench.harness import (
    Measured, machine_info, markdown_table, provenance_header, run_isolated, write_atomic,
    write_csv,
)

__all__ = ["PAPER_TABLE1", "PAPER_TABLE2", "PAPER_TABLE3", "TABLE1_ROWS", "scenario_path",
           "holistic_row", "decomposed_row", "bench_paper", "PaperOptions"]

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


def _holistic(path: str, engine: str) -> dict[str, Any]:
    """Synthesize C_S of the scenario at ``path`` (runs in a child process)."""
    from mcsynth.engines import get_engine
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


def holistic_row(row: tuple[int, int, int], engine: str, timeout: float,
                 scenarios: Path | None = None) -> dict[str, Any]:
    """Holistic C_S synthesis of one row with one engine, isolated, with a time-out."""
    m: Measured = run_isolated(_holistic, str(scenario_path(row, scenarios)), engine,
                               timeout=timeout)
    out: dict[str, Any] = {"engine": engine, "status": m.status}
    if m.status == "ok":
        out.update(m.value)
        out["total"] = m.value["spec_seconds"] + m.value["synthesis"] + (
            0.0 if m.value["codegen"] != m.value["codegen"] else m.value["codegen"])
    elif m.status == "error":
        out["error"] = m.error.splitlines()[0] if m.error else "error"
    return out


def decomposed_row(row: tuple[int, int, int], scenarios: Path | None = None,
                   executor: str = "local") -> dict[str, Any]:
    """The decomposed flow of one row, in this process, with code generation.

    ``executor`` runs the validation step (see :mod:`mcsynth.parallel`).
    """
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import load_scenario

    t0 = time.perf_counter()
    scenario = load_scenario(scenario_path(row, scenarios))
    result = run_flow(scenario, FlowOptions(executor=executor))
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
        "synthesis": sec.get("synthesis", float("nan")),
        "validation": sec.get("validate", float("nan")),
        "codegen": codegen,
        "total": flow_total + (0.0 if codegen != codegen else codegen),
        "strategy_states": " + ".join(str(s) for s in states),
        "max_states": max(states) if states else None,
        "initial_conditions": getattr(val, "initial_conditions", None),
        "seconds": sec,
    }


def _fmt_status(d: dict[str, Any], key: str) -> Any:
    if d.get("status") == "timeout":
        return "time-out"
    if d.get("status") == "error":
        return "error"
    return d.get(key)


def bench_paper(opts: PaperOptions, progress: Callable[[int, int, str], None] | None = None
                ) -> dict[str, Any]:
    """Run every requested row; write results/table1.md, table2.md and their CSVs."""
    # fail before hours of work, not after, when results cannot be written
    opts.out.mkdir(parents=True, exist_ok=True)
    write_atomic(opts.out / ".write-test", "")
    (opts.out / ".write-test").unlink()
    info = machine_info()
    rows: list[dict[str, Any]] = []
    n = len(opts.rows)
    for i, row in enumerate(opts.rows):
        if progress:
            progress(i, n, f"{row[0]}/{row[1]}/{row[2]}")
        dec = decomposed_row(row, opts.scenarios, opts.executor)
        entry: dict[str, Any] = {"cells": row[0], "robots": row[1], "targets": row[2],
                                 "dec_synthesis": dec["synthesis"], "dec_codegen": dec["codegen"],
                                 "dec_validation": dec["validation"], "dec_total": dec["total"],
                                 "dec_verdict": dec["verdict"],
                                 "dec_states": dec["strategy_states"],
                                 "initial_conditions": dec["initial_conditions"]}
        paper = PAPER_TABLE1[row]
        entry.update({"paper_hol_total": paper[2], "paper_dec_total": paper[6]})
        for eng in opts.engines:
            hol = holistic_row(row, eng, opts.holistic_timeout, opts.scenarios)
            entry[f"hol_{eng}_synthesis"] = _fmt_status(hol, "synthesis")
            entry[f"hol_{eng}_total"] = _fmt_status(hol, "total")
            entry[f"hol_{eng}_states"] = _fmt_status(hol, "strategy_states")
            entry[f"hol_{eng}_status"] = hol.get("status")
            if hol.get("status") == "error":
                entry[f"hol_{eng}_status"] = "error: " + str(hol.get("error", ""))[:40]
        entry["speedup_vs_paper"] = paper[6] / dec["total"] if dec["total"] else None
        rows.append(entry)
    if progress:
        progress(n, n, "done")
    _write_tables(rows, opts, info)
    return {"rows": rows, "info": info}


def _write_tables(rows: Sequence[dict[str, Any]], opts: PaperOptions, info: dict[str, Any]) -> None:
    out = opts.out
    cols1: list[tuple[str, str]] = [("cells", "Blocks"), ("robots", "Robots"), ("targets", "Targets")]
    for eng in opts.engines:
        cols1 += [(f"hol_{eng}_synthesis", f"holistic {eng} synthesis (s)"),
                  (f"hol_{eng}_total", f"holistic {eng} total (s)"),
                  (f"hol_{eng}_status", f"holistic {eng} verdict")]
    cols1 += [("paper_hol_total", "paper holistic total (s)"),
              ("dec_synthesis", "decomposed synthesis (s)"), ("dec_codegen", "code generation (s)"),
              ("dec_validation", "validation (s)"), ("dec_total", "decomposed total (s)"),
              ("paper_dec_total", "paper decomposed total (s)"),
              ("speedup_vs_paper", "paper / ours"), ("dec_verdict", "validation")]
    text = ("# Table 1: holistic against decomposed synthesis\n\n" + provenance_header(info) +
            f"\nHolistic runs: one process each, time-out {opts.holistic_timeout:.0f} s "
            "(the paper's was 6 h, shown as inf). An unrealizable holistic C_S and a "
            "decomposed validation that fails are the same answer reached two ways: the "
            "mission cannot be guaranteed on that map. Written by `mcsynth bench paper`.\n\n" +
            markdown_table(rows, cols1))
    write_atomic(out / "table1.md", text)
    write_csv(out / "table1.csv", rows, [k for k, _ in cols1])
    rows2 = []
    for r in rows:
        key = (r["cells"], r["robots"], r["targets"])
        p = PAPER_TABLE2.get(key)
        rows2.append({**r, "paper_hol_states": p[0] if p else None,
                      "paper_dec_states": p[1] if p else None,
                      **{f"hol_{e}_states": r.get(f"hol_{e}_states") for e in opts.engines}})
    cols2: list[tuple[str, str]] = [("cells", "Blocks"), ("robots", "Robots"), ("targets", "Targets")]
    cols2 += [(f"hol_{e}_states", f"holistic states ({e})") for e in opts.engines]
    cols2 += [("paper_hol_states", "paper holistic states"), ("dec_states", "decomposed states"),
              ("paper_dec_states", "paper decomposed states")]
    text2 = ("# Table 2: strategy sizes, holistic against decomposed\n\n" + provenance_header(info) +
             "\nStates of the minimized Mealy machines (decomposed: one per robot).\n\n" +
             markdown_table(rows2, cols2))
    write_atomic(out / "table2.md", text2)
    write_csv(out / "table2.csv", rows2, [k for k, _ in cols2])
    if opts.plots:
        _plot(rows, opts, out / "table1.png")


def _plot(rows: Sequence[dict[str, Any]], opts: PaperOptions, path: Path) -> None:
    import io

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    labels = [f"{r['cells']}/{r['robots']}/{r['targets']}" for r in rows]
    xs = list(range(len(rows)))

    def num(v: Any) -> float:
        return float(v) if isinstance(v, (int, float)) and v == v else float("nan")

    ax = axes[0]
    ax.plot(xs, [num(r["dec_total"]) for r in rows], "o-", label="mcsynth decomposed")
    for eng in opts.engines:
        ax.plot(xs, [num(r.get(f"hol_{eng}_total")) for r in rows], "s--", label=f"mcsynth holistic ({eng})")
    ax.plot(xs, [num(r["paper_dec_total"]) for r in rows], "^:", label="paper decomposed")
    ax.plot(xs, [num(r["paper_hol_total"]) if r["paper_hol_total"] != math.inf else float("nan")
                 for r in rows], "v:", label="paper holistic")
    ax.set_yscale("log")
    ax.set_xticks(xs, labels, rotation=60, fontsize=7)
    ax.set_ylabel("seconds (log)")
    ax.set_title("time per row (blocks/robots/targets)")
    ax.legend(fontsize=7)
    ax = axes[1]
    by_robots: dict[int, list[float]] = {}
    for r in rows:
        by_robots.setdefault(r["robots"], []).append(num(r["dec_total"]))
    ks = sorted(by_robots)
    ax.plot(ks, [max(by_robots[k]) for k in ks], "o-", label="mcsynth decomposed (max)")
    ax.set_yscale("log")
    ax.set_xlabel("robots")
    ax.set_ylabel("seconds (log)")
    ax.set_title("decomposed flow against robot count")
    ax.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    write_atomic(path, buf.getvalue())
