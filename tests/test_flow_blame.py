"""Each kind of failure names the robot that could not progress, the cell, the step, the clause.

Real synthesis and simulation on small scenarios: a deadlock (a robot must
pass a parked one), the paper's sensor assumption broken by the same
corridor, a collision (a machine that ignores its sensors), deadline misses
(planned late by Algorithm 1, or late because a robot waited) and an
infeasible deadline (Z3).  Also: when Algorithm 1's allocation fails and
Z3's passes, every report shows both.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from mcsynth.flow.pipeline import FlowOptions, run_flow
from mcsynth.robots.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parent.parent
SCEN = ROOT / "encodings" / "scenarios"

# r1 picks at cell 1 and must carry to cell 5 past r2, which has nothing to do
_PARKED = '''
name = "parked"
map = """
A a . B . 1
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
pick = "a"
drop = "1"
[mission]
chains = [["pick", "drop"]]
'''

# r1 goes 1 -> 4 -> 7, r2 goes 3 -> 4 -> 5; r1 (listed first) claims cell 4 at step 0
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
east = {{ at = "b", deadline = {dl} }}
'''


def test_deadlock_names_the_robot_on_its_way_the_cell_the_parked_robot_and_the_clause() -> None:
    r = run_flow(parse_scenario(_PARKED, "parked.toml"), FlowOptions(max_allocations=1))
    assert r.verdict == "fails"
    f = r.validation.failure if r.validation else None
    assert f is not None and f.kind == "deadlock"
    b = f.blame
    # r1 (not the idle r2) cannot progress: r2 made way twice (priority make-way), from
    # cell 3 to 4 and to 5, the corridor's end, where r1 wants to drop: stuck from step 10 on
    assert (b.robot, b.cell, b.other) == ("r1", 5, "r2")
    assert b.step == 10 == f.trace.loop_start
    assert "r2 was asked to make way, make_way_r2, but cell 5 has no free neighbour" in b.message
    assert b.contract == "C_Rrobust_r1" and b.side == "assumption"
    assert b.clause is not None and b.clause.name == "free_again_right_r1"
    assert b.clause in r.contracts["C_Rrobust_r1"].assumptions.justice
    # the final failure ends with the repair the flow would suggest
    assert r.notes[-1].startswith("suggested repair: one-way lanes")


def test_the_paper_contract_broken_by_a_parked_robot_blames_the_robot_that_must_pass() -> None:
    r = run_flow(parse_scenario(_PARKED, "parked.toml"),
                 FlowOptions(robust=False, max_allocations=1))
    f = r.validation.failure if r.validation else None
    assert f is not None and f.kind == "assumption" and f.step == 2
    b = f.blame
    assert (b.robot, b.cell, b.other, b.step) == ("r1", 3, "r2", 2)
    # the clause broken is the parked robot's: its C_R assumed the cell beside it free
    assert b.contract == "C_R_r2"
    assert b.clause is not None and b.clause.name == "sensors_r2_3"
    assert b.clause in r.contracts["C_R_r2"].assumptions.safety


def test_collision_names_the_robot_that_ignored_its_sensor(tmp_path: Path) -> None:
    from mcsynth.flow.compose import compose
    from mcsynth.flow.validate import validate
    from mcsynth.robots.contracts import robot_contract
    from test_flow_helpers import policy_mealy
    s = parse_scenario(_CROSSING.format(dl=9), "crossing.toml")
    blind = policy_mealy(s.grid, list(s.grid.free_cells), robust=False, blind=True)
    system = compose(s, {"r1": blind, "r2": blind}, {"r1": ["south"], "r2": ["east"]})
    contracts = {f"robot:{x}": robot_contract(s, x) for x in s.robot_names}
    v = validate(system, [x.initial for x in s.robots], horizon=40, robots=s.robot_names,
                 contracts=contracts)
    f = v.failure
    assert f is not None and f.kind == "collision" and f.step == 1
    b = f.blame
    # r2 commanded right into cell 4 at step 0, which r1 had claimed
    assert (b.robot, b.cell, b.other, b.step) == ("r2", 4, "r1", 0)
    assert b.side == "guarantee" and b.clause is not None and b.clause.name == "obey_right_r2"


def test_a_deadline_planned_too_late_is_a_deadline_miss_with_its_step() -> None:
    # below's deadline (2) is its shortest path from r1; Algorithm 1 sends r1 above first
    r = run_flow(load_scenario(SCEN / "flow_greedy_late.toml"), FlowOptions(max_allocations=1))
    f = r.validation.failure if r.validation else None
    assert f is not None and f.kind == "deadline"
    # overdue at step 3; the run followed on: r1 arrives at step 4
    assert f.step == 3
    assert "below is reached at step 4, after its deadline 2 (robot r1, cell 16)" in f.message
    b = f.blame
    assert (b.robot, b.cell, b.step) == ("r1", 16, 4)
    # Algorithm 1 itself planned below for step 4: the allocation broke C_M's guarantee
    assert b.contract == "C_M" and b.side == "guarantee"
    assert "plans below for step 4, after its deadline 2" in b.message
    assert r.notes[-1].startswith("suggested repair: a later deadline")
    assert f.violated is not None and f.violated.name == "deadline_below"


