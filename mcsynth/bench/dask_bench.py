"""Benchmark of scaled-out validation (issue 10): throughput against executor and workers.

One composed system -- :func:`mcsynth.bench.flow_bench.rooms_scenario`
(robots in separate rooms, any room cell as a start, so
``(size * size - 1) ** rooms`` initial conditions; 4 rooms of 6 x 6 give
1,500,625) driven by the reference shortest-path machines of
:mod:`mcsynth.flow.reference` (synthesizing C_R over 35 start cells per
robot would dominate the run) -- is validated by
:func:`mcsynth.flow.validate.validate` on each executor of
:mod:`mcsynth.parallel`: ``inprocess``, ``local`` (a process pool, started
per validation as the flow does) and ``dask`` (a ``LocalCluster``, its
start-up measured apart, as the flow starts it once for every allocation
it tries).  Every run must give the same verdict, count and counterexample.

``mcsynth bench dask [--out results] [--quick]`` writes
``dask.md`` and ``dask.csv``.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Sequence

from mcsynth.bench.harness import (machine_info, markdown_table, provenance_header, write_atomic,
                                   write_csv)

__all__ = ["bench_executors", "bench_overhead", "run_dask_bench", "COLUMNS"]

COLUMNS = ("kind", "executor", "workers", "initial_conditions", "chunks", "startup_s", "validate_s",
           "initial_conditions_per_s", "speedup_vs_inprocess", "overhead_vs_local_s", "verdict",
           "same_result", "per_chunk_ms")


def _system(rooms: int, size: int) -> tuple[Any, list[tuple[int, ...]], tuple[str, ...]]:
    from mcsynth.bench.flow_bench import rooms_scenario
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.flow.reference import policy_mealy
    from mcsynth.robots import parse_scenario
    from mcsynth.robots.scenario import Robot

    s = parse_scenario(rooms_scenario(rooms, size), "rooms.toml")
    machines = {r: policy_mealy(s.grid, s.allowed_targets(r), robust=False, suffix=r)
                for r in s.robot_names}
    # the flow (travel times, allocation) on one start per robot, the one by its room's
    # target (so each robot is sent to its own room); the benchmark then
    # validates the composed system over every admissible start
    one = replace(s, robots=tuple(Robot(x.name, (x.initial[-1],)) for x in s.robots))
    r = run_flow(one, FlowOptions(max_allocations=1, contracts=False, executor="inprocess"),
                 machines=machines)
    assert r.allocation is not None
    return r.system(r.allocation), [x.initial for x in s.robots], s.robot_names


def _key(v: Any) -> tuple[Any, ...]:
    f = v.failure
    return (v.passed, v.initial_conditions, dict(v.counts), v.first_failing,
            None if f is None else (f.kind, f.step, f.initial))


def bench_executors(rooms: int = 4, size: int = 6, workers: Sequence[int] = (1, 2),
                    chunk_size: int | None = None, dask_default: bool = True,
                    repeat: int = 2) -> list[dict[str, Any]]:
    """One row per (executor, workers): seconds, initial conditions per second, overheads.

    With ``dask_default`` a last row runs on a LocalCluster with Dask's default
    worker environment (``MALLOC_TRIM_THRESHOLD_`` set, which mcsynth unsets).
    """
    from mcsynth.flow.validate import CHUNK_SIZE, validate
    from mcsynth.parallel import ExecutorSpec, open_executor

    system, initial, robots = _system(rooms, size)
    cs = chunk_size or CHUNK_SIZE
    horizon = 200
    rows: list[dict[str, Any]] = []
    keys = []

    def run(spec: ExecutorSpec, label: str, n_workers: int, startup: float) -> None:
        secs = float("inf")
        for _ in range(repeat):            # best of: the machine is shared
            t0 = time.perf_counter()
            v = validate(system, initial, horizon=horizon, robots=robots, executor=spec,
                         chunk_size=cs)
            secs = min(secs, time.perf_counter() - t0)
            keys.append(_key(v))
        rows.append({"kind": "throughput", "executor": label, "workers": n_workers,
                     "initial_conditions": v.initial_conditions, "chunks": v.chunks,
                     "startup_s": round(startup, 2), "validate_s": round(secs, 2),
                     "initial_conditions_per_s": round(v.initial_conditions / secs),
                     "verdict": "validated" if v.passed else "fails",
                     "_same": all(k == keys[0] for k in keys[-repeat:])})

    run(ExecutorSpec("inprocess"), "inprocess", 1, 0.0)
    for w in workers:
        run(ExecutorSpec("local", workers=w), "local", w, 0.0)
    for w in workers:
        t0 = time.perf_counter()
        with open_executor(ExecutorSpec("dask", workers=w)) as spec:
            startup = time.perf_counter() - t0
            run(spec, "dask", w, startup)
    if dask_default:
        # last: a cluster with Dask's default worker environment also sets it in this
        # process's os.environ, which later clusters would inherit
        import distributed

        t0 = time.perf_counter()
        with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address=None,
                                      silence_logs=40) as cluster:
            startup = time.perf_counter() - t0
            run(ExecutorSpec("dask", cluster.scheduler_address, 1),
                "dask, Dask's default worker env", 1, startup)
    base = rows[0]["validate_s"]
    local = {r["workers"]: r["validate_s"] for r in rows if r["executor"] == "local"}
    for r in rows:
        r["speedup_vs_inprocess"] = round(base / r["validate_s"], 2)
        r["overhead_vs_local_s"] = (round(r["validate_s"] - local[r["workers"]], 2)
                                    if r["executor"].startswith("dask") and r["workers"] in local
                                    else None)
        r["same_result"] = r.pop("_same")
    return rows


def bench_overhead(rooms: int = 3, size: int = 5, chunk_size: int = 64, workers: int = 2,
                   repeat: int = 3) -> list[dict[str, Any]]:
    """Scheduling cost per chunk: many tiny chunks, each executor against in-process."""
    from mcsynth.flow.validate import validate
    from mcsynth.parallel import ExecutorSpec, open_executor

    system, initial, robots = _system(rooms, size)
    rows: list[dict[str, Any]] = []

    def best(spec: ExecutorSpec, cs: int) -> tuple[float, Any]:
        secs, v = float("inf"), None
        for _ in range(repeat):
            t0 = time.perf_counter()
            v = validate(system, initial, horizon=200, robots=robots, executor=spec, chunk_size=cs)
            secs = min(secs, time.perf_counter() - t0)
        return secs, v

    whole, v0 = best(ExecutorSpec("inprocess"), 1 << 30)
    for label in ("inprocess", "local", "dask"):
        if label == "dask":
            with open_executor(ExecutorSpec("dask", workers=workers)) as spec:
                secs, v = best(spec, chunk_size)
        elif label == "local":
            secs, v = best(ExecutorSpec("local", workers=workers), chunk_size)
        else:
            secs, v = best(ExecutorSpec("inprocess"), chunk_size)
        rows.append({"kind": "overhead", "executor": label,
                     "workers": 1 if label == "inprocess" else workers,
                     "initial_conditions": v.initial_conditions, "chunks": v.chunks,
                     "validate_s": round(secs, 3),
                     "initial_conditions_per_s": round(v.initial_conditions / secs),
                     "per_chunk_ms": round(1000 * (secs - whole) / v.chunks, 2),
                     "verdict": "validated" if v.passed else "fails",
                     "same_result": _key(v) == _key(v0)})
    return rows


_OVERHEAD = [("executor", "executor"), ("workers", "workers"), ("chunks", "chunks"),
             ("validate_s", "validation (s)"), ("per_chunk_ms", "cost per chunk (ms)"),
             ("same_result", "same result")]

_HEADERS = [("executor", "executor"), ("workers", "workers"),
            ("initial_conditions", "initial conditions"), ("chunks", "chunks"),
            ("startup_s", "cluster start-up (s)"), ("validate_s", "validation (s)"),
            ("initial_conditions_per_s", "initial conditions / s"),
            ("speedup_vs_inprocess", "speed-up vs in-process"),
            ("overhead_vs_local_s", "Dask - local pool (s)"), ("verdict", "verdict"),
            ("same_result", "same result")]


def _markdown(rows: Sequence[dict[str, Any]], over: Sequence[dict[str, Any]],
              info: dict[str, Any], load: tuple[float, ...], rooms: int, size: int) -> str:
    n = rows[0]["initial_conditions"] if rows else 0
    n_over = over[0]["initial_conditions"] if over else 0
    return "\n".join([
        "# Validation scaled out: in-process, local process pool, Dask (issue 10)", "",
        provenance_header(info),
        f"**Shared machine:** {os.cpu_count()} cores shared with other engineers; load average "
        f"{', '.join(f'{x:.1f}' for x in load)} (1, 5, 15 min) when the run started, so the numbers "
        "below are noisy (runs a few minutes apart differed by up to a factor of two) and the "
        "2-worker rows are bounded by whatever the other sessions left free: with a load above "
        "the core count no executor can show a speed-up here.  "
        "`mcsynth bench dask` regenerates them.", "",
        f"Scenario: `rooms_scenario({rooms}, {size})` of `mcsynth.bench.flow_bench` ({rooms} robots "
        f"in separate {size}x{size} rooms, any room cell as a start: {n:,} initial conditions), "
        "reference shortest-path machines (`mcsynth.flow.reference`), horizon 200.  "
        "`validation (s)` is the best of two calls of `mcsynth.flow.validate.validate` (for `local` it includes "
        "starting the process pool, as in the flow); the LocalCluster's start-up is apart, since "
        "`mcsynth flow --executor dask` starts it once for every allocation it validates.", "",
        markdown_table(rows, _HEADERS), "",
        "## Overhead per chunk", "",
        f"The same system on `rooms_scenario(3, 5)` ({n_over:,} initial conditions) cut into "
        "chunks of 64, best of three: `cost per chunk` is (time - one in-process batch) / chunks, "
        "i.e. what scheduling, shipping and merging a chunk costs on each executor (for `local` "
        "it includes the pool's start-up, for `dask` not the cluster's).  Validation's default "
        "chunks hold 65,536 initial conditions (about half a second of work), so these costs "
        "stay around one per cent of the work on real runs.", "",
        markdown_table(over, _OVERHEAD), "",
        "## When to use which executor", "",
        "- `inprocess`: small runs (up to about 10^5 initial conditions, a second or so), tests, "
        "and debugging; no start-up at all.  `local`, the default, falls back to it below two "
        "chunks (2 x 65,536 initial conditions).",
        "- `local` (a process pool on this machine): the default for big validations on one "
        "machine; the pool starts in a fraction of a second and the composed system is shipped "
        "once per worker (pool initializer).",
        "- `dask` (a LocalCluster mcsynth starts and stops): the same cores as `local` plus a "
        "scheduler; it costs the cluster's start-up (seconds here) and a little per chunk, and "
        "buys re-running the chunks of a worker that dies.  Worth it on one machine only for long "
        "runs where losing a worker matters.",
        "- `dask://HOST:PORT` (an existing scheduler): when the validation outgrows one machine -- "
        "the workers of a cluster add up, the system is scattered once to every worker, and only "
        "chunk ranges and small per-chunk summaries travel.  Start its workers without Dask's "
        "default `MALLOC_TRIM_THRESHOLD_` (config `distributed.nanny.pre-spawn-environ`, set it "
        "to null): with it glibc stops adapting its mmap threshold and the simulator's large "
        "numpy temporaries cost about twice the CPU time (the last row above; mcsynth's own "
        "LocalCluster unsets it).", ""])


def run_dask_bench(out: Path, rooms: int = 4, size: int = 6, repeat: int = 2) -> list[dict[str, Any]]:
    """Every row of the executor benchmark; writes ``dask.csv`` and ``dask.md`` under ``out``."""
    load = os.getloadavg()
    info = machine_info()
    rows = bench_executors(rooms, size, repeat=repeat)
    over = bench_overhead()
    write_csv(out / "dask.csv", [*rows, *over], COLUMNS)
    write_atomic(out / "dask.md", _markdown(rows, over, info, load, rooms, size))
    return [*rows, *over]
