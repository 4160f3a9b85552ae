"""Timing of ``mcsynth check``: every obligation of a system file, and the paper's decomposition.

:func:`time_checks` parses a system file (or takes a module) and times each
``check`` statement, reporting per statement the seconds, the number of
model-checking queries and the verdicts of its obligations.
:func:`paper_system` builds the system module of a scenario (C_S, C_R per
robot, C_E, C_M and the checks of :mod:`mcsynth.robots.system`).

The benchmark of issue 4 (:func:`run_all`, ``python -m
mcsynth.bench.check_bench [-o results/] [--baseline DIR --label TEXT]``)
measures, per scenario, in fresh processes:

* ``paper``: the 30 trace-set obligations the system file used to state for
  the 25-cell / 5-robot decomposition -- compatibility of every part and the
  paper's relations (C_S <= each part, the composition refines C_S; all
  FAIL, :func:`mcsynth.robots.system.paper_relations`) -- the target being
  "under 2 s";
* ``system``: every check of the generated system file except consistency
  (compatibility of the parts and of their composition);
* ``consistency``: each ``check consistent`` of the generated file, with
  its verdict and engine (synthesis, timed apart; not run on the baseline,
  whose explicit engine gives up on C_E and C_M after tens of seconds).
  Its ``wall_s`` is the number to read: the bdd engine runs in a forked
  process whose CPU time ``checks_cpu_s`` does not include.  C_E (no
  system goals) is decided by the controlled-invariant proof of
  :mod:`mcsynth.checking.invariant` (engine ``invariant``).

The number the issue asks about is ``total_cpu_s`` of the ``paper`` row of
table1_25_5_15: parsing plus every obligation, in one fresh process.

The machine is shared and loaded, so absolute seconds drift: times are CPU
seconds of the measuring process, and with ``--baseline DIR`` (an older
checkout, e.g. ``git archive <commit> mcsynth | tar -x -C DIR``) each file
is checked alternately by that code and by this one, on the same file, so
the claimed number is the ratio of medians measured in one run.  Results go
to ``check_bench.csv`` and ``check_bench.md`` (atomically).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from mcsynth.checking.obligations import Options, check_decl
from mcsynth.logic.spec import Module

__all__ = ["CheckTiming", "time_checks", "paper_system", "bench_files", "measure", "run_all", "write_tables",
           "main", "DEFAULT_SCENARIOS"]


@dataclass(frozen=True)
class CheckTiming:
    """One ``check`` statement: what it was, how long it took, what it gave."""

    index: int
    kind: str
    text: str
    seconds: float
    queries: int
    verdicts: tuple[tuple[str, str], ...]

    def row(self) -> dict[str, Any]:
        return {"index": self.index, "kind": self.kind, "check": self.text,
                "seconds": round(self.seconds, 4), "queries": self.queries,
                "verdicts": " ".join(f"{i}={v}" for i, v in self.verdicts)}


def paper_system(scenario_path: str | Path, **kw: Any) -> Module:
    """The system module of a scenario file (contracts and the paper's relations)."""
    from mcsynth.robots.scenario import load_scenario
    from mcsynth.robots.system import system_module
    return system_module(load_scenario(str(scenario_path)), **kw)


def time_checks(source: str | Path | Module, opts: Options = Options(), *,
                consistency: bool = True) -> tuple[list[CheckTiming], float]:
    """Time every check of a system file; returns the per-check rows and the total seconds."""
    if isinstance(source, Module):
        module = source
    else:
        from mcsynth.logic.parser import parse_file
        module = parse_file(source)
    from mcsynth.logic.printer import format_contract_expr
    # as the CLI does: the module's objects are permanent for the collector
    gc.freeze()
    rows: list[CheckTiming] = []
    total = 0.0
    for i, d in enumerate(module.checks):
        if d.kind == "consistent" and not consistency:
            continue
        t0 = time.perf_counter()
        obs = check_decl(d, module, opts)
        dt = time.perf_counter() - t0
        total += dt
        text = (" <= ".join(format_contract_expr(a) for a in d.args) if d.kind == "refines"
                else f"{d.kind} {format_contract_expr(d.args[0])}")
        queries = max((int(o.evidence.get("queries", 0)) for o in obs), default=0)
        rows.append(CheckTiming(i, d.kind, text, dt, queries,
                                tuple((o.id, o.verdict) for o in obs)))
    return rows, total


# ---------------------------------------------------------------------------
# the issue-4 benchmark: fresh processes, this checkout against a baseline

_ROOT = Path(__file__).resolve().parent.parent.parent
SCENARIOS = _ROOT / "encodings" / "scenarios"
DEFAULT_SCENARIOS = ("table1_25_5_15.toml", "paper_fig2.toml")

# parse and check a file with whichever mcsynth is first on sys.path, through
# the API every checkout has (parse_file, check_decl); consistency apart
_PROGRAM = r"""
import gc, json, sys, time
from mcsynth.logic.parser import parse_file
from mcsynth.checking.obligations import Options, check_decl
want = sys.argv[2]
t = time.process_time()
m = parse_file(sys.argv[1])
parse_s = time.process_time() - t
gc.freeze()
rows, total, verdicts = [], 0.0, []
for d in m.checks:
    if (d.kind == "consistent") != (want == "consistency"):
        continue
    if want == "consistency" and d.args[0].__class__.__name__ != "ContractRef":
        continue
    t, w = time.process_time(), time.perf_counter()
    obs = check_decl(d, m, Options(timeout=float(sys.argv[3])))
    dt = time.process_time() - t
    total += dt
    verdicts += [o.verdict for o in obs]
    rows.append({"what": getattr(d.args[0], "name", "?"), "seconds": dt,
                 "wall": time.perf_counter() - w,
                 "verdict": " ".join(o.verdict for o in obs),
                 "engine": str(obs[0].evidence.get("engine", "")) if obs else ""})
sys.stdout.write(json.dumps({"parse_s": parse_s, "checks_s": total, "rows": rows,
                             "obligations": len(verdicts),
                             "verdicts": {v: verdicts.count(v) for v in set(verdicts)}}) + "\n")
"""


def bench_files(scenario: str | Path, out_dir: str | Path) -> dict[str, Path]:
    """Write the ``paper`` and ``system`` files of a scenario (module docstring)."""
    from mcsynth.logic.printer import format_module
    from mcsynth.logic.spec import CheckDecl, ContractRef, Module
    from mcsynth.robots.contracts import all_contracts
    from mcsynth.robots.scenario import load_scenario
    from mcsynth.robots.system import paper_relations, system_text
    s = load_scenario(str(scenario))
    cons = all_contracts(s)
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    compat = tuple(CheckDecl("compatible", (ContractRef(n),)) for n in cons)
    paper = Module(tuple(cons.values()),
                   compat + tuple(r.check for r in paper_relations(s, cons)))
    from mcsynth.text import file_slug
    stem = file_slug(s.name)   # the name is free text: never a path
    files = {"paper": d / f"{stem}_paper.mcs", "system": d / f"{stem}_system.mcs"}
    files["paper"].write_text(format_module(paper))
    files["system"].write_text(system_text(s, cons))
    return files


def measure(path: str | Path, want: str, *, root: str | Path | None = None,
            budget: float = 60.0, timeout: float = 1800.0) -> dict[str, Any]:
    """Check ``path`` in a fresh process under ``root``'s mcsynth (default: this one).

    ``want``: ``checks`` (all but consistency) or ``consistency``.
    """
    root = Path(root) if root is not None else _ROOT
    env = dict(os.environ, PYTHONPATH=str(root))
    proc = subprocess.run([sys.executable, "-c", _PROGRAM, str(Path(path).resolve()), want,
                           str(budget)], cwd=root, env=env, capture_output=True, text=True,
                          timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"check failed under {root}: "
                           f"{proc.stderr.strip().splitlines()[-1:]}")
    out: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def _verdicts(v: dict[str, int]) -> str:
    return " ".join(f"{k}={v[k]}" for k in sorted(v))


def _summary(r: dict[str, Any]) -> str:
    what = {"paper": "the paper's relations and the parts' compatibility",
            "system": "the generated system file (without consistency)"}[r["file"]]
    base = (f"; baseline {r['base_checks_cpu_s']} s + parsing {r['base_parse_cpu_s']} s = "
            f"{r['base_total_cpu_s']} s ({r['base_verdicts']}), speedup "
            f"{r['speedup']}x" if "speedup" in r else "")
    return (f"- **{r['scenario']}**, {what}: {r['obligations']} obligations "
            f"({r['verdicts']}) in {r['checks_cpu_s']} CPU s + parsing {r['parse_cpu_s']} s "
            f"= **{r['total_cpu_s']} s**{base}.")


def write_tables(rows: Sequence[dict[str, Any]], out_dir: str | Path, label: str | None,
                 note: str | None = None) -> None:
    """``check_bench.csv`` and ``check_bench.md`` of :func:`run_all`'s rows."""
    from mcsynth.bench.harness import machine_info, provenance_header, write_atomic, write_csv
    d = Path(out_dir)
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    write_csv(d / "check_bench.csv", rows, keys)
    lines = ["# mcsynth check benchmark (issue 4)", "",
             provenance_header(machine_info(_ROOT)), ""]
    if label:
        lines += [f"Baseline: {label}; CPU seconds, medians of alternating fresh-process "
                  "runs on the same file; `speedup` = baseline total (parse + checks) / this "
                  "total.", ""]
    lines += [_summary(r) for r in rows if r.get("file") in ("paper", "system")]
    lines += ["", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(str(r.get(k, "")) for k in keys) + " |" for r in rows]
    if note:
        lines += ["", note.strip()]
    write_atomic(d / "check_bench.md", "\n".join(lines) + "\n")


def run_all(out_dir: str | Path | None = None, *, scenarios: Sequence[str] = DEFAULT_SCENARIOS,
            reps: int = 3, baseline: str | Path | None = None,
            baseline_label: str | None = None, budget: float = 60.0,
            consistency: bool = True, note: str | None = None) -> list[dict[str, Any]]:
    """Every scenario: the ``paper`` and ``system`` files, ours against ``baseline``."""
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="mcsynth-check-bench-") as tmp:
        for name in scenarios:
            path = SCENARIOS / name if not Path(name).exists() else Path(name)
            files = bench_files(path, tmp)
            for kind, f in files.items():
                ours: list[dict[str, Any]] = []
                base: list[dict[str, Any]] = []
                for _ in range(reps):
                    if baseline is not None:
                        base.append(measure(f, "checks", root=baseline, budget=budget))
                    ours.append(measure(f, "checks", budget=budget))
                row: dict[str, Any] = {
                    "scenario": path.stem, "file": kind, "obligations": ours[0]["obligations"],
                    "verdicts": _verdicts(ours[0]["verdicts"]), "reps": reps,
                    "checks_cpu_s": round(statistics.median(r["checks_s"] for r in ours), 3),
                    "parse_cpu_s": round(statistics.median(r["parse_s"] for r in ours), 3),
                    "total_cpu_s": round(statistics.median(r["checks_s"] + r["parse_s"]
                                                           for r in ours), 3)}
                if base:
                    row["base_verdicts"] = _verdicts(base[0]["verdicts"])
                    row["base_checks_cpu_s"] = round(
                        statistics.median(r["checks_s"] for r in base), 3)
                    row["base_parse_cpu_s"] = round(
                        statistics.median(r["parse_s"] for r in base), 3)
                    row["base_total_cpu_s"] = round(
                        statistics.median(r["checks_s"] + r["parse_s"] for r in base), 3)
                    row["speedup"] = round(row["base_total_cpu_s"]
                                           / max(row["total_cpu_s"], 1e-9), 2)
                rows.append(row)
            if consistency:
                got = measure(files["system"], "consistency", budget=budget)
                for r in got["rows"]:
                    rows.append({"scenario": path.stem, "file": "consistency",
                                 "check": f"consistent {r['what']}", "verdicts": r["verdict"],
                                 "engine": r["engine"], "checks_cpu_s": round(r["seconds"], 3),
                                 "wall_s": round(r.get("wall", 0.0), 3), "budget_s": budget})
    if out_dir is not None:
        write_tables(rows, out_dir, baseline_label or (str(baseline) if baseline else None),
                     note)
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("-o", "--output", default="results",
                    help="folder for check_bench.csv / .md (default: results)")
    ap.add_argument("--baseline", default=None,
                    help="an older checkout (folder holding mcsynth/) to compare with")
    ap.add_argument("--label", default=None, help="how the results name the baseline")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--budget", type=float, default=60.0,
                    help="seconds per consistency check (default 60)")
    ap.add_argument("--no-consistency", action="store_true")
    ap.add_argument("--note", default=None,
                    help="a paragraph (or @FILE) appended to check_bench.md")
    ap.add_argument("scenarios", nargs="*", default=list(DEFAULT_SCENARIOS))
    args = ap.parse_args(argv)
    run_all(args.output, scenarios=args.scenarios, reps=args.reps, baseline=args.baseline,
            baseline_label=args.label, budget=args.budget,
            consistency=not args.no_consistency,
            note=Path(args.note[1:]).read_text(encoding="utf-8") if args.note
            and args.note.startswith("@") else args.note)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
