"""Task allocation: the paper's Algorithm 1 (step 6 of the flow) and the shared data model.

The allocation problem (:class:`AllocationProblem`) is what the mission
contract C_M knows once the travel times are in: robots, the task list (a
linear extension of the targets' partial order), the (I, D, T) travel times
of each robot, the order ``before`` pairs, the same-robot ``chains`` and the
deadlines.  An :class:`Allocation` maps each robot to the sequence of tasks it
performs.

:func:`greedy_allocate` is Algorithm 1 of Spellini, Lora, Fummi and
Chattopadhyay, "Compositional Design of Multi-Robot Systems Control Software
on ROS" (section 5.2): the costs are held in a directed weighted graph whose
vertices are the robots' initial positions and the targets (:func:`cost_graph`,
the paper's Fig. 4); the tasks are taken in list order; for each, every
robot's cost is ``min_path`` (Dijkstra, networkx) from the robot's current
vertex -- its start, then its last allocated target -- plus its accumulated
cost; the cheapest robot gets the task and ``remove_edges`` deletes every
edge entering the task's vertex.

Two deliberate readings of the printed algorithm:

* line 11 reads ``costs[best_robot] += tmp_costs[best_robot]``, but
  ``tmp_costs`` already includes ``costs`` (line 8), so the accumulated cost
  would be counted twice; we implement the evident intent
  ``costs[best_robot] = tmp_costs[best_robot]``;
* a same-robot chain (pick up -> deliver) forces the chained task onto the
  robot that did its predecessor (the printed algorithm has no chains).

Ties are broken by the order of the robots.  The estimated schedule of any
allocation (:func:`schedule`) releases a robot towards its next task once it
has reached its previous one and every task ordered before the next one has
been reached -- the same rule the validation scheduler follows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import networkx as nx

from mcsynth.errors import Loc, McsynthError

__all__ = [
    "START", "AllocationProblem", "Allocation", "AllocationError",
    "cost_graph", "min_path", "remove_edges", "greedy_allocate", "schedule",
    "make_allocation", "start_vertex",
]

# the source vertex of a robot's first leg, in travel-time keys
START = "@start"


class AllocationError(McsynthError):
    """The allocation problem is malformed or has no solution of the asked kind."""


def start_vertex(robot: str) -> str:
    """The vertex of ``robot``'s initial position in the cost graph."""
    return f"{robot}{START}"


@dataclass(frozen=True)
class AllocationProblem:
    """C_M after the travel times are known (see module docstring).

    ``travel[r][(u, v)]`` is the number of steps robot ``r`` needs from
    ``u`` (a task, or :data:`START` for its initial cell) to task ``v``;
    a missing key means ``r`` cannot get there.
    """

    robots: tuple[str, ...]
    tasks: tuple[str, ...]
    travel: Mapping[str, Mapping[tuple[str, str], int]]
    before: tuple[tuple[str, str], ...] = ()
    chains: tuple[tuple[str, str], ...] = ()
    deadlines: Mapping[str, int] = field(default_factory=dict)
    locs: Mapping[str, Loc] = field(default_factory=dict, compare=False)
    # steps between reaching a task and leaving for the next (C_R's target hand-over)
    handover: int = 0

    def __post_init__(self) -> None:
        known = set(self.tasks)
        if len(known) != len(self.tasks):
            raise AllocationError("duplicate task in the task list")
        for a, b in self.before + self.chains:
            if a not in known or b not in known:
                raise AllocationError(f"order or chain {a} -> {b} names an unknown task")
        for t in self.deadlines:
            if t not in known:
                raise AllocationError(f"deadline for unknown task {t}")
        pos = {t: i for i, t in enumerate(self.tasks)}
        for a, b in self.before + self.chains:
            if pos[a] >= pos[b]:
                raise AllocationError(
                    f"the task list must follow the order: {a} is listed after {b}",
                    self.locs.get(b))

    def preds(self, task: str) -> tuple[str, ...]:
        """Tasks that must be reached before ``task`` (order and chains)."""
        return tuple(dict.fromkeys(a for a, b in self.before + self.chains if b == task))

    def chain_pred(self, task: str) -> str | None:
        for a, b in self.chains:
            if b == task:
                return a
        return None

    def cost(self, robot: str, src: str, dst: str) -> int | None:
        v = self.travel.get(robot, {}).get((src, dst))
        return None if v is None else int(v)


