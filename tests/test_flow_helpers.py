"""Hand-built robot machines and worlds for the flow tests (no synthesis needed).

``policy_mealy`` builds the Mealy machine of a shortest-path robot on a grid
in the gr1c layout: one node per (position, sensors, target) input valuation
with the policy's command as output.  ``robust=False`` gives the paper's
C_R reading (sensors report static obstacles only: any other reading has no
transition); ``robust=True`` accepts any sensor reading at least as blocked
as the map and waits when the shortest way is blocked; ``blind=True`` accepts
any reading too but ignores the sensors (it breaks C_R's guarantee of
commanding only towards free cells: the way to provoke a collision).
"""

from __future__ import annotations

import itertools

import numpy as np

from mcsynth.flow.simulate import World
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.robots.grid import COMMANDS, DIRECTIONS, Grid
from mcsynth.strategy.mealy import Mealy


def world_of(grid: Grid) -> World:
    nbr = np.full((grid.ncells, 4), -1, dtype=np.int64)
    for c in grid.free_cells:
        for d, name in enumerate(DIRECTIONS):
            m = grid.neighbor(c, name)
            if m is not None and grid.is_free(m):
                nbr[c, d] = m
    rc = np.array([grid.coords(c) for c in range(grid.ncells)], dtype=np.int64)
    free = np.array([grid.is_free(c) for c in range(grid.ncells)], dtype=bool)
    return World(nbr, rc, free)


def policy_mealy(grid: Grid, targets: list[int], *, robust: bool, blind: bool = False) -> Mealy:
    C = grid.ncells
    inputs = (Variable("position", Domain.int_range(0, C - 1), "env"),
              *(Variable(f"sensor_{d}", BOOL, "env") for d in DIRECTIONS),
              Variable("target", Domain.int_range(0, C - 1), "env"))
    outputs = (Variable("command", Domain.enum(list(COMMANDS)), "sys"),)
    dist = {t: grid.shortest_path_lengths(t) for t in targets}
    states: list[list[int]] = []
    index: dict[tuple[int, ...], int] = {}

    def readings(cell: int) -> list[tuple[int, int, int, int]]:
        static = grid.sensors(cell)
        if not robust and not blind:
            return [tuple(int(s) for s in static)]  # type: ignore[list-item]
        opts = [(0, 1) if s else (0,) for s in static]
        return [tuple(x) for x in itertools.product(*opts)]  # type: ignore[misc]

    def command(cell: int, sens: tuple[int, ...], tgt: int) -> int:
        if cell == tgt:
            return 0
        dd = dist[tgt]
        for k, name in enumerate(DIRECTIONS):
            m = grid.neighbor(cell, name)
            if m is not None and (sens[k] or blind) and dd[m] >= 0 and dd[m] == dd[cell] - 1:
                return COMMANDS.index(name)
        return 0

    for cell in grid.free_cells:
        for sens in readings(cell):
            for tgt in targets:
                key = (cell, *sens, tgt)
                index[key] = len(states)
                states.append([*key, command(cell, sens, tgt)])
    succ: list[list[int]] = []
    for st in states:
        nxt = grid.move(st[0], COMMANDS[st[-1]])
        succ.append([index[(nxt, *s, t)] for s in readings(nxt) for t in targets])
    return Mealy.from_lists(inputs, outputs, states, [0] * len(states),
                            list(range(len(states))), succ)
