"""``mcsynth bench strategies``: strategy sizes of our engines against omega's.

Peers are known for bloated strategies (one gives 769 nodes where another
gives 23 for the same spec).  For every realizable spec of the corpus
beside the checkout that the explicit engine solves quickly, this counts
the states of the minimized Mealy machines of ``explicit`` and ``bdd``
and of the strategy omega enumerates (``omega.games.enumeration``), each
run in its own process.  A spec where ours is larger is listed loudly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from mcsynth.bench.harness import (
    machine_info, markdown_table, provenance_header, run_isolated, write_atomic, write_csv,
)

__all__ = ["StrategyOptions", "bench_strategies", "corpus_specs"]

_CORPUS = Path(__file__).resolve().parents[2].parent / "shared" / "corpus"


def corpus_specs(corpus: Path = _CORPUS) -> list[tuple[str, str]]:
    """(name, loader) of the corpus's realizable gr1c specs."""
    out = []
    verdicts = corpus / "gr1c" / "VERDICTS.tsv"
    if verdicts.exists():
        for line in verdicts.read_text(encoding="utf-8").splitlines()[1:]:
            cols = line.split("\t")
            if len(cols) >= 4 and cols[3] == "realizable":
                out.append((cols[0].removesuffix(".spc"), f"file:{corpus / 'gr1c' / cols[0]}"))
    for n in (3, 5, 8):
        out.append((f"robot C_R {n}x{n}", f"robot:{n}"))
    return out


def _ours(loader: str, engine: str) -> int | None:
    from mcsynth.bench.peers_bench import load_bench_spec
    from mcsynth.synthesis.registry import get_engine
    res = get_engine(engine).synthesize(load_bench_spec(loader), strategy=True)
    return res.strategy.n_nodes if res.strategy is not None else None


def _omega(loader: str, timeout: float) -> int | None:
    from mcsynth.bench.peers import run_peer
    from mcsynth.bench.peers_bench import load_bench_spec
    return run_peer("omega", load_bench_spec(loader), timeout=timeout, strategy=True).strategy_states


@dataclass(frozen=True)
class StrategyOptions:
    engines: tuple[str, ...] = ("explicit", "bdd")
    timeout: float = 60.0
    out: Path = Path("results")


def bench_strategies(opts: StrategyOptions,
                     progress: Callable[[int, int, str], None] | None = None) -> dict[str, Any]:
    opts.out.mkdir(parents=True, exist_ok=True)
    specs = corpus_specs()
    rows: list[dict[str, Any]] = []
    larger: list[str] = []
    for i, (name, loader) in enumerate(specs):
        if progress:
            progress(i, len(specs), name)
        row: dict[str, Any] = {"spec": name}
        for eng in opts.engines:
            m = run_isolated(_ours, loader, eng, timeout=opts.timeout)
            row[eng] = m.value if m.status == "ok" else m.status
        m = run_isolated(_omega, loader, opts.timeout, timeout=opts.timeout + 30)
        row["omega"] = m.value if m.status == "ok" and m.value is not None else (
            "timeout" if m.status != "error" else "error")
        ours = row.get("explicit")
        peers = [v for v in (row["omega"],) if isinstance(v, int)]
        if isinstance(ours, int) and peers:
            row["explicit / smallest peer"] = ours / min(peers)
            if ours > min(peers):
                larger.append(f"{name}: explicit {ours} > omega {min(peers)}")
        rows.append(row)
    if progress:
        progress(len(specs), len(specs), "done")
    cols = [("spec", "spec")] + [(e, f"{e} (states)") for e in opts.engines] + [
        ("omega", "omega (states)"), ("explicit / smallest peer", "explicit / omega")]
    info = machine_info()
    loud = ("\n**OURS IS LARGER** on:\n\n" + "\n".join(f"- {x}" for x in larger) + "\n") \
        if larger else "\nOn every spec solved by both, explicit's strategy is no larger than omega's.\n"
    text = ("# Strategy sizes\n\n" + provenance_header(info) +
            "\nStates of the minimized Mealy machines of our engines, and of the strategy omega "
            "0.4 enumerates (`make_streett_transducer`, `action_to_steps`) for the same spec. "
            "Both count the nodes reachable from the initial ones (one per initial input "
            "valuation, `\\A \\E` / ALL_ENV_EXIST_SYS_INIT), each node a full valuation of "
            "inputs and outputs; omega's nodes also carry its goal counter `_goal` and are not "
            "minimized, ours carry the goal pursued (`mode`) until minimization merges nodes "
            "of equal valuation and equal behaviour. "
            f"One process per cell, {opts.timeout:.0f} s time-out. Written by "
            "`mcsynth bench strategies`.\n" + loud + "\n" + markdown_table(rows, cols))
    write_atomic(opts.out / "strategy_sizes.md", text)
    write_csv(opts.out / "strategy_sizes.csv", rows, [k for k, _ in cols])
    return {"rows": rows, "larger": larger}