@dataclass(frozen=True)
class Allocation:
    """Which robot does which tasks, in order, with the estimated schedule.

    ``cost`` is the total number of steps of all robots along their task
    sequences, ``makespan`` the estimated step at which the last task is
    reached (:func:`schedule`); ``finish[t]`` the estimated step task ``t`` is
    reached.  ``algorithm_cost`` is the cost the allocator itself computed
    (Algorithm 1's sum of ``costs``; the objective value for SMT).
    """

    method: str
    robots: Mapping[str, tuple[str, ...]]
    cost: int
    makespan: int
    finish: Mapping[str, int]
    release: Mapping[str, int]
    robot_costs: Mapping[str, int]
    meets_deadlines: bool
    late: tuple[str, ...] = ()
    algorithm_cost: float | None = None
    optimal: bool | None = None

    def robot_of(self, task: str) -> str:
        for r, seq in self.robots.items():
            if task in seq:
                return r
        raise KeyError(task)

    def key(self) -> tuple[tuple[str, tuple[str, ...]], ...]:
        return tuple(sorted((r, tuple(s)) for r, s in self.robots.items()))

    def to_json(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "robots": {r: list(s) for r, s in self.robots.items()},
            "cost": self.cost,
            "makespan": self.makespan,
            "finish": dict(self.finish),
            "release": dict(self.release),
            "robot_costs": dict(self.robot_costs),
            "meets_deadlines": self.meets_deadlines,
            "late": list(self.late),
            "algorithm_cost": self.algorithm_cost,
            "optimal": self.optimal,
        }


def cost_graph(problem: AllocationProblem) -> nx.DiGraph:
    """The paper's Fig. 4: robots' initial positions and targets as vertices.

    Each edge carries ``costs``: robot -> travel steps (a robot may have its
    own machine, hence its own times); an edge with no cost for a robot is
    invisible to that robot's ``min_path``.
    """
    g = nx.DiGraph()
    for r in problem.robots:
        g.add_node(start_vertex(r), robot=r)
    for t in problem.tasks:
        g.add_node(t, robot=None)
    for r in problem.robots:
        for (u, v), w in problem.travel.get(r, {}).items():
            src = start_vertex(r) if u == START else u
            if v not in g or src not in g:
                continue
            if not g.has_edge(src, v):
                g.add_edge(src, v, costs={})
            g.edges[src, v]["costs"][r] = int(w)
    return g


def min_path(graph: nx.DiGraph, robot: str, source: str, target: str) -> float:
    """Dijkstra distance from ``source`` to ``target`` over ``robot``'s edge costs (inf if none)."""
    def weight(_u: str, _v: str, d: dict[str, Any]) -> int | None:
        c: int | None = d["costs"].get(robot)
        return c

    try:
        return float(nx.dijkstra_path_length(graph, source, target, weight=weight))
    except (nx.NetworkXNoPath, nx.NodeNotFound):
        return math.inf


def remove_edges(graph: nx.DiGraph, task: str) -> None:
    """Delete every edge entering ``task`` (Algorithm 1, line 13)."""
    graph.remove_edges_from(list(graph.in_edges(task)))


