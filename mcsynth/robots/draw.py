"""The map pictures: ``scenario show --png``, the flow's ``paths.png`` and its counterexample.

One drawing for the three, with matplotlib (Agg backend, imported only
when a picture is drawn, so loading this module costs nothing):

* sized to the map: a cell is at least :data:`MIN_CELL_PX` pixels and the
  long side at least :data:`MIN_LONG_PX`, so labels stay readable up to
  64x64 maps;
* one colour, marker and name per robot (:func:`robot_style`: golden-ratio
  hues over three saturation/brightness levels and eight markers, so 50+
  robots stay apart and r1 and r11 differ);
* each robot's path with an arrow on every move and, at every target it
  reaches, the step (``T3@12``);
* one-way lanes (``traffic = "lanes"``) as small grey arrows on every edge
  a robot may take;
* order (dashed arrow from the earlier target), chains (a solid line
  through the chained targets) and deadlines (``<=50`` by the name);
* on a failure, the blocked robot (red ring), what is in its way (the
  robot or cell, red cross) and the step, also in the title;
* a legend beside the map; :func:`draw` returns PNG and SVG bytes.

:func:`failure_marks` (who is blocked by what) reads only the run's
trace and the grid, so the picture and the replay (:mod:`mcsynth.flow.replay`)
say the same.
"""

from __future__ import annotations

import colorsys
import io
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from mcsynth.robots.grid import DIRECTIONS, Grid
from mcsynth.robots.scenario import Scenario

__all__ = ["robot_style", "robot_color", "MARKERS", "FailureMark", "failure_marks", "blame_marks", "draw", "PictureJob",
           "lane_arrows", "MIN_CELL_PX", "MIN_LONG_PX"]

MIN_CELL_PX = 22
MIN_LONG_PX = 800
DPI = 100
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "h")
_GOLDEN = 0.618033988749895
# (saturation, value) levels cycled every eight robots
_LEVELS = ((0.85, 0.80), (0.55, 0.60), (0.95, 0.50))


def _plain(text: str) -> str:
    """``text`` as literal characters: matplotlib reads ``$...$`` as math (and fails on
    unbalanced dollars), and names and titles are free text."""
    return text.replace("$", r"\$")


