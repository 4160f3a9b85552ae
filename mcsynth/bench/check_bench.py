"""Timing of ``mcsynth check``: every obligation of a system file, and the paper's decomposition.

:func:`time_checks` parses a system file (or takes a module) and times each
``check`` statement, reporting per statement the seconds, the number of
model-checking queries and the verdicts of its obligations.
:func:`paper_system` builds the system module of a scenario (the paper's
C_S, C_R per robot, C_E, C_M and the relations of section 4, from
:mod:`mcsynth.robots.system`), so that the performance target of issue 4 --
all obligations of the 25-cell / 5-robot decomposition in under 2 s -- is
measured with ``time_checks(paper_system("encodings/scenarios/table1_25_5_15.toml"))``.
Consistency checks call a synthesis engine on each contract, including the
holistic C_S, so they are timed apart (``consistency=False`` leaves them
out).  A benchmark, not a test: results go to ``results/`` through the
bench harness.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcsynth.checking.obligations import Options, check_decl
from mcsynth.logic.spec import Module

__all__ = ["CheckTiming", "time_checks", "paper_system"]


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
