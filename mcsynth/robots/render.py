"""Drawings of a scenario: text for the terminal, PNG pictures, JSON data.

The picture follows the paper's Fig. 2 (Spellini et al. 2019): the
occupancy grid with its numbered cells, obstacles, robots at their start
cells and targets as stars.  :func:`render_png` (``mcsynth scenario
show``) draws it with matplotlib; :func:`paths_png` (the flow's
``paths.png``: the map with each robot's path) draws the same map with the
numpy rasterizer of :mod:`mcsynth.robots.raster`, so writing a design
imports no plotting library.  All functions return values (``str``,
``bytes``, ``dict``); the CLI prints or writes them.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from mcsynth.robots.contracts import horizon
from mcsynth.robots.grid import Grid
from mcsynth.robots.raster import Canvas, hex_color, text_width
from mcsynth.robots.scenario import Scenario
from mcsynth.text import one_line

__all__ = ["render_text", "render_png", "scenario_data", "grid_figure", "ROBOT_COLORS",
           "paths_png", "PathsLayout"]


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


# ---------------------------------------------------------------------------
# the map with each robot's path, without matplotlib


class PathsLayout:
    """Where :func:`paths_png` puts things: cell size, map origin and picture size (pixels)."""

    def __init__(self, g: Grid, title: bool = True) -> None:
        self.cell = int(max(16, min(64, round(480 / max(g.rows, g.cols)))))
        self.margin = 8
        self.title_h = 18 if title else 0
        self.ox, self.oy = self.margin, self.margin + self.title_h
        self.width = g.cols * self.cell + 2 * self.margin
        self.height = g.rows * self.cell + self.oy + self.margin
        self.grid = g

    def center(self, cell: int, offset: float = 0.0) -> tuple[float, float]:
        """Pixel coordinates of the centre of ``cell`` (shifted by ``offset`` cells)."""
        row, col = self.grid.coords(cell)
        return (self.ox + (col + 0.5 + offset) * self.cell,
                self.oy + (row + 0.5 + offset) * self.cell)

    def path_offset(self, r: int, robots: int) -> float:
        """Robot ``r``'s path is drawn this much (in cells) off the centres, so paths stay apart."""
        return (r - (robots - 1) / 2) * min(0.08, 0.3 / max(robots, 1))


def paths_png(s: Scenario, cells: np.ndarray | None, title: str = "",
              failed_robot: int | None = None, ss: int = 2) -> bytes:
    """The map with each robot's path: ``cells`` is (steps, robots), or None for the bare map.

    Obstacles dark, cells numbered (where the numbers fit), targets as
    stars with their names, each robot's path in its colour
    (:data:`ROBOT_COLORS`) from a disc with its name at the start to a
    square at the end; with ``failed_robot``, a red cross on that robot's
    last cell.  ``ss`` is the supersampling of the shapes (anti-aliasing).
    """
    g = s.grid
    lay = PathsLayout(g, title=bool(title))
    c = lay.cell
    cv = Canvas(lay.width, lay.height, ss=ss)
    grey, edge = hex_color("#bbbbbb"), hex_color("#444444")
    for o in g.obstacles:
        row, col = g.coords(o)
        cv.rect(lay.ox + col * c, lay.oy + row * c, lay.ox + (col + 1) * c, lay.oy + (row + 1) * c,
                edge)
    x1, y1 = lay.ox + g.cols * c, lay.oy + g.rows * c
    for i in range(1, g.cols):
        x = lay.ox + i * c
        cv.rect(x - 0.5, lay.oy, x + 0.5, y1, grey)
    for i in range(1, g.rows):
        y = lay.oy + i * c
        cv.rect(lay.ox, y - 0.5, x1, y + 0.5, grey)
    black = (0.0, 0.0, 0.0)
    for x0, y0, xe, ye in ((lay.ox - 1, lay.oy - 1, x1 + 1, lay.oy), (lay.ox - 1, y1, x1 + 1, y1 + 1),
                           (lay.ox - 1, lay.oy, lay.ox, y1), (x1, lay.oy, x1 + 1, y1)):
        cv.rect(x0, y0, xe, ye, black)
    if text_width(str(g.ncells - 1)) <= c - 5:
        ink, light = hex_color("#999999"), (1.0, 1.0, 1.0)
        for cell in range(g.ncells):
            row, col = g.coords(cell)
            cv.text(lay.ox + col * c + 3, lay.oy + row * c + 3, str(cell),
                    light if cell in g.obstacles else ink)
    star, star_edge = hex_color("#f5b800"), hex_color("#8a6500")
    for t in s.targets:
        cx, cy = lay.center(t.cell)
        cv.star(cx, cy - 0.04 * c, 0.3 * c, star, star_edge, edge_width=max(1.0, c / 48))
        name = t.name
        # a long name may spill into the neighbouring cells (past two cells it is
        # cut); those of odd columns go above the star, so neighbours do not collide
        while text_width(name) > 2 * c - 4 and len(name) > 2:
            name = name[:-2] + "~"
        w = text_width(name)
        row, col = g.coords(t.cell)
        lx = min(max(cx, lay.ox + 2 + w / 2), x1 - 2 - w / 2)
        if w > c - 2 and col % 2 == 1:
            cv.text(lx, lay.oy + row * c + 12, name, black, ha="center", va="top")
        else:
            cv.text(lx, lay.oy + (row + 1) * c - 3, name, black, ha="center", va="bottom")
    if cells is not None and cells.size:
        steps, R = cells.shape
        width = max(2.0, c / 22)
        for r in range(R):
            color = hex_color(ROBOT_COLORS[r % len(ROBOT_COLORS)])
            off = lay.path_offset(r, R)
            pts = [lay.center(int(x), off) for x in cells[:, r]]
            cv.polyline(pts, width, color, alpha=0.8)
        for r in range(R):
            color = hex_color(ROBOT_COLORS[r % len(ROBOT_COLORS)])
            off = lay.path_offset(r, R)
            ex, ey = lay.center(int(cells[-1, r]), off)
            h = 0.08 * c
            cv.rect(ex - h, ey - h, ex + h, ey + h, color)
        for r in range(R):
            color = hex_color(ROBOT_COLORS[r % len(ROBOT_COLORS)])
            sx, sy = lay.center(int(cells[0, r]), lay.path_offset(r, R))
            cv.disc(sx, sy, 0.22 * c, color, edge=black, edge_width=max(1.0, c / 64))
            name = s.robot_names[r] if r < len(s.robot_names) else str(r)
            if text_width(name) <= 0.44 * c:
                cv.text(sx, sy, name, (1.0, 1.0, 1.0), ha="center", va="center")
        if failed_robot is not None:
            fx, fy = lay.center(int(cells[-1, max(failed_robot, 0)]))
            cv.cross(fx, fy, 0.25 * c, max(3.0, c / 20), hex_color("#ff0000"))
    if title:
        scale = 2 if text_width(title, 2) <= lay.width - 2 * lay.margin else 1
        if text_width(title, scale) > lay.width - 4:
            title = title[:max(1, (lay.width - 4) // 6 - 1)] + "~"
        cv.text(lay.width / 2, lay.margin + lay.title_h / 2 - 1, title, black, scale=scale,
                ha="center", va="center")
    return cv.png()
