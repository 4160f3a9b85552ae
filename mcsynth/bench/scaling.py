"""``mcsynth bench scaling``: beyond the paper -- how far holistic synthesis gets, per engine.

The paper's Table 1 stops at 25 cells, 5 robots and 15 targets, and its
holistic column times out (6 h) from 16 cells and 3 robots on (Spellini et
al., CODES+ISSS 2019, section 7).  This sweep grows the instance along
ladders -- grid size (one robot, two targets, 2x2 up to 20x20), robot count
(on 3x3, 10x10 and 20x20 grids, up to 10 robots and 30 targets: three targets
per robot on the large grids) and target count (on 3x3) -- and, for each
engine (explicit, sat, smt, bdd), synthesizes the holistic system contract
C_S of every instance in its own process with a time-out, until the engine
fails: an instance at least as large in every dimension (cells, robots,
targets) as one the engine did not solve is not tried ("not run"), so each
ladder stops at the engine's first failure and the sweep costs at most one
time-out per ladder and engine.  Definite answers of two engines that differ
are flagged (the CLI exits 3).  The
result: the largest instance of each ladder each engine solves within the
time-out.  The decomposed flow (:mod:`mcsynth.flow.pipeline`; the robust
robot contracts where the plain ones fail validation, as Table 3 does) runs
on the same instances under the same rule, with its own time-out.

Instances are generated (:func:`scenario_text`) from their dimensions and
``--seed``: obstacles (a tenth of the cells, on maps over 25 cells, free
cells kept connected), start cells and target cells are drawn by numpy's
``default_rng([seed, width, height, robots, targets])``, the partial order
asks T2 after T1, T4 after T3, ... as the paper's rows do (our reading of
them: see ``encodings/scenarios/table1_*.toml``).  The files of seed 0 are
committed as ``encodings/scenarios/scaling/scaling_*.toml`` (a test keeps
them equal to the generator), so ``mcsynth flow`` runs any instance by hand.

Results: ``scaling.md`` / ``scaling.csv`` (one row per instance), the
plots ``scaling_grid.png`` (time against grid size) and
``scaling_robots.png`` (time against robot count), log scale, holistic per
engine against decomposed, time-outs marked.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from mcsynth.bench.harness import (
    draw_series, figure, machine_info, markdown_table, provenance_header, run_isolated,
    save_png, write_atomic, write_csv,
)

__all__ = ["Instance", "LADDER", "SMOKE_LADDER", "ENGINES", "ScalingOptions", "scenario_text",
           "write_scenarios", "committed_path", "decomposed_run", "bench_scaling", "COLUMNS"]

ENGINES: tuple[str, ...] = ("explicit", "sat", "smt", "bdd")

_ROOT = Path(__file__).resolve().parents[2]
# a folder of their own: the tests that synthesize every robot of every file directly in
# encodings/scenarios/ would otherwise synthesize 10 robots on 20x20 several times over
SCENARIOS = _ROOT / "encodings" / "scenarios" / "scaling"

# on maps of more cells, a tenth of the cells are obstacles
OBSTACLE_MIN_CELLS = 25
OBSTACLE_SHARE = 0.1


@dataclass(frozen=True)
class Instance:
    """One rung of a ladder: a ``width x height`` grid, robots, targets."""

    family: str
    width: int
    height: int
    robots: int
    targets: int

    @property
    def cells(self) -> int:
        return self.width * self.height

    @property
    def name(self) -> str:
        return f"scaling_{self.width}x{self.height}_{self.robots}_{self.targets}"

    @property
    def label(self) -> str:
        return f"{self.width}x{self.height}/{self.robots}/{self.targets}"

    def covers(self, other: "Instance") -> bool:
        """At least as large as ``other`` in cells, robots and targets."""
        return (self.cells >= other.cells and self.robots >= other.robots
                and self.targets >= other.targets)


def _ladder(family: str, dims: Sequence[tuple[int, int, int, int]]) -> tuple[Instance, ...]:
    return tuple(Instance(family, w, h, r, t) for w, h, r, t in dims)


_GRIDS = ((2, 2), (3, 2), (3, 3), (4, 3), (4, 4), (5, 4), (5, 5), (6, 6), (8, 8), (10, 10),
          (15, 15), (20, 20))

LADDER: tuple[Instance, ...] = (
    _ladder("grid", [(w, h, 1, 2) for w, h in _GRIDS])
    + _ladder("robots 3x3", [(3, 3, r, 2) for r in (1, 2, 3, 4)])
    + _ladder("targets 3x3", [(3, 3, 1, t) for t in (1, 2, 3, 4, 6)])
    + _ladder("robots 10x10", [(10, 10, r, 3 * r) for r in (1, 2, 4, 6, 8, 10)])
    + _ladder("robots 20x20", [(20, 20, r, 3 * r) for r in (1, 2, 5, 10)])
)

# what `mcsynth bench smoke` (and the tests) run: seconds, not minutes
SMOKE_LADDER: tuple[Instance, ...] = _ladder("grid", [(2, 2, 1, 1), (3, 2, 1, 2)])


def _obstacles(inst: Instance, rng: np.random.Generator) -> frozenset[int]:
    """A tenth of the cells (maps over 25 cells), free cells connected; else none."""
    from mcsynth.robots.grid import Grid
    n = inst.cells
    k = int(n * OBSTACLE_SHARE) if n > OBSTACLE_MIN_CELLS else 0
    k = min(k, n - inst.robots - inst.targets - 1)
    for _ in range(100):
        if k <= 0:
            return frozenset()
        obs = frozenset(int(c) for c in rng.choice(n, size=k, replace=False))
        if len(Grid(inst.height, inst.width, obs).components()) == 1:
            return obs
    return frozenset()   # a hundred disconnected draws: no obstacles rather than no map


def scenario_text(inst: Instance, seed: int = 0) -> str:
    """The scenario TOML of ``inst`` for ``seed`` (see the module docstring)."""
    if inst.robots + inst.targets > inst.cells:
        raise ValueError(f"{inst.label}: more robots and targets than cells")
    rng = np.random.default_rng([seed, inst.width, inst.height, inst.robots, inst.targets])
    obs = _obstacles(inst, rng)
    free = [c for c in range(inst.cells) if c not in obs]
    picked = [free[int(i)] for i in rng.permutation(len(free))[:inst.robots + inst.targets]]
    starts, targets = picked[:inst.robots], picked[inst.robots:]
    rows = [" ".join("#" if r * inst.width + c in obs else "." for c in range(inst.width))
            for r in range(inst.height)]
    out = [f"# Generated by mcsynth.bench.scaling (seed {seed}): a {inst.width}x{inst.height} "
           f"grid, {inst.robots} robot(s), {inst.targets} target(s).",
           "# Cells numbered row-major from 0; T2 after T1, T4 after T3, ...; no deadline.",
           f'name = "{inst.name}"',
           f'description = "scaling sweep {inst.label} (seed {seed})"',
           "", 'map = """', *rows, '"""', "", "[robots]"]
    out += [f"r{i + 1} = {c}" for i, c in enumerate(starts)]
    out += ["", "[targets]"]
    for j, c in enumerate(targets):
        out.append(f'T{j + 1} = {{ at = {c}, after = ["T{j}"] }}' if j % 2 else f"T{j + 1} = {c}")
    return "\n".join(out) + "\n"


def committed_path(inst: Instance) -> Path:
    """Where the seed-0 file of ``inst`` is committed."""
    return SCENARIOS / f"{inst.name}.toml"


def write_scenarios(ladder: Sequence[Instance], seed: int, directory: Path) -> dict[str, Path]:
    """The scenario file of every instance of ``ladder`` for ``seed``, under ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    out: dict[str, Path] = {}
    for inst in ladder:
        p = directory / f"{inst.name}.toml"
        if inst.name not in out:
            write_atomic(p, scenario_text(inst, seed))
            out[inst.name] = p
    return out


