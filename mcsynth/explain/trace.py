"""Step-aligned lasso tables, blame lines and JSON for failed obligations.

Owns the presentation DESIGN.md asks of a failed check: for each failure, a
short lasso over the relevant variables as a table whose columns are the
steps (the loop start marked, the loop repeating forever), the clause that
fails with its file and line, its kind (initial / safety / liveness) and
the side and sub-contract to blame.  Everything here returns text or plain
data; the CLI prints it.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

from mcsynth.checking.obligations import Obligation
from mcsynth.logic.printer import format_formula

__all__ = ["lasso_table", "explain", "obligation_json", "format_value"]

# clauses listed beside the explained one; the JSON lists them all
_MAX_OTHERS = 4


def format_value(v: object) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    return str(v)


def lasso_table(trace: Sequence[Mapping[str, object]], loop: int | None,
                variables: Sequence[str]) -> str:
    """A table with one row per variable and one column per step.

    Steps from ``loop`` on are the cycle; the row ``loop`` marks its start
    with ``^`` and its extent with ``-``, and the last column is followed
    by the step the run jumps back to.
    """
    if not trace:
        return "(empty trace)"
    cols = [str(i) for i in range(len(trace))]
    cells = [[format_value(s.get(v, "")) if v in s else "" for s in trace] for v in variables]
    widths = [max([len(cols[i])] + [len(r[i]) for r in cells]) for i in range(len(trace))]
    name_w = max([4] + [len(v) for v in variables])
    lines = ["step".ljust(name_w) + " | " + "  ".join(c.rjust(w) for c, w in zip(cols, widths))]
    lines.append("-" * name_w + "-+-" + "--".join("-" * w for w in widths))
    for v, row in zip(variables, cells):
        lines.append(v.ljust(name_w) + " | " + "  ".join(c.rjust(w) for c, w in zip(row, widths)))
    if loop is not None:
        marks = []
        for i, w in enumerate(widths):
            if i < loop:
                marks.append(" " * w)
            elif i == loop:
                marks.append("^".rjust(w))
            else:
                marks.append("-" * w)
        mark_row = ""
        for i, m in enumerate(marks):
            if i:
                mark_row += "--" if i > loop else "  "
            mark_row += m
        lines.append("loop".ljust(name_w) + " | " + mark_row)
        lines.append(f"(steps {loop}..{len(trace) - 1} repeat forever; after step "
                     f"{len(trace) - 1} comes step {loop})")
    else:
        lines.append("(finite prefix: the violation happens within these steps)")
    return "\n".join(lines)


def _clause_text(ob: Obligation) -> str | None:
    if ob.clause is None:
        return None
    where = ob.clause.describe()
    word = {"initial": "init ", "safety": "always ", "liveness": "infinitely often "}.get(
        ob.kind or "", "")
    return f"{word}{format_formula(ob.clause.formula)}  [{where}]"


def explain(ob: Obligation) -> str:
    """The explanation of one failed obligation (empty for others)."""
    if ob.verdict != "FAILS":
        return ""
    out = [f"FAILS {ob.title}"]
    if ob.loc is not None:
        out[0] += f"  (check at {ob.loc})"
    out.append(f"  why:    {ob.message}")
    ct = _clause_text(ob)
    if ct:
        out.append(f"  clause: {ct}" + (f" of {ob.contract}" if ob.contract else ""))
    if ob.kind:
        out.append(f"  kind:   {ob.kind}")
    if ob.blame:
        side = f"the {ob.side}s of " if ob.side else ""
        out.append(f"  blame:  {side}{', '.join(ob.blame)}")
    others = [(o, c) for o, c in ob.failing[1:]]
    if others:
        shown = others[:_MAX_OTHERS]
        text = "; ".join(f"{o}: {format_formula(c.formula)} [{c.describe()}]" if c else o
                         for o, c in shown)
        if len(others) > len(shown):
            text += f"; and {len(others) - len(shown)} more (see --json)"
        out.append("  also failing: " + text)
    if ob.trace:
        out.append("  counterexample:")
        table = lasso_table(ob.trace, ob.loop, ob.variables or tuple(ob.trace[0]))
        out.extend("    " + line for line in table.splitlines())
    return "\n".join(out)


def _clause_json(owner: str | None, c: Any) -> dict[str, Any] | None:
    if c is None:
        return None
    loc = c.loc
    return {
        "contract": owner,
        "formula": format_formula(c.formula),
        "name": c.name,
        "file": loc.file if loc else None,
        "line": loc.line if loc else None,
        "col": loc.col if loc else None,
    }


def obligation_json(ob: Obligation) -> dict[str, Any]:
    """The obligation as JSON-ready data (values as in the spec: bools, ints, enum names)."""
    return {
        "check": ob.check,
        "id": ob.id,
        "title": ob.title,
        "verdict": ob.verdict,
        "check_location": str(ob.loc) if ob.loc else None,
        "kind": ob.kind,
        "side": ob.side,
        "contract": ob.contract,
        "clause": _clause_json(ob.contract, ob.clause),
        "failing": [_clause_json(o, c) or {"contract": o} for o, c in ob.failing],
        "blame": list(ob.blame),
        "message": ob.message,
        "trace": [dict(s) for s in ob.trace],
        "loop": ob.loop,
        "variables": list(ob.variables),
        "evidence": {k: v for k, v in ob.evidence.items()
                     if isinstance(v, (int, float, str, bool)) or v is None},
    }
