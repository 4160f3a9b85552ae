"""Exact mission time: a robot at distance d from its target reaches it at step d.

The robot machines answer with a move at step 0 (C_R's first command is
free, not the paper's ``stay``), so the travel times, both allocators, C_M's
deadlines, the simulator and the validator all count a first leg as its
shortest path.  Real synthesis, real Z3, real simulation.
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcsynth.flow.pipeline import FlowOptions, run_flow
from mcsynth.robots.scenario import parse_scenario

_CORRIDOR = '''
name = "tight"
map = """
A . . 1
"""
[robots]
r1 = "A"
[targets]
t = {{ at = "1", deadline = {dl} }}
'''


def _corridor(deadline: int):   # type: ignore[no-untyped-def]
    return parse_scenario(_CORRIDOR.format(dl=deadline), "tight.toml")


def test_a_deadline_equal_to_the_shortest_path_validates_with_both_allocators() -> None:
    s = _corridor(3)
    for alloc, robust in (("greedy", True), ("smt", True), ("greedy", False), ("smt", False)):
        r = run_flow(s, FlowOptions(allocator=alloc, robust=robust))   # type: ignore[arg-type]
        assert r.verdict == "validated", (alloc, robust, r.validation)
        assert r.allocation is not None and r.allocation.finish == {"t": 3}
        assert r.travel.travel()["r1"][("@start", "t")] == 3
        assert r.validation is not None and r.validation.worst_finish == {"t": 3}
        ex = r.validation.example
        assert ex is not None and ex.reached == {0: 3}
        # the robot moves at step 0: it is one cell further at step 1
        assert ex.cells[1].tolist() == [1]


def test_a_deadline_one_step_short_is_infeasible_for_both_allocators() -> None:
    s = _corridor(2)
    # refused before synthesis (mcsynth.robots.traffic): nothing is synthesized or simulated
    for alloc in ("smt", "greedy"):
        r = run_flow(s, FlowOptions(allocator=alloc))   # type: ignore[arg-type]
        assert r.verdict == "infeasible" and r.conflict is not None
        assert r.conflict.earliest == (("t", 2, 3),)
        assert "t is reached at step 3 at the earliest (by robot r1), after its deadline 2" \
            in r.conflict.message
        assert r.validation is None and r.machines == {}


# ---------------------------------------------------------------- property

@st.composite
def _maps(draw: st.DrawFn) -> str:
    """A small map with one robot and one to three reachable targets, maybe ordered."""
    rows = draw(st.integers(2, 4))
    cols = draw(st.integers(2, 4))
    n = rows * cols
    cells = draw(st.permutations(range(n)))
    k = draw(st.integers(1, 3))
    start, goals = cells[0], list(cells[1:1 + k])
    walls = set(draw(st.lists(st.sampled_from(cells[1 + k:] or [start]), max_size=n // 3)))
    walls.discard(start)
    # keep only maps where every target is reachable from the start (a BFS on free cells)
    free = set(range(n)) - walls
    seen, front = {start}, [start]
    while front:
        c = front.pop()
        r, q = divmod(c, cols)
        for rr, qq in ((r - 1, q), (r + 1, q), (r, q - 1), (r, q + 1)):
            m = rr * cols + qq
            if 0 <= rr < rows and 0 <= qq < cols and m in free and m not in seen:
                seen.add(m)
                front.append(m)
    if not all(g in seen for g in goals):
        walls = set()
    grid = []
    for r in range(rows):
        grid.append(" ".join("#" if r * cols + q in walls else "." for q in range(cols)))
    ordered = draw(st.booleans())
    lines = ["name = \"prop\"", "map = \"\"\"", *grid, "\"\"\"", "[robots]", f"r1 = {start}",
             "[targets]"]
    for i, g in enumerate(goals):
        after = f", after = [\"g{i - 1}\"]" if ordered and i else ""
        lines.append(f"g{i} = {{ at = {g}{after} }}")
    return "\n".join(lines) + "\n"


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_maps(), st.sampled_from(["greedy", "smt"]))
def test_predicted_arrival_steps_equal_the_simulated_and_validated_ones(text: str,
                                                                         alloc: str) -> None:
    s = parse_scenario(text, "prop.toml")
    r = run_flow(s, FlowOptions(allocator=alloc))   # type: ignore[arg-type]
    assert r.verdict == "validated", text
    a, v = r.allocation, r.validation
    assert a is not None and v is not None and v.example is not None
    tasks = r.problem.tasks
    simulated = {tasks[i]: step for i, step in v.example.reached.items()}
    assert dict(a.finish) == simulated == dict(v.worst_finish), text
    # a first leg costs exactly its shortest path
    d = s.grid.shortest_path_lengths(s.robots[0].initial[0])
    for t in s.targets:
        assert r.travel.travel()["r1"][("@start", t.name)] == d[t.cell], text