def greedy_allocate(problem: AllocationProblem, graph: nx.DiGraph | None = None) -> Allocation:
    """Algorithm 1 (see the module docstring for the line-11 fix and chains)."""
    g = cost_graph(problem) if graph is None else graph.copy()
    robots = problem.robots
    costs = {r: 0.0 for r in robots}
    current = {r: start_vertex(r) for r in robots}
    seq: dict[str, list[str]] = {r: [] for r in robots}
    owner: dict[str, str] = {}
    for task in problem.tasks:
        forced = problem.chain_pred(task)
        candidates = (owner[forced],) if forced is not None else robots
        tmp_costs = {r: min_path(g, r, current[r], task) + costs[r] for r in candidates}
        best = min(candidates, key=lambda r: tmp_costs[r])  # first robot wins ties
        if math.isinf(tmp_costs[best]):
            raise AllocationError(f"no robot can reach task {task}", problem.locs.get(task))
        costs[best] = tmp_costs[best]  # the evident intent of line 11 (see docstring)
        seq[best].append(task)
        owner[task] = best
        current[best] = task
        remove_edges(g, task)
    return make_allocation(problem, {r: tuple(s) for r, s in seq.items()}, "greedy",
                           algorithm_cost=sum(costs.values()))


def schedule(problem: AllocationProblem, robots: Mapping[str, tuple[str, ...]]
             ) -> tuple[dict[str, int], dict[str, int], dict[str, int]]:
    """Estimated (release, finish, robot_costs) of an allocation under the release rule.

    A robot leaves for its next task at ``max(finish of its previous task +
    handover, finish of every task ordered before it)``.  Raises AllocationError if the
    robots' sequences contradict the order (the schedule would deadlock).
    """
    prev: dict[str, str] = {}
    rob: dict[str, str] = {}
    for r, s in robots.items():
        for i, t in enumerate(s):
            if t in rob:
                raise AllocationError(f"task {t} is allocated twice")
            rob[t] = r
            prev[t] = s[i - 1] if i else START
    missing = [t for t in problem.tasks if t not in rob]
    if missing:
        raise AllocationError(f"tasks not allocated: {', '.join(missing)}")
    for a, b in problem.chains:
        if rob[a] != rob[b]:
            raise AllocationError(f"chain {a} -> {b} is split between robots {rob[a]} and {rob[b]}")
    dag = nx.DiGraph()
    dag.add_nodes_from(problem.tasks)
    for t, p in prev.items():
        if p != START:
            dag.add_edge(p, t)
    for a, b in problem.before + problem.chains:
        dag.add_edge(a, b)
    try:
        order = list(nx.topological_sort(dag))
    except nx.NetworkXUnfeasible:
        raise AllocationError("the allocation's task sequences contradict the task order") from None
    release: dict[str, int] = {}
    finish: dict[str, int] = {}
    robot_costs = {r: 0 for r in robots}
    for t in order:
        r, p = rob[t], prev[t]
        c = problem.cost(r, p, t)
        if c is None:
            raise AllocationError(f"robot {r} cannot travel from {p} to {t}")
        rel = max([finish[p] + problem.handover if p != START else 0]
                  + [finish[q] for q in problem.preds(t)])
        release[t] = rel
        finish[t] = rel + c
        robot_costs[r] += c
    return release, finish, robot_costs


def make_allocation(problem: AllocationProblem, robots: Mapping[str, tuple[str, ...]], method: str,
                    *, algorithm_cost: float | None = None, optimal: bool | None = None) -> Allocation:
    """An :class:`Allocation` with its schedule, cost and deadline check filled in."""
    robots = {r: tuple(robots.get(r, ())) for r in problem.robots}
    release, finish, robot_costs = schedule(problem, robots)
    late = tuple(t for t in problem.tasks
                 if t in problem.deadlines and finish[t] > problem.deadlines[t])
    return Allocation(
        method=method, robots=robots,
        cost=sum(robot_costs.values()),
        makespan=max(finish.values(), default=0),
        finish=finish, release=release, robot_costs=robot_costs,
        meets_deadlines=not late, late=late,
        algorithm_cost=algorithm_cost, optimal=optimal)
