"""One-way traffic lanes on an occupancy grid: a strongly connected orientation.

Robust robots that meet head-on wait for each other forever: each one's
contract assumes the other eventually frees the cell it wants.  A one-way
orientation of the grid's edges makes that meeting impossible (no two
robots ever want each other's cells), and a *strongly connected* one keeps
every cell reachable from every other.  Robbins' theorem (1939) says a
connected graph has such an orientation iff it has no bridge.

The orientation here is Manhattan-street style: every row is one-way,
alternating east/west, every column one-way, alternating south/north
(:func:`orient`, which tries the four phase choices and keeps the first
that is strongly connected on the free cells).  Obstacles can break that
(a dead-end spur, a bridge); every edge between two strongly connected
components of the best choice is then made two-way, which joins the
components (the free cells are connected) and leaves head-on meetings
possible only on those edges (:attr:`LaneGrid.two_way`).

:class:`LaneGrid` is a :class:`~mcsynth.robots.grid.Grid` whose
``is_open``, ``move``, ``neighbors`` and ``sensors`` respect the lanes:
a move against a lane is like a move into a wall (the robot stays), a
sensor against a lane reads blocked, and shortest paths are directed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from mcsynth.robots.grid import DIRECTIONS, Grid

__all__ = ["LaneGrid", "orient", "lane_edges"]


@dataclass(frozen=True)
class LaneGrid(Grid):
    """A grid whose moves follow one-way lanes: ``closed`` holds the forbidden (cell, direction)."""

    closed: frozenset[tuple[int, str]] = frozenset()
    # edges (a, b), a < b, open both ways (joining components the one-way rule split)
    two_way: frozenset[tuple[int, int]] = frozenset()

    def is_open(self, cell: int, direction: str) -> bool:
        return (cell, direction) not in self.closed and super().is_open(cell, direction)

    def move(self, cell: int, command: str) -> int:
        m = super().move(cell, command)
        return m if command == "stay" or self.is_open(cell, command) else cell

    def neighbors(self, cell: int) -> tuple[int, ...]:
        """The cells one move from ``cell`` along the lanes (up, down, left, right order)."""
        out = []
        for d in DIRECTIONS:
            if self.is_open(cell, d):
                m = self.neighbor(cell, d)
                assert m is not None
                out.append(m)
        return tuple(out)

    def sensors(self, cell: int, occupied: Iterable[int] = ()) -> tuple[bool, bool, bool, bool]:
        occ = set(occupied)
        v = [self.is_open(cell, d) and self.neighbor(cell, d) not in occ for d in DIRECTIONS]
        return (v[0], v[1], v[2], v[3])


def lane_edges(grid: Grid) -> list[tuple[int, int]]:
    """The directed edges ``(a, b)`` a robot may move along."""
    out = []
    for a in grid.free_cells:
        for d in DIRECTIONS:
            if grid.is_open(a, d):
                b = grid.neighbor(a, d)
                assert b is not None
                out.append((a, b))
    return out


def _manhattan(grid: Grid, row_phase: int, col_phase: int) -> frozenset[tuple[int, str]]:
    closed = set()
    for n in grid.free_cells:
        r, c = grid.coords(n)
        east = (r + row_phase) % 2 == 0
        south = (c + col_phase) % 2 == 0
        closed.add((n, "left" if east else "right"))
        closed.add((n, "up" if south else "down"))
    return frozenset(closed)


def orient(grid: Grid) -> LaneGrid:
    """Manhattan lanes on ``grid`` (see the module docstring), strongly connected."""
    import networkx as nx

    best: tuple[int, LaneGrid, list[set[int]]] | None = None
    for rp in (0, 1):
        for cp in (0, 1):
            lg = LaneGrid(grid.rows, grid.cols, grid.obstacles, _manhattan(grid, rp, cp))
            g = nx.DiGraph()
            g.add_nodes_from(grid.free_cells)
            g.add_edges_from(lane_edges(lg))
            sccs = [set(x) for x in nx.strongly_connected_components(g)]
            if best is None or len(sccs) < best[0]:
                best = (len(sccs), lg, sccs)
            if len(sccs) <= 1:
                return lg
    assert best is not None
    _, lg, sccs = best
    comp = {c: i for i, s in enumerate(sccs) for c in s}
    closed = set(lg.closed)
    two = set()
    for a in grid.free_cells:
        for d in DIRECTIONS:
            b = grid.neighbor(a, d)
            if b is not None and grid.is_free(b) and comp[a] != comp[b]:
                closed.discard((a, d))
                two.add((min(a, b), max(a, b)))
    return LaneGrid(grid.rows, grid.cols, grid.obstacles, frozenset(closed), frozenset(two))