@dataclass(frozen=True)
class ScalingOptions:
    ladder: tuple[Instance, ...] = LADDER
    engines: tuple[str, ...] = ENGINES
    timeout: float = 60.0          # per holistic run
    flow_timeout: float = 120.0    # per decomposed run (plain, then robust)
    out: Path = Path("results")
    seed: int = 0
    plots: bool = True
    decomposed: bool = True
    memory_gib: float | None = 8.0


def _flow(path: str, robust: bool, timeout: float) -> dict[str, Any]:
    """The decomposed flow on the scenario at ``path`` (runs in a child process)."""
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import load_scenario

    t0 = time.perf_counter()
    # in-process validation: the child of run_isolated may not start a pool of its own
    res = run_flow(load_scenario(path), FlowOptions(robust=robust, timeout=timeout,
                                                    executor="inprocess"))
    states = [m.n_nodes for m in res.machines.values()]
    return {"verdict": res.verdict, "total": time.perf_counter() - t0,
            "synthesis": res.seconds.get("synthesis", float("nan")),
            "states": max(states) if states else None}


def decomposed_run(path: str | Path, timeout: float,
                   memory_gib: float | None = 8.0) -> dict[str, Any]:
    """The flow with plain robot contracts, then robust ones if that fails, isolated.

    ``run`` ok / timeout / error of the run that decides; ``total`` its
    seconds (both runs' when the robust one was needed); ``contracts``
    plain or robust.
    """
    out: dict[str, Any] = {}
    spent = 0.0
    for robust in (False, True):
        m = run_isolated(_flow, str(path), robust, timeout, timeout=timeout + 5,
                         memory_gib=memory_gib)
        spent += m.seconds
        out = {"run": m.status, "contracts": "robust" if robust else "plain",
               "total": spent}
        if m.status == "ok":
            out.update(verdict=m.value["verdict"], states=m.value["states"],
                       synthesis=m.value["synthesis"])
            if m.value["verdict"] == "validated":
                return out
        elif m.status == "error":
            out["error"] = m.error.splitlines()[0] if m.error else "error"
            if "TimeoutExpired" in out["error"]:
                out["run"] = "timeout"
            return out
        else:
            return out
    return out


