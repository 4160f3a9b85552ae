"""The composed simulator: closed-form travel, failure kinds, batch == one-by-one."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mcsynth.flow.simulate import (
    ComposedSystem, MachineTable, RobotPort, Schedule, Status, run_batch, run_trace)
from mcsynth.robots.grid import Grid
from test_flow_helpers import policy_mealy, world_of

_CMD_DIR = np.array([4, 0, 1, 2, 3], dtype=np.int64)   # stay, up, down, left, right


def _port(name: str, grid: Grid, table: MachineTable, task_cells: list[int]) -> RobotPort:
    C = grid.ncells
    hold = np.array([c if grid.is_free(c) else -1 for c in range(C)], dtype=np.int64)
    return RobotPort(name, table, 0, (1, 2, 3, 4), 5, (), 0, 0, _CMD_DIR,
                     np.arange(C, dtype=np.int64), np.asarray(task_cells, dtype=np.int64), hold)


def _system(grid: Grid, robots: list[list[str]], tasks: dict[str, int], *, robust: bool = True,
            before: dict[str, list[str]] | None = None,
            deadlines: dict[str, int] | None = None) -> ComposedSystem:
    table = MachineTable.from_mealy(policy_mealy(grid, list(grid.free_cells), robust=robust))
    names = list(tasks)
    cells = [tasks[t] for t in names]
    ports = tuple(_port(f"r{i + 1}", grid, table, cells) for i in range(len(robots)))
    sched = Schedule.build(names, cells, robots, before or {}, deadlines or {})
    return ComposedSystem(world_of(grid), ports, sched)


def test_single_robot_reaches_its_tasks_in_bfs_time() -> None:
    grid = Grid(4, 4, frozenset({5, 6}))
    sys_ = _system(grid, [["a", "b"]], {"a": 15, "b": 4})
    dist = grid.distance_matrix()
    starts = np.array([[c] for c in grid.free_cells if c not in (15, 4)])
    res, _ = run_batch(sys_, starts, horizon=100)
    assert (res.status == Status.OK).all()
    # one hand-over step: the next target arrives the step after the first is reached
    assert (res.step == dist[starts[:, 0], 15] + 1 + dist[15, 4]).all()


def test_head_on_in_a_corridor_is_a_deadlock() -> None:
    grid = Grid(1, 4)
    sys_ = _system(grid, [["a"], ["b"]], {"a": 3, "b": 0})
    tr = run_trace(sys_, [0, 3], horizon=50)
    assert tr.status is Status.CYCLE
    # they meet in the middle and wait for each other forever
    assert set(tr.cells[-1]) == {1, 2}
    assert tr.loop_start >= 0 and (tr.cells[tr.loop_start] == tr.cells[-1]).all()


def test_non_robust_robot_breaks_its_assumption_next_to_another_robot() -> None:
    grid = Grid(1, 4)
    sys_ = _system(grid, [["a"], ["b"]], {"a": 3, "b": 0}, robust=False)
    tr = run_trace(sys_, [0, 3], horizon=50)
    assert tr.status is Status.ASSUMPTION
    assert tr.fail_step == 1


def test_two_robots_entering_one_cell_collide() -> None:
    grid = Grid(1, 3)
    sys_ = _system(grid, [["a"], ["b"]], {"a": 2, "b": 0})
    tr = run_trace(sys_, [0, 2], horizon=20)
    assert tr.status is Status.COLLISION and tr.fail_step == 1
    # C_E lets the first robot in and refuses the second: r2 is the one that breaks
    assert (tr.robot, tr.other) == (1, 0)
    assert (tr.cells[1] == [1, 2]).all()


def test_order_waits_for_release_and_deadline_is_checked() -> None:
    grid = Grid(3, 3)
    before = {"b": ["a"]}
    sys_ = _system(grid, [["a"], ["b"]], {"a": 8, "b": 2}, before=before)
    tr = run_trace(sys_, [0, 6], horizon=50)
    assert tr.status is Status.OK
    assert tr.reached[0] == 4          # r1: 0 -> 8
    assert tr.reached[1] == 4 + 4      # r2 waits at 6 until a is reached, then 6 -> 2
    late = _system(grid, [["a"], ["b"]], {"a": 8, "b": 2}, before=before, deadlines={"b": 7})
    tr2 = run_trace(late, [0, 6], horizon=50)
    assert tr2.status is Status.DEADLINE and tr2.other == 1 and tr2.fail_step == 8


@pytest.mark.parametrize("fleet", [6, 0])
def test_batch_agrees_with_one_run_at_a_time(fleet: int, monkeypatch: pytest.MonkeyPatch) -> None:
    # fleet 0 forces the occupancy-grid path that large fleets take
    import mcsynth.flow.simulate as sim
    monkeypatch.setattr(sim, "SMALL_FLEET", fleet)
    grid = Grid(3, 3, frozenset({4}))
    sys_ = _system(grid, [["a", "c"], ["b"], []], {"a": 8, "b": 0, "c": 2}, before={"c": ["b"]})
    free = grid.free_cells
    ics = np.array([p for p in itertools.product(free, repeat=3) if len(set(p)) == 3])
    res, _ = run_batch(sys_, ics, horizon=60, chunk=7)
    for k, ic in enumerate(ics):
        tr = run_trace(sys_, ic, horizon=60)
        assert (int(res.status[k]), int(res.step[k])) == (int(tr.status), tr.fail_step)
    kinds = {Status(int(s)) for s in res.status}
    assert kinds >= {Status.OK, Status.COLLISION}


@pytest.mark.parametrize("robust", [True, False])
def test_machine_table_lookup_matches_mealy_step(robust: bool) -> None:
    grid = Grid(2, 3)
    m = policy_mealy(grid, [0, 5], robust=robust)
    t = MachineTable.from_mealy(m)
    rng = np.random.default_rng(0)
    nodes = rng.integers(0, m.n_nodes, 200)
    cand = m.state[rng.integers(0, m.n_nodes, 200), :len(m.inputs)]
    got = t.lookup(nodes, t.encode(cand))
    for n, c, g in zip(nodes, cand, got):
        want = m.step(int(n), c)
        assert (-1 if want is None else want) == g
