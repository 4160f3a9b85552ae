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


def test_reference_machines_through_the_scenario_wiring_travel_in_bfs_time() -> None:
    from mcsynth.flow.compose import robot_port, world_of as scen_world
    from mcsynth.flow.reference import policy_mealy as reference
    from mcsynth.robots import load_scenario
    from conftest import ENCODINGS

    s = load_scenario(ENCODINGS / "scenarios" / "paper_fig2.toml")
    tasks = s.target_names
    cells = [s.target(t).cell for t in tasks]
    world = scen_world(s.grid)
    ports = {r: robot_port(r, reference(s.grid, s.allowed_targets(r), robust=False, suffix=r),
                           s, tasks) for r in s.robot_names}
    tt = travel_times(ports, world, {r: s.robot(r).initial for r in s.robot_names}, tasks, cells)
    dist = s.grid.distance_matrix()
    assert all(g.steps == dist[g.src_cell, g.dst_cell] for g in tt.legs)
