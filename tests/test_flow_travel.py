"""Travel times by simulation against closed-form shortest paths."""

from __future__ import annotations

import numpy as np

from mcsynth.flow.allocate import START
from mcsynth.flow.simulate import MachineTable, RobotPort
from mcsynth.flow.travel import allocation_problem, travel_times
from mcsynth.robots.grid import Grid
from test_flow_helpers import policy_mealy, world_of

_CMD_DIR = np.array([4, 0, 1, 2, 3], dtype=np.int64)


def test_travel_times_are_the_bfs_distances_of_a_shortest_path_robot() -> None:
    grid = Grid(4, 5, frozenset({6, 7, 13}))
    cells = {"a": 0, "b": 19, "c": 12, "d": 9}
    starts = [5, 15]
    targets = sorted(set(cells.values()) | set(starts))
    m = policy_mealy(grid, targets, robust=False)
    C = grid.ncells
    port = RobotPort("r1", MachineTable.from_mealy(m), 0, (1, 2, 3, 4), 5, (), 0, 0, _CMD_DIR,
                     np.arange(C), np.array(list(cells.values())), np.full(C, -1))
    tt = travel_times({"r1": port}, world_of(grid), {"r1": starts}, list(cells), list(cells.values()))
    dist = grid.distance_matrix()
    for leg in tt.legs:
        assert leg.steps == dist[leg.src_cell, leg.dst_cell], leg
    travel = tt.travel()["r1"]
    # the allocation sees the worst admissible start
    assert travel[START, "b"] == max(dist[5, 19], dist[15, 19])
    assert len(tt.to_csv().splitlines()) == 1 + len(starts) * 4 + 4 * 3
    p = allocation_problem(["r1"], list(cells), tt, [("d", "a")], [("c", "b")], {"b": 30})
    assert p.tasks.index("d") < p.tasks.index("a") and p.chains == (("c", "b"),)
