"""Benchmark: every engine on every spec family, side by side.

:func:`engines_table` runs each engine (explicit, sat, smt, bdd by default)
on the spec families of :func:`mcsynth.bench.peers_bench.families` -- the
paper's robot contract C_R by grid size, the holistic C_S, gr1c's
arbiters, lifts and gridworlds -- and on the golden specs in
``encodings/specs`` (arbiters, lift, gridworld with a moving obstacle) and
a counter over a million values (:data:`LARGE_DOMAIN_SPEC`),
each run in its own process with a hard time-out
(:func:`mcsynth.bench.harness.run_isolated`).  Per run it records the
verdict, the wall time of ``synthesize`` including verification, the peak
memory (the child's peak resident set above its start, from
``getrusage``, which counts the C heaps of CUDD, CaDiCaL and Z3 too; with
``python_heap`` also the Python heap peak from ``tracemalloc`` in a second,
untimed run), the strategy size, and the time ratio to the explicit engine
on the same spec.  :func:`write_engines_table`
writes ``engines_table.csv`` and ``engines_table.md`` under ``results/``.
"""

from __future__ import annotations

import resource
import time
import tracemalloc
from pathlib import Path
from typing import Any, Callable, Sequence

from mcsynth.bench.peers_bench import BenchSpec

__all__ = ["EngineRun", "default_specs", "load_spec", "LARGE_DOMAIN_SPEC", "measure", "engines_table", "write_engines_table",
           "COLUMNS"]

_ROOT = Path(__file__).resolve().parents[2]

COLUMNS: tuple[tuple[str, str], ...] = (
    ("family", "family"), ("spec", "spec"), ("engine", "engine"), ("verdict", "verdict"),
    ("seconds", "time (s)"), ("ratio", "time / explicit"), ("peak_rss_mib", "peak RSS (MiB)"),
    ("peak_py_mib", "peak Python heap (MiB)"), ("states", "game states"),
    ("strategy_states", "strategy states"))


# a counter over a million values whose reachable part is tiny: enumeration by table or
# a symbolic fixpoint over the whole domain loses, successor enumeration by a solver wins
LARGE_DOMAIN_SPEC = """
contract Creep {
  input  t : 0..1000000;
  input  go : bool;
  output c : 0..1000000;
  assume { init t = 777777; always t' = t; infinitely often go; }
  guarantee {
    init c = 777700;
    always (go' && c < t) -> c' = c + 1;
    always !(go' && c < t) -> c' = c;
    infinitely often c = t;
  }
}
"""


def load_spec(loader: str) -> Any:
    """``inline:<native text>`` or any loader of :func:`mcsynth.bench.peers_bench.load_bench_spec`."""
    if loader.startswith("inline:"):
        from mcsynth.logic.parser import parse_text
        return parse_text(loader[len("inline:"):], "<bench>").contracts[0].to_spec()
    from mcsynth.bench.peers_bench import load_bench_spec
    return load_bench_spec(loader)


# one spec to run: family, display name and a loader string, as the peers benchmark has it
EngineRun = BenchSpec


def default_specs(grid_sizes: Sequence[int] = (3, 5, 8), corpus: bool = True) -> list[EngineRun]:
    """Robot C_R by grid size, holistic C_S (smallest row), gr1c's families, our golden specs."""
    out = [EngineRun("robot C_R", f"grid {n}x{n}", f"robot:{n}") for n in grid_sizes]
    if corpus:
        from mcsynth.bench.peers_bench import families
        out += [b for b in families() if b.family != "robot C_R"]
    out.append(EngineRun("large domains", "counter 0..10^6", "inline:" + LARGE_DOMAIN_SPEC))
    for name, fam in (("arbiter2", "arbiter"), ("arbiter3", "arbiter"), ("lift3", "lift"),
                      ("gridworld_obstacle", "gridworld"),
                      ("gridworld_obstacle_unrealizable", "gridworld")):
        p = _ROOT / "encodings" / "specs" / f"{name}.mcs"
        if p.is_file():
            out.append(EngineRun(fam, name, f"file:{p}"))
    return out