COLUMNS_BASE: tuple[tuple[str, str], ...] = (
    ("family", "ladder"), ("instance", "grid/robots/targets"), ("cells", "cells"),
)


def COLUMNS(engines: Sequence[str]) -> list[tuple[str, str]]:
    """Columns of scaling.md/.csv for ``engines``."""
    cols = list(COLUMNS_BASE)
    for e in engines:
        cols += [(f"{e}_s", f"holistic {e} (s)"), (f"{e}_verdict", f"{e} verdict"),
                 (f"{e}_states", f"{e} strategy states")]
    cols += [("agree", "engines agree"), ("dec_s", "decomposed (s)"),
             ("dec_verdict", "decomposed verdict"),
             ("dec_contracts", "robot contracts"), ("dec_states", "largest robot strategy")]
    return cols


def _solved(hol: dict[str, Any]) -> bool:
    """A definite holistic answer within the time-out."""
    return hol.get("run") == "ok" and hol.get("status") in ("realizable", "unrealizable")


def _verdict(d: dict[str, Any]) -> str:
    """What a table cell says about a run: its verdict, time-out, not run, or the error."""
    st = d.get("run")
    if st == "ok":
        return str(d.get("verdict", d.get("status")))
    if st == "timeout":
        return "time-out"
    if st == "skipped":
        return f"not run (≥ {d['after']})"
    return "error: " + str(d.get("error", ""))[:70]


