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


@pytest.mark.parametrize("seed", range(6))
def test_closed_form_factors_over_robots_that_share_no_cell(seed: int) -> None:
    # groups of robots on separate cell ranges (some chained through a shared cell only)
    rng = random.Random(50 + seed)
    sets: list[list[int]] = []
    for g in range(rng.randint(2, 4)):
        lo = 10 * g
        for _ in range(rng.randint(1, 3)):
            sets.append(rng.sample(range(lo, lo + 5), rng.randint(1, 3)))
    rng.shuffle(sets)
    brute = sum(1 for p in itertools.product(*sets) if len(set(p)) == len(p))
    assert count_initial_conditions(sets) == brute == admissible_initial_conditions(sets).shape[0]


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
    return run_flow(load_scenario(SCEN / "flow_corridor_swap.toml"), FlowOptions(robust=False, max_allocations=3))


@pytest.fixture(scope="module")
def corridor_robust() -> FlowResult:
    # Algorithm 1's allocation only: Z3's next one passes (r1 pushes r2 to the far end and
    # back, mcsynth.robots.traffic; tests/test_traffic.py)
    return run_flow(load_scenario(SCEN / "flow_corridor_swap.toml"),
                    FlowOptions(robust=True, max_allocations=1))


def _neighbours_in_row(tr_cells: np.ndarray) -> bool:
    a, b = (int(c) for c in tr_cells)
    return abs(a - b) == 1


def test_corridor_swap_breaks_the_paper_robot_contract_and_blames_the_robot_on_its_way(
        corridor_plain: FlowResult) -> None:
    r = corridor_plain
    assert r.verdict == "fails"
    assert len(r.tried) == 3 and not any(v.passed for _, v in r.tried)
    v = r.validation
    assert v is not None and v.failure is not None
    f = v.failure
    # not a deadlock: the paper's C_R assumes nobody in the way.  r2 rests on pick_right
    # (cell 8: drop_left waits for drop_right) and r1 comes up beside it on its way to D
    assert f.kind == "assumption" and f.step == 7
    assert f.trace.cells[f.step].tolist() == [6, 8]
    b = f.blame
    # the robot that cannot progress, the cell it wants (the parked robot's), the step
    assert (b.robot, b.cell, b.other, b.step) == ("r1", 8, "r2", 7)
    assert "r1 cannot pass parked robot r2" in f.message
    # the clause broken is the parked robot's: its C_R assumed the cell beside it free
    assert b.contract == "C_R_r2" and b.side == "assumption"
    assert b.clause is not None and b.clause.name == "sensors_r2_8"
    assert b.clause in r.contracts["C_R_r2"].assumptions.safety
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
    assert (task, dl) == ("far", 3) and earliest == 6   # the shortest path, exactly
    # Algorithm 1 too: refused before synthesis, the same earliest step (mcsynth.robots.traffic)
    greedy = run_flow(s)
    assert greedy.verdict == "infeasible" and greedy.conflict is not None
    assert greedy.conflict.earliest == smt.conflict.earliest and greedy.validation is None


_CROSSING = '''
name = "crossing"
map = """
. A .
B . b
. a .
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
south = "a"
east = "b"
'''


@pytest.fixture(scope="module")
def crossing(tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("crossing") / "crossing.toml"
    p.write_text(_CROSSING)
    return p


def test_robust_robots_crossing_one_cell_wait_for_the_claim_instead_of_colliding(
        crossing: Path) -> None:
    # r1 goes 1 -> 4 -> 7, r2 goes 3 -> 4 -> 5: both command into cell 4 at step 0.  When
    # every robot read only occupancy, both entered it and collided; now r1 (listed first)
    # claims it, r2 reads it occupied, waits, and crosses behind r1.
    r = run_flow(load_scenario(crossing), FlowOptions(robust=True, max_allocations=1))
    assert dict(r.tried[0][0].robots) == {"r1": ("south",), "r2": ("east",)}
    assert r.verdict == "validated"
    v = r.validation
    assert v is not None and v.counts == {"ok": 1} and v.example is not None
    tr = v.example
    cells = tr.cells.tolist()
    assert cells[1] == [4, 3]               # r1 in the crossing, r2 held back
    assert not tr.sensors[0, 1, 3]          # r2's right sensor at step 0: claimed by r1
    assert cells[-1] == [7, 5]
    assert all(len(set(c)) == 2 for c in cells)


def test_a_claimed_cell_breaks_the_plain_robot_contract_and_the_blame_names_the_claim(
        crossing: Path) -> None:
    r = run_flow(load_scenario(crossing), FlowOptions(robust=False, max_allocations=1))
    v = r.validation
    assert v is not None and v.failure is not None
    f = v.failure
    assert f.kind == "assumption" and f.step == 0
    # the plain C_R assumes the sensors show the static map only: a claim breaks it
    assert f.blame.contract == "C_R_r2" and f.blame.side == "assumption"
    # at step 0: the initial sensor assumption
    assert f.blame.clause is not None and f.blame.clause.name == "sensors_init_r2_3"
    assert f.blame.clause in r.contracts["C_R_r2"].assumptions.init
    assert "r1 was entering it" in f.blame.message


def test_a_robot_moving_against_its_sensor_collides_and_breaks_its_own_guarantee(
        crossing: Path) -> None:
    from mcsynth.flow.compose import compose
    from mcsynth.flow.validate import validate
    from mcsynth.robots.contracts import robot_contract
    from test_flow_helpers import policy_mealy
    s = load_scenario(crossing)
    blind = policy_mealy(s.grid, list(s.grid.free_cells), robust=False, blind=True)
    system = compose(s, {"r1": blind, "r2": blind}, {"r1": ["south"], "r2": ["east"]})
    contracts = {f"robot:{x}": robot_contract(s, x, robust=True) for x in s.robot_names}
    v = validate(system, [x.initial for x in s.robots], horizon=40, robots=s.robot_names,
                 contracts=contracts)
    assert not v.passed and v.failure is not None
    f = v.failure
    assert f.kind == "collision"
    # r2 moved into the cell r1 claimed: r2 broke its guarantee, r1 got the cell
    assert f.blame.contract == "C_Rrobust_r2" and f.blame.side == "guarantee"
    assert f.blame.clause is not None and f.blame.clause.name == "obey_right_r2"
    assert f.blame.clause in contracts["robot:r2"].guarantees.safety
    assert list(f.trace.cells[f.step]) == [4, 3]


def test_one_shared_machine_serves_every_robot() -> None:
    s = load_scenario(SCEN / "flow_two_rooms.toml")
    r = run_flow(s, FlowOptions(robust=False, shared=True))
    assert r.verdict == "validated"
    assert all(r.synthesis[x].get("shared") for x in s.robot_names)
    m1, m2 = (r.machines[x] for x in s.robot_names)
    assert m1.meta["shared_from"] == m2.meta["shared_from"]   # one synthesis ...
    assert [v.name for v in m2.inputs] == [v.name for v in r.contracts["C_R_r2"].inputs]
    assert r.validation is not None and r.validation.initial_conditions == 8