def test_a_deadline_missed_by_waiting_says_who_waited_for_whom() -> None:
    # east's deadline is its shortest path (2): met when alone, but r2 waits a step for r1
    s = parse_scenario(_CROSSING.format(dl=2), "crossing.toml")
    r = run_flow(s, FlowOptions(max_allocations=1))
    assert r.allocation is not None and r.allocation.finish["east"] == 2
    f = r.validation.failure if r.validation else None
    assert f is not None and f.kind == "deadline" and f.step == 3
    assert "east is reached at step 4, after its deadline 2" in f.message
    b = f.blame
    assert (b.robot, b.cell, b.other, b.step) == ("r2", 5, "r1", 4)
    assert b.side == "assumption"
    # r1 claims cell 4 at step 0 and stands on it at step 1: r2 waits both steps
    assert "robot r2 waited at steps 0, 1 for a cell held by r1" in b.message
    assert f.violated is not None and f.violated.name == "deadline_east"


def test_a_deadline_before_the_shortest_path_is_infeasible_and_named() -> None:
    s = parse_scenario(_CROSSING.format(dl=1), "crossing.toml")
    r = run_flow(s, FlowOptions(allocator="smt"))
    assert r.verdict == "infeasible" and r.conflict is not None
    # refused before synthesis (mcsynth.robots.traffic), whatever the allocator
    assert r.machines == {} and r.validation is None and r.tried == []
    assert run_flow(s).verdict == "infeasible"
    c = r.conflict
    assert c.core == ("deadline east",)
    # both robots are two cells from east
    assert c.earliest == (("east", 1, 2),) and c.who["east"] in ("r1", "r2")
    assert (f"east is reached at step 2 at the earliest (by robot {c.who['east']}), after its "
            f"deadline 1") in c.message
    # the clause: C_M's deadline guarantee of the target, at its line of the scenario
    clause = next(cl for cl in r.contracts["C_M"].guarantees.safety if cl.name == "deadline_east")
    assert clause.loc is not None and clause.loc.source_line is not None
    assert clause.loc.source_line.startswith("east =")
    assert s.target("east").cell == 5


def test_greedy_failing_and_smt_passing_is_visible_in_every_report(tmp_path: Path) -> None:
    out = tmp_path / "d"
    p = subprocess.run([sys.executable, "-m", "mcsynth", "flow", str(SCEN / "flow_greedy_late.toml"),
                        "-o", str(out), "-q", "--no-ros"], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "allocations tried: 2" in p.stdout
    assert "1. greedy (r1: above, below; r2: -): deadline: task below is reached at step 4, " \
           "after its deadline 2" in p.stdout
    assert "2. smt-makespan" in p.stdout and "passes" in p.stdout
    data = json.loads((out / "flow.json").read_text())
    assert data["allocator"] == "smt-makespan" and data["allocator_asked"] == "greedy"
    assert data["allocation"]["method"] == "smt-makespan"
    tried = data["allocations_tried"]
    assert [(t["method"], t["passed"], t["failure"]) for t in tried] == [
        ("greedy", False, "deadline"), ("smt-makespan", True, None)]
    assert "step 4, after its deadline 2" in tried[0]["why"]
    md = (out / "validation.md").read_text()
    assert "| 1 | greedy | r1: above, below; r2: - | deadline | task below is reached at step 4" in md
    assert "| 2 | smt-makespan |" in md and "| passes |" in md
    vj = json.loads((out / "validation.json").read_text())
    assert [t["failure"] for t in vj["allocations_tried"]] == ["deadline", None]
    assert load_scenario(SCEN / "flow_greedy_late.toml").deadlines == {"below": 2}


def test_robots_starting_side_by_side_break_the_paper_contract_before_any_allocation() -> None:
    text = '''
name = "adjacent"
map = """
A B . 1
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
t = "1"
'''
    s = parse_scenario(text, "adjacent.toml")
    paper = run_flow(s, FlowOptions(robust=False))
    f = paper.validation.failure if paper.validation else None
    assert f is not None and f.kind == "assumption" and f.step == 0
    assert (f.blame.robot, f.blame.cell, f.blame.other, f.blame.step) == ("r1", 1, "r2", 0)
    assert f.blame.clause is not None and f.blame.clause.name == "sensors_init_r1_0"
    # the start cells alone break it: one allocation tried, and the note says why
    assert len(paper.tried) == 1
    assert any("robots start side by side" in n for n in paper.notes)
    assert paper.notes[-1].startswith("suggested repair: the robust robot contracts")
    # the robust contracts (the default) accept a robot beside them
    assert run_flow(s).verdict == "validated"


def test_the_hand_over_step_is_not_a_wait() -> None:
    from mcsynth.flow.progress import waits
    r = run_flow(load_scenario(SCEN / "flow_greedy_late.toml"), FlowOptions(max_allocations=1))
    a, v = r.tried[0]
    assert v.failure is not None
    tr = v.failure.trace
    # r1 reaches "above" (cell 0) at step 1 and stands there one step: its new target
    # (cell 16) arrives at step 2, as C_R's keep_target demands
    assert tr.cells[:3, 0].tolist() == [8, 0, 0] and tr.targets[:3, 0].tolist() == [0, 0, 16]
    assert waits(r.system(a), tr, 0, tr.cells.shape[0]) == []
    # ... so the blame does not say it waited: Algorithm 1 planned the miss
    assert v.failure.blame.side == "guarantee" and "waited" not in v.failure.blame.message
