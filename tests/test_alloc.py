"""Task allocation: Algorithm 1 by hand, and Z3 against brute force and against Algorithm 1."""

from __future__ import annotations

import itertools
import random

import pytest

from mcsynth.flow.allocate import (
    START, AllocationError, AllocationProblem, cost_graph, greedy_allocate, make_allocation,
    min_path, start_vertex)
from mcsynth.flow.allocate_smt import enumerate_allocations, smt_allocate

# Fig. 4 shape: the robots' initial positions and the targets are the vertices.
_START = {"r1": {"t1": 2, "t2": 5, "t3": 6, "t4": 9},
          "r2": {"t1": 4, "t2": 5, "t3": 2, "t4": 7}}
_BETWEEN = {("t1", "t2"): 3, ("t1", "t3"): 5, ("t1", "t4"): 8,
            ("t2", "t3"): 2, ("t2", "t4"): 3, ("t3", "t4"): 3}


def _fig4_problem() -> AllocationProblem:
    travel: dict[str, dict[tuple[str, str], int]] = {}
    for r, row in _START.items():
        d = {(START, t): w for t, w in row.items()}
        for (a, b), w in _BETWEEN.items():
            d[a, b] = d[b, a] = w
        travel[r] = d
    return AllocationProblem(("r1", "r2"), ("t1", "t2", "t3", "t4"), travel)


def test_algorithm1_on_fig4_shaped_graph() -> None:
    # By hand, with Dijkstra from each robot's current vertex and the edges
    # entering allocated tasks removed:
    #  t1: r1 2 (direct)           r2 4 (direct)               -> r1, costs r1 = 2
    #  t2: r1 3+2 = 5 (from t1)    r2 4 (start->t3->t2, 2+2)   -> r2, costs r2 = 4
    #  t3: r1 5+2 = 7 (from t1)    r2 2+4 = 6 (from t2)        -> r2, costs r2 = 6
    #  t4: r1 8+2 = 10 (t1->t2->t4 = 6 is cut: t2's in-edges are gone)
    #      r2 3+6 = 9 (from t3)                                -> r2, costs r2 = 9
    # With the printed line 11 (costs += tmp_costs) r2 would sit at 4+6 = 10
    # after t3 and t4 would go to r1 (13 > 10): the fix changes the answer.
    alloc = greedy_allocate(_fig4_problem())
    assert dict(alloc.robots) == {"r1": ("t1",), "r2": ("t2", "t3", "t4")}
    assert alloc.algorithm_cost == 2 + 9
    # the schedule uses the direct legs the robots will drive: r2 5+2+3
    assert alloc.robot_costs == {"r1": 2, "r2": 10}
    assert alloc.makespan == 10


def test_min_path_goes_through_other_vertices() -> None:
    g = cost_graph(_fig4_problem())
    assert min_path(g, "r2", start_vertex("r2"), "t2") == 4      # via t3
    assert min_path(g, "r1", start_vertex("r2"), "t2") == float("inf")  # not r1's start


def test_chain_forces_the_same_robot() -> None:
    p = _fig4_problem()
    p2 = AllocationProblem(p.robots, p.tasks, p.travel, chains=(("t1", "t4"),))
    alloc = greedy_allocate(p2)
    assert alloc.robot_of("t4") == alloc.robot_of("t1")


def test_task_list_must_follow_the_order() -> None:
    p = _fig4_problem()
    with pytest.raises(AllocationError):
        AllocationProblem(p.robots, p.tasks, p.travel, before=(("t3", "t1"),))


def _random_problem(rng: random.Random, n_robots: int, n_tasks: int) -> AllocationProblem:
    robots = tuple(f"r{i + 1}" for i in range(n_robots))
    tasks = tuple(f"t{i + 1}" for i in range(n_tasks))
    travel = {}
    for r in robots:
        d = {(START, t): rng.randint(1, 9) for t in tasks}
        for a, b in itertools.permutations(tasks, 2):
            d[a, b] = rng.randint(1, 9)
        travel[r] = d
    pairs = list(itertools.combinations(tasks, 2))
    rng.shuffle(pairs)
    before = tuple(pairs[:rng.randint(0, 2)])
    chains = tuple(pairs[2:2 + rng.randint(0, 1)])
    deadlines = {t: rng.randint(3, 20) for t in tasks if rng.random() < 0.5}
    return AllocationProblem(robots, tasks, travel, before, chains, deadlines)


def _brute_force(p: AllocationProblem) -> tuple[int | None, int | None, int]:
    """(best makespan, best cost) over allocations meeting deadlines, and the best makespan of all."""
    best_m: int | None = None
    best_c: int | None = None
    any_m = 10 ** 9
    seen = set()
    for perm in itertools.permutations(p.tasks):
        for owners in itertools.product(p.robots, repeat=len(p.tasks)):
            robots = {r: tuple(t for t in perm if owners[p.tasks.index(t)] == r) for r in p.robots}
            k = tuple(sorted(robots.items()))
            if k in seen:
                continue
            seen.add(k)
            try:
                a = make_allocation(p, robots, "brute")
            except AllocationError:
                continue
            any_m = min(any_m, a.makespan)
            if a.meets_deadlines:
                best_m = a.makespan if best_m is None else min(best_m, a.makespan)
                best_c = a.cost if best_c is None else min(best_c, a.cost)
    return best_m, best_c, any_m


