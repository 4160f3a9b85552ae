"""Reference robot machines: shortest-path controllers built directly as Mealy machines.

A closed-form oracle for the flow (STYLE.md: "travel times against
formulas"): :func:`policy_mealy` returns, in the gr1c layout of
:class:`~mcsynth.strategy.mealy.Mealy`, the machine of a robot that moves
along a breadth-first shortest path to its target and stays on it, over
the paper's variables (sensors, ``position``, ``target`` in; ``command``
out).  Its travel times are the BFS distances, so simulation results can
be checked against :meth:`mcsynth.robots.grid.Grid.shortest_path_lengths`,
and benchmarks can run the composition without waiting for synthesis.

``robust=False`` reads C_R as the paper does (the sensors show the static
map only; any other reading has no transition); ``robust=True`` accepts
any reading at least as blocked as the map and waits when its shortest way
is blocked.  Commands obey the sensors, so the machine keeps C_R's
guarantees; it is *not* synthesized and not verified against a contract.
"""

from __future__ import annotations

import itertools
from typing import Sequence

from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.robots.grid import COMMANDS, DIRECTIONS, Grid
from mcsynth.strategy.mealy import Mealy

__all__ = ["policy_mealy"]


def policy_mealy(grid: Grid, targets: Sequence[int], *, robust: bool, suffix: str = "") -> Mealy:
    """The shortest-path machine for the target cells ``targets`` (see module docstring)."""
    C = grid.ncells
    sfx = f"_{suffix}" if suffix else ""
    inputs = (*(Variable(f"sensor_{d}{sfx}", BOOL, "env") for d in DIRECTIONS),
              Variable(f"position{sfx}", Domain.int_range(0, C - 1), "env"),
              Variable(f"target{sfx}", Domain.int_range(0, C - 1), "env"))
    outputs = (Variable(f"command{sfx}", Domain.enum(list(COMMANDS)), "sys"),)
    targets = list(dict.fromkeys(int(t) for t in targets))
    # distances *to* each target: on one-way lanes they differ from those from it
    dist = {t: grid.distances_to(t) for t in targets}
    states: list[list[int]] = []
    index: dict[tuple[int, ...], int] = {}

    readings: dict[int, list[tuple[int, ...]]] = {}
    for cell in grid.free_cells:
        static = grid.sensors(cell)
        if robust:
            opts = [(0, 1) if x else (0,) for x in static]
            readings[cell] = [tuple(x) for x in itertools.product(*opts)]
        else:
            readings[cell] = [tuple(int(x) for x in static)]

    def command(cell: int, sens: tuple[int, ...], tgt: int) -> int:
        if cell == tgt:
            return 0
        dd = dist[tgt]
        for k, name in enumerate(DIRECTIONS):
            m = grid.neighbor(cell, name)
            if m is not None and sens[k] and dd[m] >= 0 and dd[m] == dd[cell] - 1:
                return COMMANDS.index(name)
        return 0

    for cell in grid.free_cells:
        for sens in readings[cell]:
            for tgt in targets:
                key = (*sens, cell, tgt)
                index[key] = len(states)
                states.append([*key, command(cell, sens, tgt)])
    succ: list[list[int]] = []
    for st in states:
        cell, tgt = st[4], st[5]
        nxt = grid.move(cell, COMMANDS[st[-1]])
        # the target changes only once reached (C_R's keep_target assumption)
        tnext = targets if cell == tgt else [tgt]
        succ.append([index[(*s, nxt, t)] for s in readings[nxt] for t in tnext])
    return Mealy.from_lists(inputs, outputs, states, [0] * len(states),
                            list(range(len(states))), succ, meta={"reference": "shortest path"})