def bench_scaling(opts: ScalingOptions,
                  progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    """Run the sweep; write scaling.md, scaling.csv and the two plots (see module docstring)."""
    from mcsynth.bench.paper import holistic_run, warm_up

    opts.out.mkdir(parents=True, exist_ok=True)
    info = machine_info(seed=opts.seed)
    warm_up(opts.engines)
    if opts.decomposed:
        _warm_up_flow()
    failed: dict[str, list[Instance]] = {e: [] for e in (*opts.engines, "decomposed")}
    done: dict[str, dict[str, Any]] = {}     # by instance name: shared rungs run once
    rows: list[dict[str, Any]] = []
    n = len(opts.ladder)
    with tempfile.TemporaryDirectory(prefix="mcsynth-scaling-") as tmp:
        paths = write_scenarios(opts.ladder, opts.seed, Path(tmp))
        for i, inst in enumerate(opts.ladder):
            if progress:
                progress(i, n, inst.label)
            row: dict[str, Any] = {"family": inst.family, "instance": inst.label,
                                   "cells": inst.cells, "robots": inst.robots,
                                   "targets": inst.targets, "width": inst.width,
                                   "height": inst.height}
            if inst.name in done:
                row.update({k: v for k, v in done[inst.name].items() if k not in row})
                rows.append(row)
                continue
            path = paths[inst.name]
            for eng in opts.engines:
                block = next((f for f in failed[eng] if inst.covers(f)), None)
                if block is not None:
                    hol: dict[str, Any] = {"run": "skipped", "after": block.label}
                else:
                    if progress:
                        progress(i, n, f"{inst.label} {eng}")
                    hol = _best_of(lambda: holistic_run(path, eng, opts.timeout,
                                                        opts.memory_gib))
                    if not _solved(hol):
                        failed[eng].append(inst)
                row[f"{eng}_run"] = hol["run"]
                row[f"{eng}_s"] = hol.get("total") if hol["run"] == "ok" else None
                row[f"{eng}_verdict"] = _verdict(hol)
                row[f"{eng}_states"] = hol.get("strategy_states")
                row[f"{eng}_error"] = hol.get("error", "")
            answers = {e: row[f"{e}_verdict"] for e in opts.engines
                       if row[f"{e}_verdict"] in ("realizable", "unrealizable")}
            row["agree"] = ("DISAGREE: " + ", ".join(f"{e} {v}" for e, v in answers.items())
                            if len(set(answers.values())) > 1 else "")
            if opts.decomposed:
                block = next((f for f in failed["decomposed"] if inst.covers(f)), None)
                if block is not None:
                    dec: dict[str, Any] = {"run": "skipped", "after": block.label}
                else:
                    if progress:
                        progress(i, n, f"{inst.label} flow")
                    dec = _best_of(lambda: decomposed_run(path, opts.flow_timeout,
                                                          opts.memory_gib))
                    if dec["run"] != "ok":
                        failed["decomposed"].append(inst)
                row["dec_run"] = dec["run"]
                row["dec_s"] = dec.get("total") if dec["run"] == "ok" else None
                row["dec_verdict"] = _verdict(dec)
                row["dec_contracts"] = dec.get("contracts")
                row["dec_states"] = dec.get("states")
            done[inst.name] = dict(row)
            rows.append(row)
            # what is measured so far, should the sweep be stopped before its end
            _write(rows, _largest(rows, opts), opts, info, _disagreements(rows),
                   partial=f"{i + 1} of {n} instances")
    if progress:
        progress(n, n, "done")
    largest = _largest(rows, opts)
    disagreements = _disagreements(rows)
    _write(rows, largest, opts, info, disagreements)
    if opts.plots:
        _plot_grid(rows, opts, opts.out / "scaling_grid.png")
        _plot_robots(rows, opts, opts.out / "scaling_robots.png")
    return {"rows": rows, "largest": {e: largest[e].get("*") for e in opts.engines},
            "by_family": largest, "disagreements": disagreements, "info": info}


def _warm_up_flow() -> None:
    """One tiny flow in this process, so the forked flow runs do not time imports."""
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import parse_scenario
    run_flow(parse_scenario('map = """\nA 1\n"""\n[robots]\nr1 = "A"\n[targets]\n'
                            'T1 = "1"\n', default_name="warm_up"),
             FlowOptions(executor="inprocess"))


# runs shorter than this are repeated (best of SHORT_REPEATS): on a shared machine a
# second of someone else's work would otherwise be most of the figure
SHORT_RUN_S = 2.0
SHORT_REPEATS = 3


def _best_of(run: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    best = run()
    for _ in range(SHORT_REPEATS - 1):
        if best.get("run") != "ok" or not best.get("total", SHORT_RUN_S) < SHORT_RUN_S:
            break
        again = run()
        if again.get("run") == "ok" and again["total"] < best["total"]:
            best = again
    return best


def _disagreements(rows: Sequence[dict[str, Any]]) -> list[str]:
    # rungs shared by two ladders appear twice in ``rows``: name each disagreement once
    return list(dict.fromkeys(
        f"{r['instance']}: {r['agree'][len('DISAGREE: '):]}" for r in rows if r.get("agree")))


def _largest(rows: Sequence[dict[str, Any]], opts: ScalingOptions) -> dict[str, dict[str, str]]:
    """Per engine (and the flow) and ladder, the largest instance solved; "*": of all."""
    out: dict[str, dict[str, str]] = {}
    for eng in (*opts.engines, "dec"):
        best: dict[str, tuple[tuple[int, int, int], str]] = {}
        for r in rows:
            if r.get(f"{eng}_run") != "ok":
                continue
            if eng == "dec" and r.get("dec_verdict") not in ("validated", "fails", "infeasible"):
                continue
            if eng != "dec" and r.get(f"{eng}_verdict") not in ("realizable", "unrealizable"):
                continue
            key = (r["cells"], r["robots"], r["targets"])
            for fam in (r["family"], "*"):
                if fam not in best or key > best[fam][0]:
                    best[fam] = (key, r["instance"])
        out[eng] = {fam: v[1] for fam, v in best.items()}
    return out


def _write(rows: Sequence[dict[str, Any]], largest: dict[str, dict[str, str]],
           opts: ScalingOptions, info: dict[str, Any], disagreements: Sequence[str],
           partial: str | None = None) -> None:
    cols = COLUMNS(opts.engines)
    families = list(dict.fromkeys(r["family"] for r in rows))
    summary = []
    for fam in families:
        s: dict[str, Any] = {"family": fam}
        for eng in (*opts.engines, "dec"):
            s[eng] = largest[eng].get(fam, "none")
        summary.append(s)
    s_all: dict[str, Any] = {"family": "**all ladders**"}
    for eng in (*opts.engines, "dec"):
        s_all[eng] = largest[eng].get("*", "none")
    summary.append(s_all)
    scols = [("family", "ladder")] + [(e, f"largest holistic ({e})") for e in opts.engines] + [
        ("dec", "largest decomposed")]
    text = ("# Scaling beyond the paper: the largest instance each engine solves\n\n"
            + (f"**Partial: {partial} so far; the sweep is still running or was stopped.**"
               "\n\n" if partial else "")
            + provenance_header(info)
            + f"\nHolistic C_S synthesis, one process per run, time-out {opts.timeout:.0f} s "
            f"(memory cap {opts.memory_gib} GiB); the decomposed flow (robust robot contracts "
            f"where the plain ones fail validation) with a time-out of {opts.flow_timeout:.0f} s "
            f"per run; runs under {SHORT_RUN_S:.0f} s are the best of {SHORT_REPEATS}. Each "
            "ladder grows the instance until the method fails: an instance at least as large "
            "in cells, robots and targets as one a method did not solve (time-out, error) "
            "is not run (`not run (≥ X)`). Instances are generated from "
            f"their dimensions and the seed (`encodings/scenarios/scaling/` holds seed 0); "
            "grid/robots/targets is width x height / robots / targets. Written by `mcsynth "
            "bench scaling`.\n\n## Largest instance solved within the time-out\n\n"
            "Realizable or unrealizable (holistic), validated or fails (decomposed): a "
            "definite answer counts as solved.\n\n"
            + markdown_table(summary, scols)
            + ("\n**Engines disagree** (a definite answer of one engine is wrong; the "
               "instances stay in the table as measured):\n\n"
               + "".join(f"- {d}\n" for d in disagreements) if disagreements else
               "\nNo two engines gave different definite answers on any instance.\n")
            + "\n## Every instance\n\n" + markdown_table(rows, cols))
    write_atomic(opts.out / "scaling.md", text)
    write_csv(opts.out / "scaling.csv", rows,
              [k for k, _ in cols] + ["width", "height", "robots", "targets"]
              + [f"{e}_run" for e in opts.engines] + ["dec_run"]
              + [f"{e}_error" for e in opts.engines])


# one colour per method in every panel (matplotlib's default cycle, C0..C4)
_STYLES = {"explicit": "C0s--", "sat": "C1D--", "smt": "C2P--", "bdd": "C3X--"}


def _status(run: Any) -> str:
    return "ok" if run == "ok" else "timeout" if run == "timeout" else \
        "error" if run == "error" else "other"


def _series(ax: Any, rows: Sequence[dict[str, Any]], x_key: str, opts: ScalingOptions) -> bool:
    """Holistic lines per engine and the decomposed line; whether any holistic one was drawn."""
    xs = [r[x_key] for r in rows]
    drawn = False
    for eng in opts.engines:
        drawn |= draw_series(ax, f"holistic {eng}", xs, [r.get(f"{eng}_s") for r in rows],
                             [_status(r.get(f"{eng}_run")) for r in rows], opts.timeout,
                             _STYLES.get(eng, "s--"))
    if opts.decomposed:
        draw_series(ax, "decomposed", xs, [r.get("dec_s") for r in rows],
                    [_status(r.get("dec_run")) for r in rows], opts.flow_timeout, "C4o-")
    return drawn


def _time_out_lines(ax: Any, opts: ScalingOptions, holistic: bool) -> None:
    if holistic:
        ax.axhline(opts.timeout, color="grey", linewidth=0.7, linestyle=":",
                   label=f"holistic time-out ({opts.timeout:.0f} s)")
    if opts.decomposed:
        ax.axhline(opts.flow_timeout, color="grey", linewidth=0.7, linestyle="-.",
                   label=f"flow time-out ({opts.flow_timeout:.0f} s)")


_MARKS = "\u25b3 time-out, \u2715 error"


def _plot_grid(rows: Sequence[dict[str, Any]], opts: ScalingOptions, path: Path) -> None:
    plt = figure()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    sub = [r for r in rows if r["family"] == "grid"] or list(rows)
    _time_out_lines(ax, opts, _series(ax, sub, "cells", opts))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("grid cells (log; one robot, two targets)")
    ax.set_ylabel("seconds (log)")
    ax.set_title(f"time against grid size ({_MARKS})")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path)


def _plot_robots(rows: Sequence[dict[str, Any]], opts: ScalingOptions, path: Path) -> None:
    from matplotlib.ticker import MaxNLocator

    plt = figure()
    fams = [f for f in dict.fromkeys(r["family"] for r in rows) if f.startswith("robots")]
    fig, axes = plt.subplots(1, max(len(fams), 1), figsize=(4.4 * max(len(fams), 1), 4.4),
                             squeeze=False)
    for ax, fam in zip(axes[0], fams):
        sub = [r for r in rows if r["family"] == fam]
        holistic = _series(ax, sub, "robots", opts)
        _time_out_lines(ax, opts, holistic)
        if not holistic:
            ax.text(0.5, 0.97, "holistic: not run (larger than an\ninstance no engine solved)",
                    transform=ax.transAxes, ha="center", va="top", fontsize=7)
        ax.set_yscale("log")
        ax.set_xlabel("robots")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel("seconds (log)")
        grid = fam.split()[-1]
        tg = sorted({r["targets"] for r in sub})
        ax.set_title(f"{grid}, {tg[0]}..{tg[-1]} targets" if len(tg) > 1 else
                     f"{grid}, {tg[0]} targets", fontsize=9)
        ax.legend(fontsize=6, loc="lower right")
    fig.suptitle(f"time against robot count ({_MARKS})", fontsize=10)
    fig.tight_layout()
    save_png(fig, path)
