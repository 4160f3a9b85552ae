"""Drawings of a scenario: text for the terminal, PNG with matplotlib, JSON data.

The picture follows the paper's Fig. 2 (Spellini et al. 2019): the
occupancy grid with its numbered cells, obstacles, robots at their start
cells and targets as stars.  All functions return values (``str``,
``bytes``, ``dict``); the CLI prints or writes them.
"""

from __future__ import annotations

import io
from typing import Any

from mcsynth.robots.contracts import horizon
from mcsynth.robots.grid import Grid
from mcsynth.robots.scenario import Scenario

__all__ = ["render_text", "render_png", "scenario_data", "grid_figure", "ROBOT_COLORS"]


def _cell_labels(s: Scenario) -> dict[int, list[str]]:
    labels: dict[int, list[str]] = {}
    for r in s.robots:
        mark = r.name if len(r.initial) == 1 else r.name + "?"
        for c in r.initial:
            labels.setdefault(c, []).append(mark)
    for t in s.targets:
        labels.setdefault(t.cell, []).append("*" + t.name)
    return labels


def render_text(s: Scenario, *, numbers: bool = False) -> str:
    """The map as a text grid, then a legend of robots, targets and the mission.

    ``#`` is an obstacle, ``.`` a free cell, a robot's name its start cell
    (``name?`` one of its admissible start cells), ``*name`` a target.
    With ``numbers`` the free cells show their numbers.
    """
    g = s.grid
    labels = _cell_labels(s)
    cells: list[str] = []
    for c in range(g.ncells):
        if c in g.obstacles:
            cells.append("##")
        elif c in labels:
            cells.append("/".join(labels[c]))
        else:
            cells.append(str(c) if numbers else ".")
    width = max(len(x) for x in cells)
    lines = [f"{s.name}: {g.rows}x{g.cols} grid, {g.ncells} cells "
             f"({len(g.free_cells)} free), {len(s.robots)} robots, {len(s.targets)} targets"]
    if s.description:
        lines.append(s.description)
    border = "+" + "-" * ((width + 1) * g.cols + 1) + "+"
    lines.append(border)
    for row in range(g.rows):
        chunk = cells[row * g.cols:(row + 1) * g.cols]
        lines.append("| " + " ".join(x.center(width) for x in chunk) + " |")
    lines.append(border)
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


ROBOT_COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e",
                "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f")


def grid_figure(g: Grid, *, dpi: int = 100, pad: tuple[float, float] = (0.0, 0.0),
                faint: bool = False) -> tuple[Any, Any, float]:
    """A matplotlib figure with the grid drawn: numbered cells, dark obstacles.

    Returns the figure, its axes (row 0 at the top) and a font size fitted
    to the grid.  ``pad`` adds inches of width and height (for a legend);
    ``faint`` draws lighter lines and numbers, under paths drawn on top.
    """
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    size = max(3.0, min(12.0, 0.6 * max(g.rows, g.cols)))
    fig = Figure(figsize=(size * g.cols / max(g.rows, g.cols) + pad[0], size + pad[1]), dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_xlim(0, g.cols)
    ax.set_ylim(g.rows, 0)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    fs = max(5.0, 11.0 - 0.25 * max(g.rows, g.cols))
    edge, width, off, scale, ink = (("#bbbbbb", 0.5, (0.05, 0.07), 0.6, "#999999") if faint
                                    else ("#999999", 0.6, (0.06, 0.08), 0.7, "#777777"))
    for c in range(g.ncells):
        row, col = g.coords(c)
        obstacle = c in g.obstacles
        ax.add_patch(Rectangle((col, row), 1, 1, facecolor="#444444" if obstacle else "white",
                               edgecolor=edge, linewidth=width))
        ax.text(col + off[0], row + off[1], str(c), fontsize=fs * scale, va="top", ha="left",
                color="white" if obstacle else ink)
    return fig, ax, fs


def render_png(s: Scenario, *, dpi: int = 100) -> bytes:
    """A PNG drawing of the map (cells numbered, obstacles dark, targets as stars)."""
    from matplotlib.patches import Circle

    g = s.grid
    fig, ax, fs = grid_figure(g, dpi=dpi, pad=(2.5, 0.0))
    colors = ROBOT_COLORS
    for t in s.targets:
        row, col = g.coords(t.cell)
        ax.plot(col + 0.5, row + 0.45, marker="*", markersize=fs * 2.2, color="#f5b800",
                markeredgecolor="#8a6500")
        ax.text(col + 0.5, row + 0.88, t.name, fontsize=fs * 0.8, ha="center", va="bottom")
    for i, r in enumerate(s.robots):
        color = colors[i % len(colors)]
        fixed = len(r.initial) == 1
        for c in r.initial:
            row, col = g.coords(c)
            ax.add_patch(Circle((col + 0.5, row + 0.5), 0.3, facecolor=color,
                                alpha=1.0 if fixed else 0.35, edgecolor="black", linewidth=0.6))
            ax.text(col + 0.5, row + 0.5, r.name, fontsize=fs * 0.8, ha="center", va="center",
                    color="white" if fixed else "black")
    ax.set_title(f"{s.name}: {len(s.robots)} robots, {len(s.targets)} targets", fontsize=fs + 1)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    return buf.getvalue()
