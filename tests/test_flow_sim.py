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
            deadlines: dict[str, int] | None = None, blind: bool = False) -> ComposedSystem:
    table = MachineTable.from_mealy(policy_mealy(grid, list(grid.free_cells), robust=robust,
                                                 blind=blind))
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


def test_a_claimed_cell_reads_occupied_for_the_robots_listed_after() -> None:
    # 0 1 2 / 3 4 5 / 6 7 8: r1 crosses 3 -> 4 -> 5, r2 crosses 1 -> 4 -> 7; both
    # want cell 4 at step 0: r1 (listed first) claims it, r2's down sensor reads
    # occupied, so r2 waits instead of colliding, then follows once 4 is left
    grid = Grid(3, 3)
    sys_ = _system(grid, [["a"], ["b"]], {"a": 5, "b": 7})
    tr = run_trace(sys_, [3, 1], horizon=30)
    assert tr.status is Status.OK
    assert not tr.sensors[0, 1, 1]                     # r2, down, step 0: claimed
    assert tr.sensors[0, 0, 3]                         # r1, right, step 0: free
    assert tr.cells[:, 1].tolist() == [1, 1, 1, 4, 7]
    assert tr.reached == {0: 2, 1: 4}
    # the claim is by priority: listed the other way round, r1 is the one that waits
    swapped = _system(grid, [["b"], ["a"]], {"a": 5, "b": 7})
    tr2 = run_trace(swapped, [1, 3], horizon=30)
    assert tr2.status is Status.OK and tr2.reached == {1: 2, 0: 4}


def test_robots_ignoring_their_sensors_collide_and_the_later_one_is_refused() -> None:
    grid = Grid(3, 3)
    sys_ = _system(grid, [["a"], ["b"]], {"a": 5, "b": 7}, blind=True)
    tr = run_trace(sys_, [3, 1], horizon=30)
    assert tr.status is Status.COLLISION and tr.fail_step == 1
    # C_E lets the first robot in and refuses the second: r2 is the one that breaks
    assert (tr.robot, tr.other) == (1, 0)
    assert (tr.cells[1] == [4, 1]).all()
    assert not tr.sensors[0, 1, 1]                     # r2 moved against its sensor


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
@pytest.mark.parametrize("blind", [False, True])
def test_batch_agrees_with_one_run_at_a_time(fleet: int, blind: bool,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    # fleet 0 forces the occupancy-grid path that large fleets take
    import mcsynth.flow.simulate as sim
    monkeypatch.setattr(sim, "SMALL_FLEET", fleet)
    grid = Grid(3, 3, frozenset({4}))
    sys_ = _system(grid, [["a", "c"], ["b"], []], {"a": 8, "b": 0, "c": 2}, before={"c": ["b"]},
                   blind=blind)
    free = grid.free_cells
    ics = np.array([p for p in itertools.product(free, repeat=3) if len(set(p)) == 3])
    res, _ = run_batch(sys_, ics, horizon=60, chunk=7)
    for k, ic in enumerate(ics):
        tr = run_trace(sys_, ic, horizon=60)
        assert (int(res.status[k]), int(res.step[k])) == (int(tr.status), tr.fail_step)
    kinds = {Status(int(s)) for s in res.status}
    # robots that obey their sensors never collide; blind ones do
    assert Status.OK in kinds and (Status.COLLISION in kinds) == blind


@pytest.mark.parametrize("fleet", [6, 0])
def test_sensor_obeying_robots_never_share_swap_or_follow_into_a_cell(
        fleet: int, monkeypatch: pytest.MonkeyPatch) -> None:
    import mcsynth.flow.simulate as sim
    monkeypatch.setattr(sim, "SMALL_FLEET", fleet)
    grid = Grid(3, 3)
    sys_ = _system(grid, [["a"], ["b"], ["c"]], {"a": 8, "b": 0, "c": 2})
    ics = [p for p in itertools.product(grid.free_cells, repeat=3)
           if len(set(p)) == 3 and not {8, 0, 2} & set(p)]
    for ic in ics:
        tr = run_trace(sys_, ic, horizon=40)
        assert tr.status in (Status.OK, Status.CYCLE)
        for k in range(1, tr.cells.shape[0]):
            now, before = tr.cells[k].tolist(), tr.cells[k - 1].tolist()
            assert len(set(now)) == 3
            # a robot only enters a cell that no robot held the step before
            for i in range(3):
                if now[i] != before[i]:
                    assert now[i] not in before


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


def test_the_simulated_sensors_satisfy_the_sensor_guarantees_of_c_e() -> None:
    # the claim semantics is the same in the simulator and in C_E: evaluate C_E's sensor
    # clauses (sensor' <-> free' & no earlier robot entering) on every recorded transition
    from mcsynth.flow.compose import compose
    from mcsynth.logic.ast import conj
    from mcsynth.logic.evaluate import compile_formula
    from mcsynth.robots.contracts import environment_contract
    from mcsynth.robots.grid import COMMANDS
    from mcsynth.robots.scenario import parse_scenario
    s = parse_scenario('name = "x"\nmap = """\nA . B\n. . .\n. C .\n"""\n'
                       '[robots]\nr1 = "A"\nr2 = "B"\nr3 = "C"\n'
                       '[targets]\na = 8\nb = 6\nc = 1\n')
    m = policy_mealy(s.grid, list(s.grid.free_cells), robust=True)
    system = compose(s, {r: m for r in s.robot_names}, {"r1": ["a"], "r2": ["b"], "r3": ["c"]})
    ce = environment_contract(s)
    sens = [c.formula for c in ce.guarantees.safety if c.name and c.name.startswith("sensors_")]
    f = compile_formula(conj(sens), {v.name: v for v in ce.variables})
    claims = 0
    for ic in list(itertools.permutations(s.grid.free_cells, 3))[::5]:
        tr = run_trace(system, ic, horizon=30)
        S = tr.cells.shape[0]
        if S < 2:
            continue
        a: dict[str, np.ndarray] = {}
        for i, r in enumerate(s.robot_names):
            a[f"position_{r}'"] = tr.cells[1:, i]
            a[f"command_{r}'"] = np.array([COMMANDS.index(("up", "down", "left", "right", "stay")[d])
                                           for d in tr.commands[1:, i]])
            for k, d in enumerate(("up", "down", "left", "right")):
                a[f"sensor_{d}_{r}'"] = tr.sensors[1:, i, k].astype(np.int64)
        for p in range(s.grid.ncells):
            a[f"free_{p}'"] = (tr.cells[1:] != p).all(axis=1).astype(np.int64)
        assert np.asarray(f(a), dtype=bool).all(), ic
        occupied = [(tr.cells[k] == int(system.world.nbr[tr.cells[k, i], d])).any()
                    for k in range(1, S) for i in range(3) for d in range(4)
                    if system.world.nbr[tr.cells[k, i], d] >= 0 and not tr.sensors[k, i, d]]
        claims += occupied.count(False)
    assert claims > 0          # some sensor read a claimed (not occupied) cell
