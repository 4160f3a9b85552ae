"""Occupancy-grid geometry of the paper's goods-transportation case study.

The two-dimensional space is discretized as an occupancy grid (Spellini et
al., CODES+ISSS 2019, sections 2.5 and 4.1): ``rows x cols`` cells numbered
row-major from 0 (cell ``n`` is at row ``n // cols``, column ``n % cols``;
in the paper's Fig. 2 the left neighbour of cell 18 is cell 17 and the cell
above 12 is 7).  Obstacle cells keep their numbers -- a robot's
``position`` ranges over every cell -- but are never entered.

A robot moves one cell per step in one of four directions or stays; the
commands, in the order used for the ``command`` enum, are
``stay, up, down, left, right``.  Its four proximity sensors report, for
each direction, whether the neighbouring cell exists, is not an obstacle
and (when other robots are taken into account) is not occupied.

Shortest paths are breadth-first searches on the free cells (unit weights,
so BFS is Dijkstra's ``min_path`` of the paper's Algorithm 1).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np

__all__ = ["COMMANDS", "DIRECTIONS", "Grid", "UNREACHABLE"]

COMMANDS: tuple[str, ...] = ("stay", "up", "down", "left", "right")
# the directions a sensor looks into, in the order of ``Grid.sensors``
DIRECTIONS: tuple[str, ...] = ("up", "down", "left", "right")
_DELTA = {"stay": (0, 0), "up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1)}
# distance reported for cells that cannot be reached
UNREACHABLE = -1


@dataclass(frozen=True)
class Grid:
    """A ``rows x cols`` grid with static obstacles (see module docstring)."""

    rows: int
    cols: int
    obstacles: frozenset[int] = frozenset()

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise ValueError(f"a grid needs at least one row and column, "
                             f"got {self.rows}x{self.cols}")
        bad = [o for o in self.obstacles if not 0 <= o < self.rows * self.cols]
        if bad:
            raise ValueError(f"obstacle cells outside the grid: {sorted(bad)}")

    @property
    def ncells(self) -> int:
        return self.rows * self.cols

    @property
    def free_cells(self) -> tuple[int, ...]:
        return tuple(c for c in range(self.ncells) if c not in self.obstacles)

    def is_free(self, cell: int) -> bool:
        """True iff ``cell`` lies in the grid and is not an obstacle."""
        return 0 <= cell < self.ncells and cell not in self.obstacles

    def coords(self, cell: int) -> tuple[int, int]:
        """``(row, col)`` of ``cell``."""
        return divmod(cell, self.cols)

    def cell(self, row: int, col: int) -> int:
        return row * self.cols + col

    def neighbor(self, cell: int, direction: str) -> int | None:
        """The cell next to ``cell`` in ``direction`` (a command), or None at the border.

        Obstacles are returned like any other cell; use :meth:`move` for
        where a robot actually ends up.
        """
        dr, dc = _DELTA[direction]
        r, c = self.coords(cell)
        r, c = r + dr, c + dc
        if 0 <= r < self.rows and 0 <= c < self.cols:
            return self.cell(r, c)
        return None

    def neighbors(self, cell: int) -> tuple[int, ...]:
        """The free cells adjacent to ``cell`` (up, down, left, right order)."""
        out = []
        for d in DIRECTIONS:
            m = self.neighbor(cell, d)
            if m is not None and m not in self.obstacles:
                out.append(m)
        return tuple(out)

    def open_directions(self, cell: int) -> tuple[str, ...]:
        """The directions from ``cell`` into a free cell (ignoring robots)."""
        return tuple(d for d in DIRECTIONS if self.is_open(cell, d))

    def is_open(self, cell: int, direction: str) -> bool:
        m = self.neighbor(cell, direction)
        return m is not None and m not in self.obstacles

    def move(self, cell: int, command: str) -> int:
        """Where a robot at ``cell`` is after ``command``: blocked moves stay put."""
        if command not in _DELTA:
            raise ValueError(f'unknown command "{command}", '
                             f'the commands are: {", ".join(COMMANDS)}')
        if command == "stay":
            return cell
        m = self.neighbor(cell, command)
        return cell if m is None or m in self.obstacles else m

    def sensors(self, cell: int, occupied: Iterable[int] = ()) -> tuple[bool, bool, bool, bool]:
        """``(up, down, left, right)``: is the neighbouring cell free to enter?

        A direction is False at the grid border, towards an obstacle and
        towards a cell in ``occupied`` (other robots' positions).
        """
        occ = set(occupied)
        vals = []
        for d in DIRECTIONS:
            m = self.neighbor(cell, d)
            vals.append(m is not None and m not in self.obstacles and m not in occ)
        return (vals[0], vals[1], vals[2], vals[3])

    def _bfs(self, start: int, step: Callable[[int], Iterable[int]]) -> np.ndarray:
        """BFS distances from ``start`` over ``step`` (a cell's next cells), -1 if unreached."""
        dist = np.full(self.ncells, UNREACHABLE, dtype=np.int64)
        if not self.is_free(start):
            return dist
        dist[start] = 0
        queue = deque([start])
        while queue:
            c = queue.popleft()
            for m in step(c):
                if dist[m] == UNREACHABLE:
                    dist[m] = dist[c] + 1
                    queue.append(m)
        return dist

    def shortest_path_lengths(self, source: int) -> np.ndarray:
        """BFS distances from ``source`` to every cell (``UNREACHABLE`` = -1)."""
        return self._bfs(source, self.neighbors)

    def distances_to(self, dest: int) -> np.ndarray:
        """BFS distances from every cell to ``dest`` (``UNREACHABLE`` = -1).

        The same as :meth:`shortest_path_lengths` from ``dest`` where moves
        are symmetric; on one-way lanes (:class:`~mcsynth.robots.lanes.LaneGrid`)
        the search follows the moves backwards.
        """
        def back(c: int) -> Iterable[int]:
            for d in DIRECTIONS:
                m = self.neighbor(c, d)
                if m is not None and self.is_free(m) and c in self.neighbors(m):
                    yield m
        return self._bfs(dest, back)

    def distance_matrix(self) -> np.ndarray:
        """All-pairs BFS distances, ``(ncells, ncells)``, -1 where unreachable."""
        return np.stack([self.shortest_path_lengths(s) for s in range(self.ncells)])

    def shortest_path(self, source: int, dest: int) -> tuple[int, ...] | None:
        """One shortest path ``source .. dest`` (cells, both ends included), or None."""
        dist = self.distances_to(dest)
        if dist[source] == UNREACHABLE:
            return None
        path = [source]
        c = source
        while c != dest:
            c = next(m for m in self.neighbors(c) if dist[m] == dist[c] - 1)
            path.append(c)
        return tuple(path)

    def components(self) -> list[frozenset[int]]:
        """Connected components of the free cells."""
        seen: set[int] = set()
        comps = []
        for s in self.free_cells:
            if s in seen:
                continue
            d = self.shortest_path_lengths(s)
            comp = frozenset(int(c) for c in np.nonzero(d >= 0)[0])
            seen |= comp
            comps.append(comp)
        return comps