@pytest.mark.parametrize("seed", range(12))
def test_smt_matches_brute_force_and_beats_greedy(seed: int) -> None:
    rng = random.Random(seed)
    p = _random_problem(rng, rng.randint(1, 3), rng.randint(2, 4))
    best_m, best_c, _ = _brute_force(p)
    out = smt_allocate(p, objective="makespan")
    if best_m is None:
        assert out.allocation is None and out.conflict is not None
        assert any(n.startswith("deadline ") for n in out.conflict.core)
        return
    assert out.allocation is not None and out.allocation.meets_deadlines
    assert out.allocation.makespan == best_m
    assert out.allocation.optimal
    greedy = greedy_allocate(p)
    if greedy.meets_deadlines:
        assert out.allocation.makespan <= greedy.makespan
    cost = smt_allocate(p, objective="cost").allocation
    assert cost is not None and cost.cost == best_c


@pytest.mark.parametrize("seed", range(6))
def test_smt_never_worse_than_greedy_without_deadlines(seed: int) -> None:
    rng = random.Random(100 + seed)
    p0 = _random_problem(rng, 3, 5)
    p = AllocationProblem(p0.robots, p0.tasks, p0.travel, p0.before, p0.chains)
    greedy = greedy_allocate(p)
    m = smt_allocate(p, objective="makespan").allocation
    c = smt_allocate(p, objective="cost").allocation
    assert m is not None and c is not None
    assert m.makespan <= greedy.makespan
    assert c.cost <= greedy.cost


def test_unmeetable_deadline_is_named_with_its_earliest_step() -> None:
    p = _fig4_problem()
    p2 = AllocationProblem(p.robots, p.tasks, p.travel, before=(("t1", "t4"),),
                           deadlines={"t4": 4, "t2": 20})
    out = smt_allocate(p2)
    assert out.allocation is None and out.conflict is not None
    assert "deadline t4" in out.conflict.core
    assert "deadline t2" not in out.conflict.core
    # t4 waits for t1 (r1 reaches it at 2 at the earliest); the fastest leg
    # into t4 after that is r2's start->t3 (2) then t3->t4 (3): max(2, 2) + 3 = 5
    (task, dl, earliest), = out.conflict.earliest
    assert (task, dl) == ("t4", 4) and earliest == 5
    assert "t4" in out.conflict.message


def test_enumeration_yields_distinct_allocations_in_objective_order() -> None:
    p = _fig4_problem()
    outs = list(itertools.islice(enumerate_allocations(p), 5))
    allocs = [o.allocation for o in outs if o.allocation is not None]
    assert len(allocs) == 5
    assert len({a.key() for a in allocs}) == 5
    costs = [float(a.algorithm_cost or 0) for a in allocs]
    assert costs == sorted(costs)


@pytest.mark.parametrize("seed", range(8))
def test_the_fast_schedule_agrees_with_make_allocation(seed: int) -> None:
    from mcsynth.flow.allocate_smt import _Schedule
    rng = random.Random(300 + seed)
    p = _random_problem(rng, rng.randint(1, 3), rng.randint(2, 5))
    sched = _Schedule(p)
    for _ in range(40):
        perm = list(p.tasks)
        rng.shuffle(perm)
        owners = [rng.choice(p.robots) for _ in perm]
        robots = {r: tuple(t for t, o in zip(perm, owners) if o == r) for r in p.robots}
        try:
            a = make_allocation(p, robots, "x")
            want = (a.makespan, a.cost) if a.meets_deadlines else None
        except AllocationError:
            want = None
        assert sched.evaluate(robots) == want


@pytest.mark.parametrize("seed", range(10))
def test_relaxed_makespan_bound_never_cuts_a_real_schedule(seed: int) -> None:
    from mcsynth.flow.allocate_smt import makespan_feasible_relaxed
    rng = random.Random(400 + seed)
    p0 = _random_problem(rng, rng.randint(1, 3), rng.randint(2, 4))
    p = AllocationProblem(p0.robots, p0.tasks, p0.travel, p0.before, p0.chains, handover=1)
    _, _, best = _brute_force(p)
    # the relaxation admits every real schedule, and whatever it refutes is really infeasible
    for limit in range(best, best + 3):
        assert makespan_feasible_relaxed(p, limit) is True
    assert makespan_feasible_relaxed(p, 0) is False     # every leg takes a step


@pytest.mark.parametrize("seed", range(6))
def test_local_search_never_worse_than_algorithm1_and_meets_deadlines(seed: int) -> None:
    from mcsynth.flow.allocate_smt import local_search
    rng = random.Random(500 + seed)
    p = _random_problem(rng, 3, 6)
    greedy = greedy_allocate(p)
    robots, v = local_search(p, greedy.robots, restarts=5)
    if greedy.meets_deadlines:
        assert robots is not None and v is not None and v[0] <= greedy.makespan
    if robots is not None:
        a = make_allocation(p, robots, "ls")
        assert a.meets_deadlines and (a.makespan, a.cost) == v
