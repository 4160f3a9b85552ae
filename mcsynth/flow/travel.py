"""Travel times by simulation (step 5 of the flow): the (I, D, T) triples of C_M.

The paper (sections 4.4 and 5.2) simulates each robot's synthesized
controller in the world model, one robot at a time, between every pair of
targets that may be reached consecutively and from its initial position
to every target; the number of steps refines the mission contract's
assumptions as triples (I, D, T): from cell I the robot reaches cell D in
T steps.

Here all legs of one robot are lanes of one vectorized run over its
:class:`~mcsynth.flow.simulate.RobotPort`: a lane first drives the robot
from an initial cell to the leg's source (target = source), then switches
the target to the destination at the step the source is reached -- the
same moment the validation scheduler switches it: the step after, as
C_R's ``keep_target`` assumption demands -- and counts the steps
until the destination is reached.  The robot is alone, so its sensors read
the static map only (C_R's free-movement environment).  A leg that is not
completed within the horizon is unreachable for that robot.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import networkx as nx
import numpy as np

from mcsynth.flow.allocate import START, AllocationProblem
from mcsynth.flow.simulate import RobotPort, World
from mcsynth.logic.printer import gc_paused

__all__ = ["Leg", "TravelTable", "robot_legs", "travel_times", "allocation_problem"]


@dataclass(frozen=True)
class Leg:
    """One triple (I, D, T) of a robot: ``src`` is a task name or ``START``."""

    robot: str
    src: str
    src_cell: int
    dst: str
    dst_cell: int
    steps: int | None


@dataclass(frozen=True)
class TravelTable:
    """Every robot's legs (see module docstring)."""

    legs: tuple[Leg, ...]

    def travel(self) -> dict[str, dict[tuple[str, str], int]]:
        """Robot -> (src, dst) -> steps, the worst case over admissible initial cells."""
        with gc_paused():
            return self._travel()

    def _travel(self) -> dict[str, dict[tuple[str, str], int]]:
        out: dict[str, dict[tuple[str, str], int]] = {}
        unreachable: set[tuple[str, str, str]] = set()
        for g in self.legs:
            k = (g.src, g.dst)
            if g.steps is None:
                unreachable.add((g.robot,) + k)
                continue
            d = out.setdefault(g.robot, {})
            d[k] = max(d.get(k, 0), g.steps)
        for r, s, t in unreachable:
            out.get(r, {}).pop((s, t), None)   # unreachable from one admissible start: unusable
        return out

    def triples(self) -> list[tuple[str, int, int, int]]:
        """(robot, I, D, T) for every completed leg."""
        with gc_paused():   # thousands of tuples beside the flow's contracts
            return [(g.robot, g.src_cell, g.dst_cell, g.steps) for g in self.legs
                    if g.steps is not None]

    def to_json(self) -> list[dict[str, Any]]:
        return [{"robot": g.robot, "from": "start" if g.src == START else g.src,
                 "from_cell": g.src_cell, "to": g.dst, "to_cell": g.dst_cell, "steps": g.steps}
                for g in self.legs]

    def to_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["robot", "from", "from_cell", "to", "to_cell", "steps"])
        for row in self.to_json():
            w.writerow([row["robot"], row["from"], row["from_cell"], row["to"], row["to_cell"],
                        "" if row["steps"] is None else row["steps"]])
        return buf.getvalue()


