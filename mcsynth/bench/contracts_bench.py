"""Benchmark of contract generation (issue 6, the flow's ``contracts`` step).

Times the generators of :mod:`mcsynth.robots.contracts` (C_S, every C_R,
C_E, C_M of Spellini et al., CODES+ISSS 2019, section 4), each of which
type-checks and classifies its clauses through
:func:`mcsynth.logic.typecheck.build_contract`.  The whole flow's targets
(25 cells / 5 robots / 15 targets under 1 s, 20x20 / 10 robots / 30
targets under 30 s) leave contract generation a small share of them.

The machine the team shares is loaded, so absolute seconds drift: times are
CPU seconds of the generating process, and what a result claims is a
*ratio* measured in one run: with ``--baseline DIR``
(an older checkout, e.g. ``git archive <commit> mcsynth | tar -x -C DIR``)
every scenario is timed alternately with that code and with this one, each
in a fresh process, and the row gives both medians and their ratio.  The
measurement only uses the generators' public functions, so any checkout
that has them can be the baseline.

Run with ``python -m mcsynth.bench.contracts_bench [-o results/] [--baseline DIR
--label TEXT] [--clock process_time --clock perf_counter] [SCENARIO ...]``;
results go to ``contracts_bench.csv`` and ``contracts_bench.md`` (atomically).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any, Sequence

from mcsynth.bench.harness import machine_info, provenance_header, write_atomic, write_csv

__all__ = ["time_contracts", "bench_contracts", "run_all", "main", "DEFAULT_SCENARIOS"]

_ROOT = Path(__file__).resolve().parent.parent.parent
SCENARIOS = _ROOT / "encodings" / "scenarios"
DEFAULT_SCENARIOS = ("table1_25_5_15.toml", "large_10x10_10_30.toml", "large_20x20_10_30.toml")
PARTS = ("C_S", "C_R", "C_E", "C_M")

# the measurement, as a program: it runs against whichever mcsynth is first on
# sys.path (this checkout or a baseline), using the generators' public API only
_PROGRAM = r"""
import json, sys, time
from mcsynth.robots.scenario import load_scenario
from mcsynth.robots import contracts as C
s = load_scenario(sys.argv[1])
clock = getattr(time, sys.argv[2])
out = {}
t = clock()
C.system_contract(s)
out["C_S"] = clock() - t
t = clock()
for r in s.robot_names:
    C.robot_contract(s, r)
out["C_R"] = clock() - t
t = clock()
C.environment_contract(s)
out["C_E"] = clock() - t
t = clock()
c = C.mission_contract(s)
out["C_M"] = clock() - t
sys.stdout.write(json.dumps(out) + "\n")
"""


def time_contracts(path: str | Path, *, root: str | Path | None = None,
                   timeout: float = 900.0, clock: str = "process_time") -> dict[str, float]:
    """Seconds per part (``C_S``, ``C_R`` = all robots, ``C_E``, ``C_M``) in a fresh process.

    ``root``: the checkout whose ``mcsynth`` is measured (default: this one).
    ``clock``: a :mod:`time` function name; the default counts CPU seconds,
    which the other processes on a shared machine disturb far less than
    wall-clock seconds (``"perf_counter"``).
    """
    root = Path(root) if root is not None else _ROOT
    env = dict(os.environ, PYTHONPATH=str(root))
    proc = subprocess.run([sys.executable, "-c", _PROGRAM, str(Path(path).resolve()), clock],
                          cwd=root, env=env, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"contract generation failed under {root}: "
                           f"{proc.stderr.strip().splitlines()[-1:]}")
    times: dict[str, float] = json.loads(proc.stdout.strip().splitlines()[-1])
    times["total"] = sum(times[p] for p in PARTS)
    return times


def bench_contracts(path: str | Path, *, reps: int = 3, baseline: str | Path | None = None,
                    timeout: float = 900.0, clock: str = "process_time") -> dict[str, Any]:
    """One scenario: median seconds per part over ``reps`` runs, and against ``baseline``.

    With a baseline the runs alternate (baseline, this, baseline, ...) so both
    see the same load; ``speedup`` is the baseline's median total over ours.
    """
    from mcsynth.robots.contracts import all_contracts
    from mcsynth.robots.scenario import load_scenario

    s = load_scenario(path)
    clauses = sum(len(c.assumptions) + len(c.guarantees) for c in all_contracts(s).values())
    ours: list[dict[str, float]] = []
    base: list[dict[str, float]] = []
    for _ in range(reps):
        if baseline is not None:
            base.append(time_contracts(path, root=baseline, timeout=timeout, clock=clock))
        ours.append(time_contracts(path, timeout=timeout, clock=clock))
    g = s.grid
    row: dict[str, Any] = {"bench": "contracts", "scenario": s.name, "cells": g.ncells,
                           "robots": len(s.robots), "targets": len(s.targets),
                           "clauses": clauses, "reps": reps, "clock": clock}
    for key in PARTS + ("total",):
        row[f"{key}_s"] = round(statistics.median(t[key] for t in ours), 4)
    if base:
        for key in PARTS + ("total",):
            row[f"base_{key}_s"] = round(statistics.median(t[key] for t in base), 4)
        row["speedup"] = round(row["base_total_s"] / max(row["total_s"], 1e-9), 1)
    return row


def _markdown(rows: Sequence[dict[str, Any]], keys: Sequence[str], baseline: str | None) -> str:
    lines = ["# mcsynth contract generation benchmark (issue 6)", "",
             provenance_header(machine_info(_ROOT)), ""]
    if baseline:
        lines += [f"Baseline: `{baseline}`; medians of alternating fresh-process runs, "
                  "`speedup` = baseline total / this total.", ""]
    lines += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for row in rows:
        lines.append("| " + " | ".join(str(row.get(k, "")) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def run_all(out_dir: str | Path | None = None, *, scenarios: Sequence[str] = DEFAULT_SCENARIOS,
            reps: int = 3, baseline: str | Path | None = None,
            clocks: Sequence[str] = ("process_time",),
            baseline_label: str | None = None) -> list[dict[str, Any]]:
    """Every scenario of ``scenarios`` under every clock; with ``out_dir`` also the tables."""
    rows = [bench_contracts(SCENARIOS / name if not Path(name).exists() else name,
                            reps=reps, baseline=baseline, clock=clock)
            for clock in clocks for name in scenarios]
    if out_dir is not None:
        d = Path(out_dir)
        keys: list[str] = []
        for row in rows:
            keys += [k for k in row if k not in keys]
        write_csv(d / "contracts_bench.csv", rows, keys)
        write_atomic(d / "contracts_bench.md",
                     _markdown(rows, keys, baseline_label or (str(baseline) if baseline else None)))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("-o", "--output", default="results",
                    help="folder for contracts_bench.csv / .md (default: results)")
    ap.add_argument("--baseline", default=None,
                    help="an older checkout (folder holding mcsynth/) to compare with")
    ap.add_argument("--label", default=None, help="how the results name the baseline")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--clock", action="append", choices=("process_time", "perf_counter"),
                    help="CPU seconds (process_time, the default) and/or wall seconds")
    ap.add_argument("scenarios", nargs="*", default=list(DEFAULT_SCENARIOS))
    args = ap.parse_args(argv)
    run_all(args.output, scenarios=args.scenarios, reps=args.reps, baseline=args.baseline,
            clocks=args.clock or ("process_time",), baseline_label=args.label)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