def robot_color(i: int) -> str:
    """Robot ``i``'s colour (hex): golden-ratio hue steps, three brightness levels."""
    h = (0.58 + i * _GOLDEN) % 1.0
    s, v = _LEVELS[(i // len(MARKERS)) % len(_LEVELS)]
    r, g, b = colorsys.hsv_to_rgb(h, s, v)
    return "#%02x%02x%02x" % (round(r * 255), round(g * 255), round(b * 255))


def robot_style(i: int) -> tuple[str, str]:
    """Robot ``i``'s (colour, matplotlib marker)."""
    return robot_color(i), MARKERS[i % len(MARKERS)]


@dataclass(frozen=True)
class FailureMark:
    """One blocked robot of a failing run: where, at which step, and what is in its way."""

    robot: int
    step: int
    cell: int
    blocker_cell: int = -1       # the cell it could not enter (-1: unknown)
    blocker_robot: int = -1      # the robot in (or entering) that cell (-1: none or an obstacle)

    def describe(self, robots: Sequence[str]) -> str:
        """One line: ``r3 blocked at step 4 in cell 9 by r5 in cell 10``."""
        name = robots[self.robot] if 0 <= self.robot < len(robots) else str(self.robot)
        text = f"{name} blocked at step {self.step} in cell {self.cell}"
        if self.blocker_robot >= 0:
            text += f" by {robots[self.blocker_robot]} in cell {self.blocker_cell}"
        elif self.blocker_cell >= 0:
            text += f" by cell {self.blocker_cell}"
        return text


def failure_marks(g: Grid, trace: Any) -> list[FailureMark]:
    """The blocked robots of a failing :class:`~mcsynth.flow.simulate.Trace` (empty if it passed).

    A collision names both robots (the second is in the way); otherwise the
    robot the simulator stopped on (``trace.robot``) or, for a deadlock or
    livelock found as a repeated state, every robot still heading for a
    target it has not reached; each one's obstacle is the first neighbour
    its sensors read occupied although the map has it open, and the robot
    standing there (or, failing one, entering it at that step).
    """
    from mcsynth.flow.simulate import Status

    st = Status(int(trace.status))
    if st in (Status.OK, Status.RUNNING):
        return []
    S, R = trace.cells.shape
    s = min(max(int(trace.fail_step), 0), S - 1)
    if st is Status.COLLISION and trace.robot >= 0:
        b = int(trace.other)
        cell = int(trace.cells[s, b]) if b >= 0 else -1
        return [FailureMark(int(trace.robot), s, int(trace.cells[s, trace.robot]), cell, b)]
    if trace.robot >= 0:
        robots = [int(trace.robot)]
    else:
        robots = [r for r in range(R) if int(trace.goals[s, r]) >= 0 and bool(trace.released[s, r])]
    out = []
    for r in robots:
        c = int(trace.cells[s, r])
        bc, br = -1, -1
        for k, d in enumerate(DIRECTIONS):
            nb = g.neighbor(c, d)
            if nb is None or not g.is_free(nb) or bool(trace.sensors[s, r, k]):
                continue
            bc = nb
            # a robot in the cell, else one whose command of this step takes it there
            hit = [q for q in range(R) if q != r and int(trace.cells[s, q]) == nb]
            hit += [q for q in range(R) if q != r and 0 <= int(trace.commands[s, q]) < 4
                    and g.move(int(trace.cells[s, q]), DIRECTIONS[int(trace.commands[s, q])]) == nb]
            br = hit[0] if hit else -1
            break
        out.append(FailureMark(r, s, c, bc, br))
    return out


def blame_marks(s: Scenario, trace: Any, failure: Any = None) -> list[FailureMark]:
    """The failure marks of a failing run, from the validator's blame when it names a robot.

    The validator (:class:`mcsynth.flow.validate.Blame`) knows which robot
    could not make progress, the cell it wanted, the robot in the way and
    the step; the pictures and the replay show exactly that.  A failure
    whose blame names no robot falls back to :func:`failure_marks`.
    """
    if trace is None:
        return []
    b = getattr(failure, "blame", None)
    names = list(s.robot_names)
    if b is None or b.robot not in names:
        return failure_marks(s.grid, trace)
    r = names.index(b.robot)
    S = trace.cells.shape[0]
    # marked at the step the run fails (where the picture and the replay open); the
    # blame's own step may be earlier (stuck "from step 5 on")
    step = getattr(failure, "step", None)
    if step is None:
        step = b.step if b.step is not None else int(trace.fail_step)
    at = min(max(int(step), 0), S - 1)
    return [FailureMark(r, int(step), int(trace.cells[at, r]),
                        -1 if b.cell is None else int(b.cell),
                        names.index(b.other) if b.other in names else -1)]


def lane_arrows(g: Grid) -> list[tuple[int, int]]:
    """The one-way moves ``(a, b)`` of a lane grid (both directions of a two-way edge); [] otherwise."""
    from mcsynth.robots.lanes import LaneGrid, lane_edges

    return lane_edges(g) if isinstance(g, LaneGrid) else []


def _xy(g: Grid, cell: int) -> tuple[float, float]:
    row, col = g.coords(cell)
    return col + 0.5, row + 0.5


def draw(s: Scenario, cells: np.ndarray | None = None, *, title: str = "",
         trace: Any = None, svg: bool = True,
         marks: Sequence[FailureMark] | None = None) -> tuple[bytes, bytes | None]:
    """The map (and each robot's path in ``cells``, (steps, robots)) as PNG and SVG bytes.

    ``trace`` (a :class:`~mcsynth.flow.simulate.Trace`) adds the step at
    which each target was reached and, for a failing run, the failure marks:
    ``marks`` (the validator's, :func:`blame_marks`), or else those
    :func:`failure_marks` reads off the run.  Without ``cells`` the robots
    sit on their start cells.
    """
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    g = s.grid
    n = max(g.rows, g.cols)
    cell_px = max(MIN_CELL_PX, MIN_LONG_PX / n)
    cw = cell_px / DPI                                   # inches per cell
    R = len(s.robots)
    legend_rows = R + len(s.targets) + 8
    per_col = max(12, int(g.rows * cell_px / 15) - 2)
    ncol = max(1, -(-legend_rows // per_col))
    legend_w = 3.0 * ncol
    map_w, map_h = g.cols * cw, g.rows * cw
    fig = Figure(figsize=(map_w + legend_w + 0.6, max(map_h + 0.9, 3.0)), dpi=DPI)
    fw, fh = fig.get_size_inches()
    ax = fig.add_axes((0.4 / fw, 0.3 / fh, map_w / fw, map_h / fh))
    ax.set_xlim(0, g.cols)
    ax.set_ylim(g.rows, 0)
    ax.set_aspect("equal")
    # a font size that fits the cell: labels of 3-4 characters in one cell
    fs = float(np.clip(cell_px * 0.30, 6.5, 14.0))
    if cell_px >= 40:       # the cells carry their numbers (below)
        ax.set_xticks([])
        ax.set_yticks([])
    else:                   # row and column numbers on the sides
        step_ticks = max(1, int(np.ceil(n / 16)))
        ax.set_xticks(np.arange(0, g.cols, step_ticks) + 0.5,
                      [str(c) for c in range(0, g.cols, step_ticks)], fontsize=7)
        ax.set_yticks(np.arange(0, g.rows, step_ticks) + 0.5,
                      [str(r) for r in range(0, g.rows, step_ticks)], fontsize=7)
        ax.tick_params(length=0, pad=2)
    # obstacles as one collection of unit squares: vector in the SVG, and no image to
    # resample and encode (an imshow of the map cost a third of the drawing)
    squares = [[(c, r), (c + 1, r), (c + 1, r + 1), (c, r + 1)]
               for r, c in (g.coords(o) for o in sorted(g.obstacles))]
    if squares:
        ax.add_collection(PolyCollection(squares, facecolors="#3a3a3a", edgecolors="none",
                                         zorder=0))
    lw = 0.4 if n > 24 else 0.7
    ax.vlines(np.arange(1, g.cols), 0, g.rows, colors="#c8c8c8", linewidth=lw, zorder=1)
    ax.hlines(np.arange(1, g.rows), 0, g.cols, colors="#c8c8c8", linewidth=lw, zorder=1)
    if cell_px >= 40:
        for c in range(g.ncells):
            x, y = _xy(g, c)
            ax.text(x - 0.45, y - 0.45, str(c), fontsize=fs * 0.55, va="top", ha="left",
                    color="white" if c in g.obstacles else "#8a8a8a", zorder=2)
    handles: list[Any] = []
    arrows = lane_arrows(g)
    if arrows:
        xs, ys, us, vs = [], [], [], []
        for a, b in arrows:
            (xa, ya), (xb, yb) = _xy(g, a), _xy(g, b)
            # a short arrow near the edge's middle, off-centre to its right so the two
            # directions of a two-way edge sit apart
            dx, dy = xb - xa, yb - ya
            xs.append((xa + xb) / 2 - 0.12 * dx - 0.18 * dy)
            ys.append((ya + yb) / 2 - 0.12 * dy + 0.18 * dx)
            us.append(0.24 * dx)
            vs.append(0.24 * dy)
        ax.quiver(xs, ys, us, vs, angles="xy", scale_units="xy", scale=1, units="xy",
                  color="#8c8c8c", width=0.03, headwidth=5, headlength=5, headaxislength=4.5,
                  zorder=2)
        handles.append(Line2D([], [], color="#9a9a9a", marker=r"$\rightarrow$", linestyle="",
                              markersize=10, label="one-way lane"))
    # the mission: order arrows, chains, deadlines
    tcell = {t.name: t.cell for t in s.targets}
    for first, then in s.order:
        (xa, ya), (xb, yb) = _xy(g, tcell[first]), _xy(g, tcell[then])
        ax.annotate("", xy=(xb, yb), xytext=(xa, ya), zorder=3,
                    arrowprops=dict(arrowstyle="-|>", linestyle=(0, (3, 2)), color="#6b4f00",
                                    linewidth=1.0, shrinkA=fs * 0.9, shrinkB=fs * 0.9,
                                    connectionstyle="arc3,rad=0.2"))
    for ch in s.chains:
        for first, then in zip(ch, ch[1:]):
            (xa, ya), (xb, yb) = _xy(g, tcell[first]), _xy(g, tcell[then])
            ax.annotate("", xy=(xb, yb), xytext=(xa, ya), zorder=5.5,
                        arrowprops=dict(arrowstyle="-", color="#7b2cbf", linewidth=2.4, alpha=0.7,
                                        shrinkA=fs * 0.9, shrinkB=fs * 0.9,
                                        connectionstyle="arc3,rad=-0.25"))
    if s.order:
        handles.append(Line2D([], [], color="#6b4f00", linestyle=(0, (3, 2)), label="order: A -> B"))
    if s.chains:
        handles.append(Line2D([], [], color="#7b2cbf", linewidth=2.4, alpha=0.7,
                              label="chain: one robot does both"))
    reached = _reached(s, cells, trace)
    star = fs * 1.9
    for t in s.targets:
        x, y = _xy(g, t.cell)
        ax.plot(x, y, marker="*", markersize=star, color="#f5b800", markeredgecolor="#8a6500",
                markeredgewidth=0.6, zorder=4, linestyle="")
        label = t.name + (f" \u2264{t.deadline}" if t.deadline is not None else "")
        when = reached.get(t.name)
        if when is not None:
            label += f" @{when[1]}"
        # names of odd columns above the star, so the names of neighbours do not collide
        up = g.coords(t.cell)[1] % 2 == 1
        ax.text(x, y + (-0.30 if up else 0.48), _plain(label), fontsize=max(7.5, fs * 0.72), ha="center",
                va="bottom" if up else "bottom", zorder=8,
                color="black" if when is None else when[0], fontweight="bold",
                bbox=dict(boxstyle="round,pad=0.1", facecolor="white", edgecolor="none", alpha=0.75))
    handles.append(Line2D([], [], marker="*", color="#f5b800", markeredgecolor="#8a6500",
                          linestyle="", markersize=12,
                          label="target (\u2264 deadline, @ step reached)"))
    handles.append(Patch(facecolor="#3a3a3a", label="obstacle"))
    # paths
    if cells is not None and cells.size:
        S = cells.shape[0]
        for r in range(min(R, cells.shape[1])):
            color, _ = robot_style(r)
            off = (r - (R - 1) / 2) * min(0.07, 0.36 / max(R, 1))
            xy = np.array([_xy(g, int(c)) for c in cells[:, r]]) + off
            ax.plot(xy[:, 0], xy[:, 1], color=color, linewidth=max(1.2, cell_px / 20), alpha=0.85,
                    zorder=5, solid_joinstyle="round")
            moved = np.nonzero((np.diff(xy, axis=0) != 0).any(axis=1))[0]
            if moved.size:
                p0, p1 = xy[moved], xy[moved + 1]
                mid = (p0 + p1) / 2
                d = (p1 - p0) * 0.3
                ax.quiver(mid[:, 0] - d[:, 0] / 2, mid[:, 1] - d[:, 1] / 2, d[:, 0], d[:, 1],
                          angles="xy", scale_units="xy", scale=1, units="xy", color=color,
                          zorder=6, width=max(0.02, 1.2 / cell_px), headwidth=8, headlength=9,
                          headaxislength=8)
            ax.plot(xy[-1, 0], xy[-1, 1], marker="o", markersize=fs * 0.7, color="white",
                    markeredgecolor=color, markeredgewidth=2.0, zorder=6)
        del S
        handles.append(Line2D([], [], marker="o", color="white", markeredgecolor="#555555",
                              markeredgewidth=2.0, linestyle="", markersize=8,
                              label="end of a path (arrows: moves)"))
    # robots at their start cells
    ms = float(np.clip(cell_px * 0.55, 8, 30))
    for i, rb in enumerate(s.robots):
        color, marker = robot_style(i)
        starts = [int(cells[0, i])] if cells is not None and cells.size and i < cells.shape[1] \
            else list(rb.initial)
        fixed = len(starts) == 1
        for c in starts:
            x, y = _xy(g, c)
            ax.plot(x, y, marker=marker, markersize=ms, color=color if fixed else "white",
                    markeredgecolor=color if not fixed else "black",
                    markeredgewidth=0.8 if fixed else 1.6, zorder=7, linestyle="")
            if cell_px >= 36:      # the name fits in the marker
                ax.text(x, y, _plain(rb.name), fontsize=fs * (0.62 if len(rb.name) > 2 else 0.75),
                        ha="center", va="center", color="white" if fixed else color,
                        fontweight="bold", zorder=8)
            else:                  # beside it, readable
                right = x < g.cols - 2.5
                ax.text(x + (0.6 if right else -0.6), y, _plain(rb.name), fontsize=8,
                        ha="left" if right else "right", va="center", color=color,
                        fontweight="bold", zorder=8,
                        bbox=dict(boxstyle="round,pad=0.08", facecolor="white", edgecolor="none",
                                  alpha=0.8))
        handles.append(Line2D([], [], marker=marker, color=color, markeredgecolor="black",
                              linestyle="-" if cells is not None else "", markersize=9,
                              label=_plain(rb.name) + ("" if fixed else " (one of its start cells)")))
    # the failure
    if trace is not None:
        if marks is None:
            marks = failure_marks(g, trace)
        for m in marks:
            x, y = _xy(g, m.cell)
            ax.plot(x, y, marker="o", markersize=ms * 1.7, markerfacecolor="none",
                    markeredgecolor="red", markeredgewidth=2.5, zorder=9, linestyle="")
            ax.text(x, y - 0.55, f"blocked @{m.step}", color="red", fontsize=max(8.0, fs * 0.75),
                    ha="left" if x < 3 else "right" if x > g.cols - 3 else "center",
                    va="bottom", fontweight="bold", zorder=10,
                    bbox=dict(boxstyle="round,pad=0.1", facecolor="white", edgecolor="red",
                              alpha=0.85))
            if m.blocker_cell >= 0:
                bx, by = _xy(g, m.blocker_cell)
                ax.plot(bx, by, marker="X", markersize=ms * 0.9, color="red",
                        markeredgecolor="white", zorder=9, linestyle="")
                ax.annotate("", xy=(bx, by), xytext=(x, y), zorder=9,
                            arrowprops=dict(arrowstyle="-|>", color="red", linewidth=2,
                                            shrinkA=ms * 0.6, shrinkB=ms * 0.5))
        if marks:
            handles.append(Line2D([], [], marker="o", markerfacecolor="none", markeredgecolor="red",
                                  markeredgewidth=2, linestyle="", markersize=11,
                                  label="blocked robot"))
            handles.append(Line2D([], [], marker="X", color="red", linestyle="", markersize=10,
                                  label="in its way"))
            lines = [m.describe(s.robot_names) for m in marks[:3]]
            title = "\n".join([title] + lines) if title else "\n".join(lines)
    head = title or f"{s.name}: {g.rows}x{g.cols}, {R} robots, {len(s.targets)} targets"
    fig.text(0.4 / fw, 1 - 0.08 / fh, _plain(head), fontsize=11, va="top", ha="left")
    legend_x = (0.4 + map_w + 0.2) / fw
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(legend_x, 1 - 0.3 / fh),
               ncol=ncol, fontsize=8.5, frameon=False, handlelength=1.6, borderaxespad=0,
               title=_plain(_mission_note(s)), title_fontsize=8.5, alignment="left")
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=DPI, pil_kwargs={"compress_level": 1})
    out_svg = None
    if svg:
        buf = io.BytesIO()
        fig.savefig(buf, format="svg")
        out_svg = buf.getvalue()
    return png.getvalue(), out_svg


def _mission_note(s: Scenario) -> str:
    parts = []
    if s.max_steps is not None:
        parts.append(f"mission within {s.max_steps} steps")
    if s.traffic == "lanes":
        parts.append("one-way lanes")
    return "; ".join(parts)


def _reached(s: Scenario, cells: np.ndarray | None, trace: Any) -> dict[str, tuple[str, int]]:
    """Target name -> (colour of the robot that reached it, step), from the trace."""
    if trace is None or cells is None:
        return {}
    out = {}
    names = s.target_names
    for k, step in getattr(trace, "reached", {}).items():
        k, step = int(k), int(step)
        if not 0 <= k < len(names) or step >= cells.shape[0]:
            continue
        cell = s.target(names[k]).cell
        who = [r for r in range(cells.shape[1]) if int(cells[step, r]) == cell]
        out[names[k]] = (robot_color(who[0]) if who else "black", step)
    return out


class PictureJob:
    """:func:`draw` in a child process, so the caller goes on working meanwhile.

    matplotlib's import and the drawing cost about a second of CPU.  The
    child starts at once and imports matplotlib (the flow starts it before
    synthesis, :func:`mcsynth.flow.report.prepare_pictures`), then waits for
    the arguments, pickled on its stdin (:meth:`submit`); it returns the PNG
    and SVG bytes pickled on stdout (:meth:`result`).  If the child fails,
    :meth:`result` draws in process.

    With ``warm``, a scenario, the child first draws that map once and
    throws the pictures away: the first drawing in a process costs about
    half as much again as the next (font loading, glyph and path caches),
    and the flow knows its map long before it knows the run to show, so
    that cost is paid while the parent still synthesizes, not while it
    waits for ``paths.png``.
    """

    def __init__(self, warm: Scenario | None = None) -> None:
        import pickle
        import subprocess
        import sys

        self.args: tuple[Any, ...] | None = None
        self.proc: subprocess.Popen[bytes] | None = None
        try:
            self.proc = subprocess.Popen([sys.executable, "-m", "mcsynth.robots.draw"],
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         stderr=subprocess.DEVNULL)
        except OSError:
            self.proc = None
        if warm is not None and self.proc is not None and self.proc.stdin is not None:
            try:
                self.proc.stdin.write(pickle.dumps(("warm", warm),
                                                   protocol=pickle.HIGHEST_PROTOCOL))
                self.proc.stdin.flush()
            except (OSError, pickle.PicklingError):
                self.close()

    def submit(self, s: Scenario, cells: np.ndarray | None, *, title: str = "",
               trace: Any = None, svg: bool = True,
               marks: Sequence[FailureMark] | None = None) -> "PictureJob":
        """Send the arguments of :func:`draw` to the child (once)."""
        import pickle

        self.args = (s, cells, title, trace, svg, None if marks is None else list(marks))
        if self.proc is not None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.write(pickle.dumps(("draw", self.args),
                                                   protocol=pickle.HIGHEST_PROTOCOL))
                self.proc.stdin.close()
            except (OSError, pickle.PicklingError):
                self.close()
        return self

    def result(self) -> tuple[bytes, bytes | None]:
        """The (PNG, SVG) bytes: the child's, or drawn here if the child failed."""
        import pickle

        assert self.args is not None, "submit() first"
        if self.proc is not None:
            assert self.proc.stdout is not None
            out = self.proc.stdout.read()
            self.proc.stdout.close()
            ok = self.proc.wait() == 0
            self.proc = None
            if ok:
                try:
                    png, svg = pickle.loads(out)
                    return png, svg
                except (pickle.UnpicklingError, ValueError, EOFError):
                    pass
        s, cells, title, trace, svg, marks = self.args
        return draw(s, cells, title=title, trace=trace, svg=svg, marks=marks)

    def close(self) -> None:
        """Stop the child (a flow that ends without pictures)."""
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None


def _child() -> None:
    """The child of :class:`PictureJob`: imports first, then pickled requests in, pictures out.

    Requests are ``("warm", scenario)`` (draw the map, keep nothing) and
    one ``("draw", arguments of draw)``, whose pictures go to stdout.
    """
    import pickle
    import sys

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.figure  # noqa: F401  (imported while the parent still computes)
    import matplotlib.lines  # noqa: F401
    import matplotlib.patches  # noqa: F401

    while True:
        try:
            kind, data = pickle.load(sys.stdin.buffer)
        except EOFError:        # the parent went away without a picture to draw
            return
        if kind == "warm":
            draw(data, None, svg=True)
            continue
        s, cells, title, trace, svg, marks = data
        sys.stdout.buffer.write(pickle.dumps(draw(s, cells, title=title, trace=trace, svg=svg,
                                                  marks=marks),
                                             protocol=pickle.HIGHEST_PROTOCOL))
        return


if __name__ == "__main__":
    _child()