def robot_legs(port: RobotPort, world: World, starts: Sequence[int], tasks: Sequence[str],
               task_cells: Sequence[int], pairs: Sequence[tuple[int, int]],
               horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Steps of the legs start -> task (for each start and task) and task a -> task b (``pairs``).

    Returns ``(from_start[len(starts), len(tasks)], between[len(pairs)])``,
    -1 where the leg was not completed within ``horizon`` steps.
    """
    port.prepare(world)
    S, T = len(starts), len(tasks)
    cells_t = np.asarray(task_cells, dtype=np.int64)
    # lanes: S*T first legs, then one lane per pair, driven from starts[0] to a first
    c0 = np.concatenate([np.repeat(np.asarray(starts, dtype=np.int64), T),
                         np.full(len(pairs), starts[0], dtype=np.int64)])
    g1 = np.concatenate([np.tile(np.arange(T), S), np.array([a for a, _ in pairs], dtype=np.int64)])
    g2 = np.concatenate([np.full(S * T, -1, dtype=np.int64),
                         np.array([b for _, b in pairs], dtype=np.int64)])
    n = c0.shape[0]
    move = world.move
    nbr = world.nbr
    static_bits = ((nbr >= 0).astype(np.int64) * (1 << np.arange(4))).sum(axis=1)
    phase2 = np.zeros(n, dtype=bool)
    pending = np.zeros(n, dtype=bool)
    switched = np.zeros(n, dtype=np.int64)
    result = np.full(n, -1, dtype=np.int64)
    cells = c0.copy()
    goal = g1.copy()
    tv = port.goal_value[goal]
    nodes = port.table.initial(port.codes(cells, static_bits[cells], tv))
    active = nodes >= 0

    def arrive(t: int) -> None:
        nonlocal goal
        if t > 0:
            # the hand-over: the next target arrives the step after the first was reached
            goal = np.where(pending, g2, goal)
            phase2[pending] = True
            pending[:] = False
        at = active & (cells == cells_t[goal])
        first = at & ~phase2 & ~pending
        done1 = first & (g2 < 0)
        result[done1] = t
        active[done1] = False
        go2 = first & (g2 >= 0)
        pending[go2] = True
        switched[go2] = t + 1
        fin = at & phase2
        result[fin] = t - switched[fin]
        active[fin] = False

    arrive(0)
    nodes = np.where(active, nodes, -1)
    for t in range(1, horizon + 1):
        if not active.any():
            break
        idx = np.nonzero(active)[0]
        cur = nodes[idx]
        nxt = move[cells[idx], port.node_dir[cur]]
        bad = nxt < 0
        active[idx[bad]] = False
        cells[idx] = np.where(bad, cells[idx], nxt)
        arrive(t)
        idx = np.nonzero(active)[0]
        cur = nodes[idx]
        ntv = port.goal_value[goal[idx]]
        sb = static_bits[cells[idx]]
        nn = port.succ_same[cur * port.width + sb]
        ch = ntv != port.node_target[cur]
        if ch.any():
            k = np.nonzero(ch)[0]
            nn[k] = port.table.lookup(cur[k], port.codes(cells[idx[k]], sb[k], ntv[k]))
        nodes[idx] = nn
        active[idx[nn < 0]] = False
    return result[:S * T].reshape(S, T), result[S * T:]


def travel_times(ports: Mapping[str, RobotPort], world: World, starts: Mapping[str, Sequence[int]],
                 tasks: Sequence[str], task_cells: Sequence[int],
                 pairs: Sequence[tuple[str, str]] | None = None,
                 horizon: int | None = None) -> TravelTable:
    """All legs of every robot (``pairs``: task pairs to measure; default every ordered pair)."""
    with gc_paused():   # thousands of legs while the flow's contracts fill the heap
        return _travel_times(ports, world, starts, tasks, task_cells, pairs, horizon)


def _travel_times(ports: Mapping[str, RobotPort], world: World, starts: Mapping[str, Sequence[int]],
                  tasks: Sequence[str], task_cells: Sequence[int],
                  pairs: Sequence[tuple[str, str]] | None, horizon: int | None) -> TravelTable:
    ix = {t: i for i, t in enumerate(tasks)}
    if pairs is None:
        pairs = [(a, b) for a in tasks for b in tasks if a != b]
    ip = [(ix[a], ix[b]) for a, b in pairs]
    h = horizon if horizon is not None else 4 * world.n_cells + 16
    legs: list[Leg] = []
    for r, port in ports.items():
        st = list(starts[r])
        first, between = robot_legs(port, world, st, tasks, task_cells, ip, h)
        for si, s in enumerate(st):
            for ti, t in enumerate(tasks):
                v = int(first[si, ti])
                legs.append(Leg(r, START, int(s), t, int(task_cells[ti]), None if v < 0 else v))
        for (a, b), v in zip(pairs, between):
            legs.append(Leg(r, a, int(task_cells[ix[a]]), b, int(task_cells[ix[b]]),
                            None if v < 0 else int(v)))
    return TravelTable(tuple(legs))


def allocation_problem(robots: Sequence[str], tasks: Sequence[str], table: TravelTable,
                       before: Sequence[tuple[str, str]], chains: Sequence[Sequence[str]],
                       deadlines: Mapping[str, int], handover: int = 1) -> AllocationProblem:
    """C_M with its travel-time assumptions filled in, as an allocation problem."""
    with gc_paused():
        return _allocation_problem(robots, tasks, table, before, chains, deadlines, handover)


def _allocation_problem(robots: Sequence[str], tasks: Sequence[str], table: TravelTable,
                        before: Sequence[tuple[str, str]], chains: Sequence[Sequence[str]],
                        deadlines: Mapping[str, int], handover: int) -> AllocationProblem:
    chain_pairs = tuple((a, b) for ch in chains for a, b in zip(ch, ch[1:]))
    order = tuple(p for p in dict.fromkeys((a, b) for a, b in before) if p not in chain_pairs)
    # the task list: a linear extension of the order, otherwise as written
    pos = {t: i for i, t in enumerate(tasks)}
    dag = nx.DiGraph()
    dag.add_nodes_from(tasks)
    dag.add_edges_from(order + chain_pairs)
    task_list = tuple(nx.lexicographical_topological_sort(dag, key=lambda t: pos[t]))
    return AllocationProblem(tuple(robots), task_list, table.travel(), order, chain_pairs,
                             dict(deadlines), handover=handover)
