"""Priority make-way (mcsynth.robots.traffic): open floors and corridors without deadlock.

Real synthesis, real simulation, real validation over every admissible
initial condition; the CLI as a real process where the exit code and the
written design matter.  Open floors of seeds whose Algorithm 1 allocation
deadlocked head-on before the rule (robots waiting for each other forever)
now validate with that allocation; a robot resting in a corridor makes way;
a mission in which a robot blocks a dead end is refused before synthesis,
naming the robot, the cells and the reason.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mcsynth.bench.scaling import Instance, scenario_text
from mcsynth.flow.pipeline import FlowOptions, run_flow
from mcsynth.robots.scenario import load_scenario, parse_scenario
from mcsynth.robots.traffic import SCHEME, dead_end_conflicts

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "encodings" / "scenarios"

# two robots swap ends of a one-wide corridor with a side pocket below cell 5
_SWAP = '''
name = "swap_pocket"
map = """
d p A . . . . B q D
# # # # # . # # # #
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
pick_left = "p"
drop_left = "d"
pick_right = "q"
drop_right = "D"
[mission]
chains = [["pick_left", "drop_right"], ["pick_right", "drop_left"]]
'''


@pytest.mark.parametrize("size, robots, targets, seed", [(10, 4, 8, 3), (10, 6, 12, 1)])
def test_open_floors_that_deadlocked_validate_with_algorithm_1(size: int, robots: int,
                                                               targets: int, seed: int) -> None:
    # before priority make-way: r3 waited forever behind r4 parked on its target (10/4/8
    # seed 3), r2 and r5 met head-on and both waited (10/6/12 seed 1)
    s = parse_scenario(scenario_text(Instance("open", size, size, robots, targets), seed),
                       "open.toml")
    r = run_flow(s, FlowOptions(max_allocations=1))
    assert r.verdict == "validated", r.validation.failure if r.validation else r.notes
    assert r.allocation is not None and r.allocation.method == "greedy"
    # robots that only wait deadlock on it; the flow's repair, make-way, passes it
    assert [a.method for a, _ in r.tried] == ["greedy, robots only wait", "greedy"]
    first = r.tried[0][1]
    assert first.failure is not None and first.failure.kind == "deadlock"
    assert first.scheme != SCHEME and any(n.startswith("repair:") for n in r.notes)
    v = r.validation
    assert v is not None and v.scheme == SCHEME
    # someone was asked to make way on the way (the rule did something)
    assert v.example is not None and v.example.make_way is not None
    assert bool(v.example.make_way.any())


def test_open_floor_flow_json_names_algorithm_1_and_the_scheme(tmp_path: Path) -> None:
    src = tmp_path / "open.toml"
    src.write_text(scenario_text(Instance("open", 10, 10, 4, 8), 3))
    out = tmp_path / "d"
    p = subprocess.run([sys.executable, "-m", "mcsynth", "flow", str(src), "-o", str(out),
                        "-q", "--no-ros", "--max-allocations", "1"],
                       cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    data = json.loads((out / "flow.json").read_text())
    assert data["allocation"]["method"] == "greedy" and data["allocator"] == "greedy"
    assert data["traffic"] == SCHEME
    assert f"- traffic: {SCHEME}" in (out / "validation.md").read_text()


def test_a_resting_robot_in_a_corridor_makes_way_into_the_pocket() -> None:
    s = load_scenario(SCEN / "corridor_make_way.toml")
    assert dead_end_conflicts(s) == []
    r = run_flow(s, FlowOptions(max_allocations=1))
    assert r.verdict == "validated", r.validation.failure if r.validation else r.notes
    assert r.allocation is not None and r.allocation.method == "greedy"
    assert r.allocation.robots == {"r1": ("pick", "drop"), "r2": ()}
    ex = r.validation.example if r.validation else None
    assert ex is not None and ex.make_way is not None
    start = s.robot("r2").initial[0]
    col = ex.cells[:, 1]
    # r2 was asked, left its start cell for r1 and came back to it
    asked = np.nonzero(ex.make_way[:, 1])[0]
    assert asked.size and int(col[int(asked[0]) + 1]) != start
    assert int(col[-1]) == start
    # r1 crossed r2's start cell on its way to the drop-off
    assert start in set(int(c) for c in ex.cells[:, 0])


def test_a_head_on_swap_in_a_corridor_with_a_pocket_validates() -> None:
    s = parse_scenario(_SWAP, "swap_pocket.toml")
    r = run_flow(s, FlowOptions(max_allocations=1))
    assert r.verdict == "validated", r.validation.failure if r.validation else r.notes
    ex = r.validation.example if r.validation else None
    assert ex is not None and ex.make_way is not None
    # r2 (listed second) was asked and stepped into the pocket (cell 15) to let r1 pass
    assert 15 in set(int(c) for c in ex.cells[:, 1])
    assert bool(ex.make_way[:, 1].any()) and not bool(ex.make_way[:, 0].any())


def test_the_swap_without_a_pocket_still_fails_with_a_deadlock_at_the_corridor_end() -> None:
    # no cell to make way into: r2 is pushed to the corridor's end and r1 cannot reach it
    r = run_flow(load_scenario(SCEN / "flow_corridor_swap.toml"), FlowOptions(max_allocations=1))
    f = r.validation.failure if r.validation else None
    assert f is not None and f.kind == "deadlock"
    b = f.blame
    assert (b.robot, b.cell, b.other) == ("r1", 9, "r2")
    # r2 stands on the end from step 12 on; the state repeats at step 17
    assert b.step == 12 == f.trace.loop_start and f.step == 17
    assert b.clause is not None and b.clause.name == "free_again_right_r1"
    assert b.clause in r.contracts["C_Rrobust_r1"].assumptions.justice
    assert f.violated is not None and f.violated.name == "reach_target_r1"
    assert "r2 was asked to make way, make_way_r2, but cell 9 has no free neighbour" in b.message


def test_a_robot_blocking_a_dead_end_is_refused_before_synthesis() -> None:
    s = load_scenario(SCEN / "corridor_dead_end.toml")
    r = run_flow(s)
    assert r.verdict == "infeasible" and r.machines == {} and r.validation is None
    c = r.conflict
    assert c is not None and c.kind == "dead end"      # type: ignore[union-attr]
    assert c.robots == ("r2", "r1")                     # type: ignore[union-attr]
    assert c.cells == (1, 0) and c.target == "drop"     # type: ignore[union-attr]
    assert "robot r2 stands in cell 1 of the dead end 3, 2, 1, 0" in c.message
    assert "cannot make way (no free cell beyond drop)" in c.message
    assert "step 16 at the earliest" in c.message and "by step 12" in c.message
    # the clause that cannot be kept: C_M's deadline of the drop-off
    assert c.clause == "deadline_drop"                  # type: ignore[union-attr]
    assert any(cl.name == "deadline_drop" for cl in r.contracts["C_M"].guarantees.safety)


def test_the_cli_refuses_the_dead_end_with_exit_3_and_the_reason(tmp_path: Path) -> None:
    out = tmp_path / "d"
    p = subprocess.run([sys.executable, "-m", "mcsynth", "flow", str(SCEN / "corridor_dead_end.toml"),
                        "-o", str(out), "-q", "--no-ros"], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 3, p.stdout + p.stderr
    assert "corridor_dead_end: infeasible" in p.stdout
    assert "robot r2 stands in cell 1 of the dead end" in p.stdout
    assert "refused before synthesis" in p.stdout
    data = json.loads((out / "flow.json").read_text())
    assert data["verdict"] == "infeasible"


def test_the_dead_end_with_a_later_deadline_is_not_refused() -> None:
    # r2 can do the pick-up and the drop-off itself by step 16
    text = (SCEN / "corridor_dead_end.toml").read_text().replace("deadline = 12", "deadline = 16")
    s = parse_scenario(text, "later.toml")
    assert dead_end_conflicts(s) == []


def test_the_corridor_swap_passes_with_the_allocation_that_pushes_through() -> None:
    # Algorithm 1 sends each robot to the pick-up behind it and they meet head-on; Z3's next
    # allocation sends r1 right and r2 left: r1 pushes r2 to the far end, then r2 follows r1
    # the swap without its order (drop_right before drop_left), which rules this allocation out
    text = (SCEN / "flow_corridor_swap.toml").read_text().replace(
        'order = [["drop_right", "drop_left"]]\n', "")
    r = run_flow(parse_scenario(text, "swap.toml"), FlowOptions(max_allocations=2))
    assert r.verdict == "validated"
    # robots that only wait fail both; with the make-way repair the second passes
    assert [(a.method, v.passed) for a, v in r.tried] == [
        ("greedy, robots only wait", False), ("smt-makespan, robots only wait", False),
        ("greedy", False), ("smt-makespan", True)]
    assert r.allocation is not None
    assert r.allocation.robots == {"r1": ("pick_right", "drop_left"),
                                   "r2": ("pick_left", "drop_right")}


def _cm_agrees_with_the_run(s, tr) -> int:  # type: ignore[no-untyped-def]
    """Evaluate C_M's waiting_/make_way_ clauses on every step of a recorded run; count them."""
    from mcsynth.logic.evaluate import compile_formula
    from mcsynth.robots.contracts import mission_contract
    cm = mission_contract(s, make_way=True)
    byname = {v.name: v for v in cm.variables}
    R = len(s.robot_names)
    S = tr.cells.shape[0]
    vals: dict[str, np.ndarray] = {}
    for i, r in enumerate(s.robot_names):
        vals[f"position_{r}"] = tr.cells[:, i]
        vals[f"target_{r}"] = tr.targets[:, i]
        vals[f"make_way_{r}"] = tr.make_way[:, i].astype(np.int64)
    for c in s.grid.free_cells:
        w = np.full(S, R, dtype=np.int64)
        for t in range(1, S):
            for q in range(R):
                if tr.cells[t, q] == c == tr.cells[t - 1, q] and tr.targets[t, q] != c:
                    w[t] = q
                    break
        vals[f"waiting_{c}"] = w
    clauses = [c for c in cm.guarantees.safety
               if c.name and c.name.startswith(("make_way_", "waiting_"))]
    assert clauses
    checked = 0
    for c in clauses:
        f = compile_formula(c.formula, byname)
        for t in range(1, S):
            a = {}
            for n, arr in vals.items():
                a[n], a[n + "'"] = int(arr[t - 1]), int(arr[t])
            assert bool(f(a)), (c.name, t)
            checked += 1
    for c in cm.guarantees.init:
        if c.name and c.name.startswith("init_make_way_"):
            f = compile_formula(c.formula, byname)
            assert bool(f({n: int(arr[0]) for n, arr in vals.items()})), c.name
    return checked


def test_the_mission_contract_raises_make_way_exactly_where_the_simulator_does() -> None:
    s = parse_scenario(scenario_text(Instance("open", 10, 10, 4, 8), 3), "open.toml")
    r = run_flow(s, FlowOptions(max_allocations=1))
    ex = r.validation.example if r.validation else None
    assert ex is not None and ex.make_way is not None and bool(ex.make_way.any())
    assert _cm_agrees_with_the_run(s, ex) > 1000


def test_make_way_is_a_repair_a_mission_that_validates_without_it_never_pays_for_it() -> None:
    # Table 1's flagship row validates with robots that only wait: one synthesis, no
    # make_way input (priority make-way multiplies the robot game about fourfold)
    r = run_flow(load_scenario(SCEN / "table1_16_2_2.toml"))
    assert r.verdict == "validated" and len(r.tried) == 1
    assert r.validation is not None and r.validation.scheme != SCHEME
    assert not any(n.startswith("repair:") for n in r.notes)
    assert all("make_way" not in {v.name.rsplit("_", 1)[0] for v in m.inputs}
               for m in r.machines.values())
    forced = run_flow(load_scenario(SCEN / "table1_16_2_2.toml"), FlowOptions(make_way=True))
    assert forced.verdict == "validated"
    assert forced.validation is not None and forced.validation.scheme == SCHEME

