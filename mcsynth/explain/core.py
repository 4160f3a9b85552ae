"""The text of ``mcsynth explain``: verdict, semantics, core and a played counterstrategy.

:func:`explain` builds the report: the verdict, the initial-state semantics
and what mcsynth answers on its edge cases, for an unrealizable spec the
core (:func:`mcsynth.synthesis.explicit.unrealizable_core`, each clause with its
``file:line``) and the environment's counterstrategy played against a
system that always takes its first legal answer, as a step table
(:func:`mcsynth.synthesis.counter.play_table`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

from mcsynth.engines.base import InitSemantics, Result, Status
from mcsynth.errors import TimeoutExpired
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["explain", "Explanation", "SEMANTICS_NOTE"]

SEMANTICS_NOTE = {
    InitSemantics.ALL_ENV_EXIST_SYS_INIT:
        "for every input valuation of env_init some output valuation satisfying sys_init must "
        "be winning; an unsatisfiable env_init makes the spec vacuously realizable (no run "
        "satisfies the assumptions), an unsatisfiable sys_init makes it unrealizable (as slugs "
        "and omega; gr1c's default answers realizable: --init GR1C_DEFAULT)",
    InitSemantics.ALL_INIT:
        "every state satisfying env_init & sys_init must be winning; if there is no such state "
        "the spec is vacuously realizable (slugs' robotics reading; gr1c -n ALL_INIT answers "
        "unrealizable on an empty one)",
    InitSemantics.ROBOTICS:
        "the world picks the start: every state satisfying env_init & sys_init must be winning; "
        "if there is none the spec is vacuously realizable (slugs' reading)",
    InitSemantics.ONE_SIDE_INIT:
        "only one of env_init / sys_init may be given: every state of env_init must be winning, "
        "or some state of sys_init (the strategy picks it); both empty means env_init = true",
}


@dataclass
class Explanation:
    """What ``mcsynth explain`` reports, as data (``--json``) and as text."""

    realizable: bool | None
    semantics: str
    note: str
    reason: str = ""
    vacuous: bool = False
    core: list[dict[str, Any]] = field(default_factory=list)
    play: dict[str, Any] | None = None
    table: str = ""
    stats: dict[str, Any] = field(default_factory=dict)

    def text(self, verbose: bool = False) -> str:
        """The report; the paragraph on what the initial-state semantics means only if ``verbose``
        (it is the same on every run of one semantics)."""
        lines = []
        if self.realizable is None:
            lines.append(f"unknown: {self.reason}")
        elif self.realizable:
            lines.append("realizable" + (" (vacuously)" if self.vacuous else ""))
            if self.reason:
                lines.append(f"  {self.reason}")
        else:
            lines.append("unrealizable" + (f": {self.reason}" if self.reason else ""))
        if verbose:
            lines.append(f"initial states ({self.semantics}): {self.note}")
        else:
            lines.append(f"initial states: {self.semantics} (--verbose says what that means)")
        if self.core:
            lines.append("unrealizable core (a minimal set of guarantees that cannot all be met):")
            for c in self.core:
                lines.append(f"  {c['where']}: [{c['section']}] {c['text']}")
        if self.play is not None:
            lines.append(f"counterstrategy against the system ({self.play['kind']}): "
                         f"{self.play['message']}")
            if self.table:
                lines.append(self.table)
        return "\n".join(lines)


def _clause_text(c: Clause) -> str:
    loc = c.loc
    if loc is not None and loc.source_line:
        return loc.source_line.strip()
    from mcsynth.logic.printer import format_formula
    return format_formula(c.formula)


def explain(spec: GR1Spec, *, init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
            timeout: float | None = None, result: Result | None = None,
            progress: Callable[[int, int | None, str], None] | None = None) -> Explanation:
    """Realizability, and for an unrealizable spec its core and a played counterstrategy."""
    from mcsynth.synthesis.counter import play_table, replay
    from mcsynth.synthesis.explicit import synthesize, unrealizable_core
    t0 = time.perf_counter()
    r = result or synthesize(spec, init=init, strategy=False, timeout=timeout, progress=progress)
    ex = Explanation(None if r.status is Status.UNKNOWN else r.realizable, init.value,
                     SEMANTICS_NOTE[init], r.reason, bool(r.stats.get("vacuous")),
                     stats=dict(r.stats))
    if r.status is not Status.UNREALIZABLE:
        return ex
    left = None if timeout is None else max(timeout - (time.perf_counter() - t0), 0.0)
    sections = {id(c): s for s, c in spec.all_clauses()}
    try:
        core = unrealizable_core(spec, init=init, timeout=left, progress=progress)
        ex.core = [{"where": c.describe(), "section": sections.get(id(c), "?"),
                    "text": _clause_text(c),
                    "file": c.loc.file if c.loc else None,
                    "line": c.loc.line if c.loc else None} for c in core]
    except TimeoutExpired:
        ex.reason += " (the core computation timed out)"
    cs = r.counterstrategy
    if cs is not None:
        play = replay(cs, spec)
        ex.play = {"kind": play.kind, "message": play.message, "loop": play.loop,
                   "trace": [dict(v) for v in play.trace],
                   "clause": play.clause.describe() if play.clause else None}
        ex.table = play_table(play, spec.variables)
    return ex
