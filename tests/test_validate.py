"""Validation: closed-form coverage, a passing design, the corridor swap built to fail."""

from __future__ import annotations

import itertools
import random
from pathlib import Path

import numpy as np
import pytest

from mcsynth.flow.pipeline import FlowOptions, FlowResult, run_flow
from mcsynth.flow.validate import admissible_initial_conditions, count_initial_conditions
from mcsynth.robots import load_scenario

SCEN = Path(__file__).resolve().parent.parent / "encodings" / "scenarios"


@pytest.mark.parametrize("seed", range(8))
def test_initial_conditions_match_the_closed_form(seed: int) -> None:
    rng = random.Random(seed)
    sets = [rng.sample(range(12), rng.randint(1, 6)) for _ in range(rng.randint(1, 4))]
    ics = admissible_initial_conditions(sets)
    brute = {p for p in itertools.product(*sets) if len(set(p)) == len(p)}
    assert {tuple(int(c) for c in row) for row in ics} == brute
    assert ics.shape[0] == len(brute) == count_initial_conditions(sets)


@pytest.fixture(scope="module")
def two_rooms() -> FlowResult:
    return run_flow(load_scenario(SCEN / "flow_two_rooms.toml"))


def test_passing_scenario_covers_every_initial_condition(two_rooms: FlowResult) -> None:
    r = two_rooms
    assert r.verdict == "validated"
    a1, a2 = (set(x.initial) for x in r.scenario.robots)
    closed = len(a1) * len(a2) - len(a1 & a2)
    assert closed == 8
    assert r.validation is not None
    assert r.validation.initial_conditions == closed == r.expected_initial_conditions
    assert r.validation.counts == {"ok": closed}
    # every task reached no later than the estimate plus the slack of real runs
    assert set(r.validation.worst_finish) == set(r.scenario.target_names)


@pytest.fixture(scope="module")
def corridor_plain() -> FlowResult:
    return run_flow(load_scenario(SCEN / "flow_corridor_swap.toml"), FlowOptions(max_allocations=3))


@pytest.fixture(scope="module")
def corridor_robust() -> FlowResult:
    return run_flow(load_scenario(SCEN / "flow_corridor_swap.toml"),
                    FlowOptions(robust=True, max_allocations=2))


def _neighbours_in_row(tr_cells: np.ndarray) -> bool:
    a, b = (int(c) for c in tr_cells)
    return abs(a - b) == 1


def test_corridor_swap_fails_with_a_deadlock_blamed_on_the_robot_contract(
        corridor_plain: FlowResult) -> None:
    r = corridor_plain
    assert r.verdict == "fails"
    assert len(r.tried) == 3 and not any(v.passed for _, v in r.tried)
    v = r.validation
    assert v is not None and v.failure is not None
    f = v.failure
    assert f.kind == "deadlock"
    # the robots stop when they meet: each C_R assumed the cell ahead free
    assert _neighbours_in_row(f.trace.cells[f.step])
    stuck = r.scenario.robot_names[f.trace.robot]
    other = [n for n in r.scenario.robot_names if n != stuck][0]
    assert f.blame.contract == f"C_R_{stuck}" and f.blame.side == "assumption"
    assert f.blame.clause is not None and f.blame.clause.name is not None
    assert f.blame.clause.name.startswith(f"sensors_{stuck}_")
    assert f"but {other} was there" in f.blame.message
    # the clause really is in the robot's contract
    assert f.blame.clause in r.contracts[f"C_R_{stuck}"].assumptions.safety
    assert f.violated is not None and f.violated in r.contracts["C_S"].guarantees.justice


def test_robust_variant_waits_forever_and_blames_the_eventually_free_assumption(
        corridor_robust: FlowResult) -> None:
    r = corridor_robust
    assert r.verdict == "fails"
    v = r.validation
    assert v is not None and v.failure is not None
    f = v.failure
    assert f.kind == "deadlock"
    tr = f.trace
    # a repeated global state with nobody moving, face to face in the corridor
    assert tr.loop_start >= 0
    assert (tr.cells[tr.loop_start:] == tr.cells[-1]).all()
    assert _neighbours_in_row(tr.cells[-1])
    name = f.blame.contract
    assert name.startswith("C_Rrobust_")
    robot = name.removeprefix("C_Rrobust_")
    i = r.scenario.robot_names.index(robot)
    towards = "right" if tr.cells[-1][i] < tr.cells[-1][1 - i] else "left"
    assert f.blame.clause is not None and f.blame.clause.name == f"free_again_{towards}_{robot}"
    assert f.blame.clause in r.contracts[name].assumptions.justice


_LATE = '''
name = "late"
map = """
A . . . . . 1
"""
[robots]
r1 = "A"
[targets]
far = { at = "1", deadline = 3 }
'''


def test_unmeetable_deadline(tmp_path: Path) -> None:
    p = tmp_path / "late.toml"
    p.write_text(_LATE)
    s = load_scenario(p)
    smt = run_flow(s, FlowOptions(allocator="smt"))
    assert smt.verdict == "infeasible" and smt.conflict is not None
    assert smt.conflict.core == ("deadline far",)
    (task, dl, earliest), = smt.conflict.earliest
    assert (task, dl) == ("far", 3) and earliest > 6
    greedy = run_flow(s)
    assert greedy.verdict == "fails"
    assert greedy.validation is not None and greedy.validation.failure is not None
    assert greedy.validation.failure.kind == "deadline"
    assert greedy.validation.failure.blame.contract == "C_M"


_CLASH = '''
name = "clash"
map = """
x a A . B b y
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
pick_a = "a"
pick_b = "b"
east = "y"
west = "x"
[mission]
chains = [["pick_a", "east"], ["pick_b", "west"]]
'''


def test_two_robots_claiming_one_cell_blame_the_later_robots_movement_assumption(
        tmp_path: Path) -> None:
    p = tmp_path / "clash.toml"
    p.write_text(_CLASH)
    r = run_flow(load_scenario(p), FlowOptions(max_allocations=1))
    # each robot picks up beside it, then crosses the three free cells between them
    assert dict(r.tried[0][0].robots) == {"r1": ("pick_a", "east"), "r2": ("pick_b", "west")}
    v = r.validation
    assert v is not None and v.failure is not None
    f = v.failure
    assert f.kind == "collision"
    assert f.blame.contract == "C_R_r2" and f.blame.side == "assumption"
    assert f.blame.clause is not None and f.blame.clause.name == "move_r2_4_left"
    assert f.blame.clause in r.contracts["C_R_r2"].assumptions.safety
    assert f.violated is not None and f.violated.name == "no_collision_r1_r2_3"
    assert list(f.trace.cells[f.step]) == [3, 4]


def test_one_shared_machine_serves_every_robot() -> None:
    s = load_scenario(SCEN / "flow_two_rooms.toml")
    r = run_flow(s, FlowOptions(shared=True))
    assert r.verdict == "validated"
    assert all(r.synthesis[x].get("shared") for x in s.robot_names)
    m1, m2 = (r.machines[x] for x in s.robot_names)
    assert m1.state is m2.state                       # one machine ...
    assert [v.name for v in m2.inputs] == [v.name for v in r.contracts["C_R_r2"].inputs]
    assert r.validation is not None and r.validation.initial_conditions == 8
