"""Drawings of a scenario: text for the terminal, PNG pictures, JSON data.

The text map shows obstacles, free cells (with their one-way lane moves
when ``traffic = "lanes"``), robots at their start cells and targets; a
legend lists the robots, the targets with their order, chains and
deadlines, and the mission's bound.  :func:`render_png` (``mcsynth
scenario show --png``) is the picture of :mod:`mcsynth.robots.draw`, which
also draws the flow's ``paths.png``.  All functions return values
(``str``, ``bytes``, ``dict``); the CLI prints or writes them.
"""

from __future__ import annotations

from typing import Any

from mcsynth.robots.contracts import horizon
from mcsynth.robots.grid import Grid
from mcsynth.robots.lanes import LaneGrid
from mcsynth.robots.scenario import Scenario
from mcsynth.text import one_line

__all__ = ["render_text", "render_png", "scenario_data"]


def _cell_labels(s: Scenario) -> dict[int, list[str]]:
    labels: dict[int, list[str]] = {}
    for r in s.robots:
        mark = r.name if len(r.initial) == 1 else r.name + "?"
        for c in r.initial:
            labels.setdefault(c, []).append(mark)
    for t in s.targets:
        labels.setdefault(t.cell, []).append("*" + t.name)
    return labels


def _lane_mark(g: Grid, c: int) -> str:
    """A free cell of a lane grid: its open horizontal then vertical moves (``>v``, ``-^``)."""
    def pick(a: str, b: str, one: str, other: str, both: str) -> str:
        oa, ob = g.is_open(c, a), g.is_open(c, b)
        return both if oa and ob else one if oa else other if ob else ""
    return pick("right", "left", ">", "<", "-") + pick("down", "up", "v", "^", "|") or "."


def render_text(s: Scenario, *, numbers: bool = False) -> str:
    """The map as a text grid, then a legend of robots, targets and the mission.

    ``#`` is an obstacle, ``.`` a free cell, a robot's name its start cell
    (``name?`` one of its admissible start cells), ``*name`` a target.
    With ``numbers`` the free cells show their numbers.
    """
    g = s.grid
    labels = _cell_labels(s)
    lanes = isinstance(g, LaneGrid)
    cells: list[str] = []
    for c in range(g.ncells):
        if c in g.obstacles:
            cells.append("##")
        elif c in labels:
            cells.append("/".join(labels[c]))
        elif lanes:
            cells.append(_lane_mark(g, c) + (str(c) if numbers else ""))
        else:
            cells.append(str(c) if numbers else ".")
    width = max(len(x) for x in cells)
    # free text reaches a terminal: control characters (escape sequences) as escapes
    lines = [f"{one_line(s.name)}: {g.rows}x{g.cols} grid, {g.ncells} cells "
             f"({len(g.free_cells)} free), {len(s.robots)} robots, {len(s.targets)} targets"]
    if s.description:
        lines.extend(one_line(ln, None) for ln in s.description.split("\n"))
    border = "+" + "-" * ((width + 1) * g.cols + 1) + "+"
    lines.append(border)
    for row in range(g.rows):
        chunk = cells[row * g.cols:(row + 1) * g.cols]
        lines.append("| " + " ".join(x.center(width) for x in chunk) + " |")
    lines.append(border)
    if lanes:
        lines.append("lanes: > < v ^ the one-way moves out of a cell, - | both ways")
    for r in s.robots:
        starts = ", ".join(str(c) for c in r.initial)
        kind = "starts at" if len(r.initial) == 1 else "starts at one of"
        lines.append(f"robot  {r.name}: {kind} {starts}")
    for t in s.targets:
        extra = []
        pre = s.predecessors(t.name)
        if pre:
            extra.append("after " + ", ".join(pre))
        if t.deadline is not None:
            extra.append(f"deadline {t.deadline}")
        ch = s.chain_of(t.name)
        if ch is not None:
            extra.append("same robot as " + ", ".join(x for x in ch if x != t.name))
        tail = f" ({'; '.join(extra)})" if extra else ""
        lines.append(f"target {t.name}: cell {t.cell}{tail}")
    if s.max_steps is not None:
        lines.append(f"mission within {s.max_steps} steps")
    return "\n".join(lines) + "\n"


def scenario_data(s: Scenario) -> dict[str, Any]:
    """The scenario as JSON-ready data (``mcsynth scenario show --json``)."""
    g = s.grid
    return {
        "name": s.name,
        "description": s.description,
        "rows": g.rows, "cols": g.cols, "ncells": g.ncells,
        "obstacles": sorted(g.obstacles),
        "free_cells": list(g.free_cells),
        "robots": {r.name: {"initial": list(r.initial)} for r in s.robots},
        "targets": {t.name: {"cell": t.cell, "deadline": t.deadline,
                             "after": list(s.predecessors(t.name))} for t in s.targets},
        "order": [list(p) for p in s.order],
        "chains": [list(c) for c in s.chains],
        "max_steps": s.max_steps,
        "steps_bound": s.steps_bound(),
        "timer_horizon": horizon(s),
        "adjacency": {str(c): list(g.neighbors(c)) for c in g.free_cells},
    }


def render_png(s: Scenario, *, svg: bool = False) -> tuple[bytes, bytes | None]:
    """The map as PNG (and, with ``svg``, SVG) bytes: :func:`mcsynth.robots.draw.draw`
    with the robots on their start cells."""
    from mcsynth.robots.draw import draw
    return draw(s, None, svg=svg)
