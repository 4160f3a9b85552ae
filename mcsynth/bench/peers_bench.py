"""``mcsynth bench engines``: mcsynth's engines against peer tools, spec by spec.

Every spec of a family is solved by each of our engines (in its own
process, with a time-out) and by each peer (omega, gr1py; see
:mod:`mcsynth.bench.peers`) on the same spec exported to the peer's
format.  The ratio peer time / explicit time is measured within the same
run.  A peer whose verdict disagrees with ours marks the run as failed:
that is a bug somewhere and is shown loudly, never averaged away.

Families: the paper's robot contract C_R by grid size, the holistic C_S
of the smallest Table 1 rows, and the peers' own arbiter, lift and
gridworld specs and slugs' moving-obstacle family from the corpus beside
the checkout (when present).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from mcsynth.bench.harness import (
    machine_info, markdown_table, provenance_header, run_isolated, write_atomic, write_csv,
)
from mcsynth.logic.spec import GR1Spec

__all__ = ["BenchSpec", "families", "bench_engines", "EnginesOptions"]

_ROOT = Path(__file__).resolve().parents[2]
_CORPUS = _ROOT.parent / "shared" / "corpus"


@dataclass(frozen=True)
class BenchSpec:
    family: str
    name: str
    loader: str        # "robot:<N>", "holistic:<row>", "file:<path>"


def _grid_scenario_text(n: int) -> str:
    rows = [["."] * n for _ in range(n)]
    rows[0][0], rows[n - 1][n - 1] = "A", "1"
    return ('map = """\n' + "\n".join(" ".join(r) for r in rows) + '\n"""\n'
            '[robots]\nr1 = "A"\n[targets]\nT1 = "1"\n')


def load_bench_spec(loader: str) -> GR1Spec:
    """The spec a :class:`BenchSpec` names (runs in the measuring process)."""
    kind, _, arg = loader.partition(":")
    if kind == "robot":
        from mcsynth.robots.contracts import robot_contract
        from mcsynth.robots.scenario import parse_scenario
        s = parse_scenario(_grid_scenario_text(int(arg)), f"<grid {arg}x{arg}>")
        return robot_contract(s, s.robot_names[0]).to_spec()
    if kind == "holistic":
        from mcsynth.bench.paper import scenario_path
        from mcsynth.robots.contracts import system_contract
        from mcsynth.robots.scenario import load_scenario
        row = tuple(int(x) for x in arg.split("_"))
        return system_contract(load_scenario(scenario_path(row))).to_spec()  # type: ignore[arg-type]
    from mcsynth.formats.load import load_module
    return load_module(arg).contracts[0].to_spec()


def families(corpus: Path = _CORPUS) -> list[BenchSpec]:
    out = [BenchSpec("robot C_R", f"grid {n}x{n}", f"robot:{n}") for n in (3, 5, 8, 10, 15, 20)]
    out += [BenchSpec("holistic C_S", f"table1 {r}", f"holistic:{r}") for r in ("9_2_2", "16_1_2")]
    gr1c = corpus / "gr1c"
    for fam, pattern in (("arbiter", "gen_arbiter*.spc"), ("lift", "gen_lift*.spc"),
                         ("gridworld", "*gridworld*.spc")):
        for p in sorted(gr1c.glob(pattern)):
            if "dreach" not in p.name:  # a reachability game (gr1c rg), not GR(1)
                out.append(BenchSpec(fam, p.stem, f"file:{p}"))
    for p in sorted((corpus / "slugs-generated").glob("moving_obstacle_16x16*.structuredslugs")):
        out.append(BenchSpec("moving obstacle", p.stem, f"file:{p}"))
    return out


def _ours(loader: str, engine: str) -> dict[str, Any]:
    from mcsynth.engines import get_engine
    spec = load_bench_spec(loader)
    t0 = time.perf_counter()
    res = get_engine(engine).synthesize(spec, strategy=False)
    return {"verdict": res.status.value, "seconds": time.perf_counter() - t0}


def _peer(loader: str, peer: str, timeout: float) -> dict[str, Any]:
    from mcsynth.bench.peers import run_peer
    r = run_peer(peer, load_bench_spec(loader), timeout=timeout)
    return {"verdict": r.verdict, "seconds": r.seconds, "detail": r.detail}


@dataclass(frozen=True)
class EnginesOptions:
    engines: tuple[str, ...] = ("explicit",)
    peers: tuple[str, ...] = ("omega", "gr1py")
    timeout: float = 120.0
    out: Path = Path("results")
    only: tuple[str, ...] = ()     # family names to keep (empty: all)


def bench_engines(opts: EnginesOptions, progress: Callable[[int, int, str], None] | None = None
                  ) -> dict[str, Any]:
    opts.out.mkdir(parents=True, exist_ok=True)
    specs = [s for s in families() if not opts.only or s.family in opts.only]
    rows: list[dict[str, Any]] = []
    disagreements: list[str] = []
    for i, bs in enumerate(specs):
        if progress:
            progress(i, len(specs), f"{bs.family}: {bs.name}")
        row: dict[str, Any] = {"family": bs.family, "spec": bs.name}
        verdicts: dict[str, str] = {}
        for eng in opts.engines:
            m = run_isolated(_ours, bs.loader, eng, timeout=opts.timeout)
            if m.status == "ok":
                row[f"{eng}_s"] = m.value["seconds"]
                verdicts[eng] = m.value["verdict"]
            else:
                row[f"{eng}_s"] = m.status
        for peer in opts.peers:
            m = run_isolated(_peer, bs.loader, peer, opts.timeout, timeout=opts.timeout + 60)
            if m.status == "ok" and m.value["verdict"] in ("realizable", "unrealizable"):
                row[f"{peer}_s"] = m.value["seconds"]
                verdicts[peer] = m.value["verdict"]
            else:
                row[f"{peer}_s"] = m.value["verdict"] if m.status == "ok" else m.status
        distinct = set(verdicts.values())
        row["verdict"] = "/".join(sorted(distinct)) or "–"
        if len(distinct) > 1:
            disagreements.append(f"{bs.family} {bs.name}: {verdicts}")
            row["verdict"] = "DISAGREE " + ", ".join(f"{k}={v}" for k, v in verdicts.items())
        base = row.get("explicit_s")
        for peer in opts.peers:
            p = row.get(f"{peer}_s")
            if isinstance(base, float) and isinstance(p, float) and base > 0:
                row[f"{peer}_ratio"] = p / base
        rows.append(row)
    if progress:
        progress(len(specs), len(specs), "done")
    info = machine_info()
    cols: list[tuple[str, str]] = [("family", "family"), ("spec", "spec")]
    cols += [(f"{e}_s", f"{e} (s)") for e in opts.engines]
    cols += [(f"{p}_s", f"{p} (s)") for p in opts.peers]
    cols += [(f"{p}_ratio", f"{p} / explicit") for p in opts.peers]
    cols += [("verdict", "verdict")]
    loud = ("\n**VERDICTS DISAGREE** -- this run failed:\n\n" +
            "\n".join(f"- {d}" for d in disagreements) + "\n\n") if disagreements else ""
    text = ("# Engines against peers\n\n" + provenance_header(info) +
            f"\nEach cell is one process with a {opts.timeout:.0f} s time-out; realizability only. "
            "Peers run in their own virtual environments on the spec exported to their format "
            "(omega: TLA+ through its Python API; gr1py: gr1c .spc). Ratios > 1: the peer is slower. "
            "Written by `mcsynth bench engines`.\n" + loud + "\n" + markdown_table(rows, cols))
    write_atomic(opts.out / "engines_vs_peers.md", text)
    write_csv(opts.out / "engines_vs_peers.csv", rows, [k for k, _ in cols])
    return {"rows": rows, "disagreements": disagreements, "info": info}


