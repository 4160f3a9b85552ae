"""The speed of one ``mcsynth flow`` command, against a baseline checkout (issue 6).

Issue 6 asks for the whole flow on Table 1's 25 cells / 5 robots / 15
targets row in under a second (the paper: 1,664 s).  This benchmark runs the
real command, ``python3 -m mcsynth flow SCENARIO -o DIR -q --json --robust`` (the robust
contracts, the default; the flag keeps an older baseline on them),
as a user does (with the checkout's own ``mcsynth`` and ``cli/`` on the
path, see ``_LAUNCH``), ``runs`` times, and records per run the flow's own seconds
per step (``flow.json``), the command's CPU seconds (user + system of the
child, from ``os.wait4``) and its wall time.  With ``baseline`` (the root of
another checkout of mcsynth, e.g. ``git archive <commit> | tar -x -C DIR``)
the baseline's command runs interleaved with this one, run for run, so both
see the same load on a shared machine: compare the CPU columns, and the
ratio of the medians, rather than one wall time.  With ``cpu_steps`` each
run is repeated with the flow's step clock reading CPU time instead of wall
time (``time.perf_counter`` replaced by ``time.process_time`` in the child
before mcsynth starts; nothing else changes), which keeps the per-step
figures meaningful when other work shares the cores.

Python normally caches the bytecode of the modules it imports (pip compiles
an installed package's at install time); a machine that sets
``PYTHONDONTWRITEBYTECODE`` makes every command compile every module it
imports, inside the flow's steps for the modules imported there.  With
``bytecode`` each side gets its own cache directory (``PYTHONPYCACHEPREFIX``,
the variable unset), filled by one untimed run first, as on an installed
package; without it the runs see the environment as it is.  The tables say
which.

Run ``python3 -m mcsynth.bench.flow_speed [--baseline DIR] [--runs N] [--cpu-steps]
[--bytecode] [--scenario TOML] [--append] [-o results]``; the tables go to ``flow_speed.md``
(written atomically; ``--append`` adds this scenario's section to the file).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

from mcsynth.atomic import write_text

__all__ = ["run_once", "bench", "markdown", "main", "CPU_CLOCK", "WALL_CLOCK"]

_ROOT = Path(__file__).resolve().parent.parent.parent
SCENARIO = _ROOT / "encodings" / "scenarios" / "table1_25_5_15.toml"
STEP_KEYS = ("contracts", "synthesis", "compose", "travel", "allocate", "validate", "write",
             "codegen", "total")
# ``python3 -m mcsynth`` with the package under sys.argv[1] -- its ``cli/`` directory
# too, which is ``mcsynth.cli``: an editable install maps that name to the
# installed checkout's ``cli/`` whatever PYTHONPATH says -- and, after ``cpu``
# is substituted, the flow's step clock on CPU time (see the module docstring)
_LAUNCH = ("import importlib.util, runpy, sys, time; root = sys.argv.pop(1); {cpu}"
           "spec = importlib.util.spec_from_file_location('mcsynth.cli', root + '/cli/__init__.py', "
           "submodule_search_locations=[root + '/cli']); "
           "mod = importlib.util.module_from_spec(spec); sys.modules['mcsynth.cli'] = mod; "
           "import mcsynth; mcsynth.cli = mod; spec.loader.exec_module(mod); "
           "runpy.run_module('mcsynth', run_name='__main__', alter_sys=True)")
CPU_CLOCK = _LAUNCH.format(cpu="time.perf_counter = time.process_time; ")
WALL_CLOCK = _LAUNCH.format(cpu="")


def run_once(root: Path, scenario: Path, robust: bool = True,
             cpu_steps: bool = False, pycache: Path | None = None) -> dict[str, Any]:
    """One ``mcsynth flow`` with the package under ``root``: steps, CPU and wall seconds.

    ``pycache``: the bytecode cache directory to read and fill (module docstring).
    """
    with tempfile.TemporaryDirectory(prefix="mcsynth-flow-speed-") as tmp:
        env = dict(os.environ, PYTHONPATH=str(root))
        if pycache is not None:
            env.pop("PYTHONDONTWRITEBYTECODE", None)
            env["PYTHONPYCACHEPREFIX"] = str(pycache)
        cmd = [sys.executable, "-c", CPU_CLOCK if cpu_steps else WALL_CLOCK, str(root),
               "flow", str(scenario), "-o", tmp, "-q", "--json"]
        # the robust contracts are the default; ``--robust`` says so also to an older baseline
        cmd.append("--robust" if robust else "--paper")
        c0, t0 = _children_cpu(), time.perf_counter()
        proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True)
        wall = time.perf_counter() - t0
        cpu = _children_cpu() - c0             # the child, reaped by run()
        if proc.returncode not in (0, 3):
            raise RuntimeError(f"mcsynth flow failed ({proc.returncode}): "
                               f"{proc.stderr.decode(errors='replace').strip()[-300:]}")
        data = json.loads(proc.stdout)
    row: dict[str, Any] = {"verdict": data.get("verdict"), "clock": "cpu" if cpu_steps else "wall",
                           "cpu_s": round(cpu, 3), "wall_s": round(wall, 3)}
    row.update({f"{k}_s": round(float(data["seconds"].get(k, 0.0)), 3) for k in STEP_KEYS})
    return row


def _children_cpu() -> float:
    import resource
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def bench(runs: int = 5, baseline: Path | None = None, scenario: Path = SCENARIO,
          robust: bool = True, cpu_steps: bool = False,
          bytecode: bool = False) -> list[dict[str, Any]]:
    """``runs`` interleaved runs of this checkout (``after``) and of ``baseline`` (``before``).

    With ``cpu_steps`` every run is followed by one on the CPU step clock;
    with ``bytecode`` each side reads its own bytecode cache, filled by one
    untimed run (module docstring).
    """
    rows: list[dict[str, Any]] = []
    sides: list[tuple[str, Path]] = [("before", baseline)] if baseline else []
    sides.append(("after", _ROOT))
    with tempfile.TemporaryDirectory(prefix="mcsynth-flow-speed-pyc-") as pyc:
        caches: dict[str, Path | None] = {label: None for label, _ in sides}
        if bytecode:
            for label, root in sides:
                caches[label] = Path(pyc) / label
                run_once(root, scenario, robust, pycache=caches[label])
        for i in range(runs):
            for label, root in sides:
                for cpu in (False, True) if cpu_steps else (False,):
                    row = run_once(root, scenario, robust, cpu_steps=cpu, pycache=caches[label])
                    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
                    rows.append({"code": label, "run": i + 1, **row, "load": round(load, 2)})
    return rows


def _commit(root: Path) -> str:
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 else "unknown"


def _summary(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Medians and minima per code, and the after / before ratio of the medians."""
    by: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(r["code"], []).append(r)
    if not by:
        return []
    lines = ["| code | runs | median total_s | min total_s | median cpu_s | min cpu_s | "
             "median wall_s |", "|---|---|---|---|---|---|---|"]
    for code, rs in by.items():
        tot = [r["total_s"] for r in rs]
        cpu = [r["cpu_s"] for r in rs]
        wall = [r["wall_s"] for r in rs]
        lines.append(f"| {code} | {len(rs)} | {statistics.median(tot):.3f} | {min(tot):.3f} | "
                     f"{statistics.median(cpu):.3f} | {min(cpu):.3f} | "
                     f"{statistics.median(wall):.3f} |")
    if "before" in by and "after" in by:
        b = statistics.median(r["total_s"] for r in by["before"])
        a = statistics.median(r["total_s"] for r in by["after"])
        bc = statistics.median(r["cpu_s"] for r in by["before"])
        ac = statistics.median(r["cpu_s"] for r in by["after"])
        lines += ["", f"after / before, medians: flow total {a / b:.2f}, command CPU "
                  f"{ac / bc:.2f}."]
    steps = [k for k in STEP_KEYS if k != "total"]
    lines += ["", "Median seconds per step:", "",
              "| code | " + " | ".join(steps) + " | total |", "|---|" + "---|" * (len(steps) + 1)]
    for code, rs in by.items():
        lines.append(f"| {code} | " + " | ".join(
            f"{statistics.median(float(r.get(f'{k}_s', 0.0)) for r in rs):.3f}"
            for k in steps + ["total"]) + " |")
    lines.append("")
    return lines