def measure(loader: str, engine: str, timeout: float, python_heap: bool = False
            ) -> dict[str, Any]:
    """Synthesize (with a verified strategy) and measure; runs in the child process."""
    import importlib

    from mcsynth.synthesis.registry import get_engine
    # lazy imports (scipy via minimize, the solvers) are not part of the engine's time
    for mod in ("mcsynth.synthesis.explicit", "mcsynth.synthesis.sat", "mcsynth.synthesis.smt",
                "mcsynth.engines.bdd", "mcsynth.engines.satsucc", "mcsynth.strategy.minimize",
                "mcsynth.strategy.verify", "mcsynth.synthesis.counter", "z3", "pysat.solvers"):
        try:
            importlib.import_module(mod)
        except ImportError:
            pass
    spec = load_spec(loader)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    res = get_engine(engine).synthesize(spec, timeout=timeout)
    seconds = time.perf_counter() - t0
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    py_peak = float("nan")
    if python_heap:
        # a second run under tracemalloc, which slows Python down too much to time
        tracemalloc.start()
        get_engine(engine).synthesize(spec, timeout=timeout)
        py_peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    return {
        "verdict": res.status.value, "seconds": seconds,
        "peak_rss_mib": max(rss1 - rss0, 0) / 1024.0, "peak_py_mib": py_peak,
        "states": res.stats.get("states", res.stats.get("winning_states")),
        "strategy_states": res.stats.get("strategy_states"),
    }


def engines_table(engines: Sequence[str] = ("explicit", "sat", "smt", "bdd"),
                  specs: Sequence[EngineRun] | None = None, *, timeout: float = 60.0,
                  python_heap: bool = False, progress: Callable[[int, int, str], None] | None = None) -> list[dict[str, Any]]:
    """One row per (spec, engine); ``ratio`` is the time over explicit's on that spec."""
    from mcsynth.bench.harness import run_isolated
    specs = list(specs) if specs is not None else default_specs()
    rows: list[dict[str, Any]] = []
    total = len(specs) * len(engines)
    for si, s in enumerate(specs):
        base: float | None = None
        for ei, e in enumerate(engines):
            m = run_isolated(measure, s.loader, e, timeout, python_heap,
                             timeout=(2 if python_heap else 1) * timeout + 30)
            row: dict[str, Any] = {"family": s.family, "spec": s.name, "engine": e}
            if m.status == "ok":
                row.update(m.value)
            else:
                row.update({"verdict": m.status if m.status == "timeout" else "error",
                            "seconds": m.seconds, "error": m.error.splitlines()[0] if m.error
                            else ""})
            if e == "explicit" and row.get("verdict") in ("realizable", "unrealizable"):
                base = float(row["seconds"])
            if base and row.get("verdict") in ("realizable", "unrealizable"):
                row["ratio"] = float(row["seconds"]) / base
            rows.append(row)
            if progress is not None:
                progress(si * len(engines) + ei + 1, total, f"{s.name} / {e}")
    return rows


def write_engines_table(rows: Sequence[dict[str, Any]], out: Path | None = None,
                        notes: str = "") -> Path:
    """``engines_table.csv`` and ``engines_table.md`` (with provenance) under ``out``."""
    from mcsynth.bench.harness import machine_info, markdown_table, provenance_header, \
        write_atomic, write_csv
    out = out or _ROOT / "results"
    write_csv(out / "engines_table.csv", rows, [k for k, _ in COLUMNS] + ["error"])
    text = ("# Engines side by side\n\n" + provenance_header(machine_info())
            + "\nEach run synthesizes and verifies a strategy in its own process; "
              "`time / explicit` compares with the explicit engine on the same spec.\n\n"
            + markdown_table(rows, COLUMNS) + ("\n" + notes if notes else ""))
    md = out / "engines_table.md"
    write_atomic(md, text)
    return md