def markdown(rows: Sequence[dict[str, Any]], scenario: Path = SCENARIO,
             before: str | None = None, after: str | None = None,
             bytecode: bool = False) -> str:
    keys = ["code", "clock", "run", "verdict", "total_s", "contracts_s", "synthesis_s",
            "compose_s", "validate_s", "write_s", "codegen_s", "cpu_s", "wall_s", "load"]
    lines = [f"# `mcsynth flow` speed on {scenario.stem} (issue 6)", "",
             "Each run is the command `python3 -m mcsynth flow "
             f"{scenario.relative_to(_ROOT) if scenario.is_relative_to(_ROOT) else scenario} "
             "-o DIR -q --json --robust` (the default contracts).  `*_s` step columns are the flow's own wall seconds "
             "(`flow.json`; `total_s` is their sum, the figure issue 6 bounds by 1 s), `cpu_s` "
             "the command's CPU seconds (user + system, start-up and imports included), "
             "`wall_s` its wall time, `load` the 1-minute load average after the run.  "
             "`before`/`after` runs alternate, so both see the same load.", "",
             f"`after`: {after or f'this checkout (commit {_commit(_ROOT)})'}; `before`: "
             f"{before or 'no baseline'}; {os.cpu_count()} cores.", "",
             ("Bytecode: each side reads its own warm bytecode cache, as an installed "
              "package does (`--bytecode`)." if bytecode else
              "Bytecode: as the environment has it (PYTHONDONTWRITEBYTECODE="
              f"{os.environ.get('PYTHONDONTWRITEBYTECODE', '')!r}; with it set, every run "
              "compiles the modules it imports, in the step that imports them)."), ""]
    wall = [r for r in rows if r.get("clock", "wall") == "wall"]
    cpu = [r for r in rows if r.get("clock") == "cpu"]
    lines += _summary(wall)
    if cpu:
        lines += ["### The same runs on the CPU step clock", "",
                  "Each run again with the flow's step seconds measured in CPU time "
                  "(`clock` = cpu below): what the steps cost, whatever else shares the cores.",
                  ""] + _summary(cpu)
    lines += ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(str(r.get(k, "")) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m mcsynth.bench.flow_speed",
                                 description=__doc__.split("\n\n")[0] if __doc__ else None)
    ap.add_argument("--baseline", type=Path, default=None,
                    help="root of another mcsynth checkout, run interleaved as 'before'")
    ap.add_argument("--baseline-name", default=None,
                    help="what the baseline is, for the table (e.g. its commit)")
    ap.add_argument("--after-name", default=None,
                    help="what this checkout is, for the table (default: its commit)")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--scenario", type=Path, default=SCENARIO)
    ap.add_argument("--cpu-steps", action="store_true",
                    help="repeat every run with the flow's step clock on CPU time")
    ap.add_argument("--bytecode", action="store_true",
                    help="give each side a warm bytecode cache, as an installed package has")
    ap.add_argument("--append", action="store_true",
                    help="add this scenario's section to flow_speed.md instead of replacing it")
    ap.add_argument("-o", "--out", type=Path, default=_ROOT / "results")
    args = ap.parse_args(argv)
    rows = bench(args.runs, args.baseline, args.scenario, cpu_steps=args.cpu_steps,
                 bytecode=args.bytecode)
    before = None
    if args.baseline is not None:
        before = args.baseline_name or f"the checkout at {args.baseline} (commit " \
            f"{_commit(args.baseline)})"
    text = markdown(rows, args.scenario, before, args.after_name, bytecode=args.bytecode)
    args.out.mkdir(parents=True, exist_ok=True)
    old = args.out / "flow_speed.md"
    if args.append and old.exists():
        text = old.read_text(encoding="utf-8").rstrip("\n") + "\n\n" + text.replace("# ", "## ", 1)
    write_text(args.out / "flow_speed.md", text)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
