"""What a robot of a recorded run wanted to do, and whether it had to wait (for the blame).

Validation explains a failing run by the robot that could not make
progress: the cell it wanted (its next cell on a shortest way to its
task), the robot in that cell and the step.  These helpers read that off a
:class:`~mcsynth.flow.simulate.Trace` and the world's move table; they
never simulate.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from mcsynth.flow.simulate import ComposedSystem, Trace

__all__ = ["Want", "distances_to", "wanted_move", "progressing", "waits", "on_way"]


@dataclass(frozen=True)
class Want:
    """Robot ``robot`` at ``step`` wants ``cell`` (direction index ``direction``) on its way."""

    robot: int
    step: int
    cell: int
    direction: int
    blocked_by: int          # the robot in (or entering) that cell, -1 if none


def distances_to(system: ComposedSystem, goal: int) -> np.ndarray:
    """Steps from every cell to ``goal`` along the world's moves (-1: no way)."""
    nbr = system.world.nbr
    C = nbr.shape[0]
    into: list[list[int]] = [[] for _ in range(C)]
    for c in range(C):
        for m in nbr[c]:
            if m >= 0:
                into[int(m)].append(c)
    dist = np.full(C, -1, dtype=np.int64)
    dist[goal] = 0
    todo = deque([goal])
    while todo:
        m = todo.popleft()
        for c in into[m]:
            if dist[c] < 0:
                dist[c] = dist[m] + 1
                todo.append(c)
    return dist


def progressing(system: ComposedSystem, tr: Trace, r: int, s: int) -> bool:
    """Robot ``r`` pursues a released task at ``step`` and is not on its cell yet."""
    g = int(tr.goals[s, r])
    return (g >= 0 and bool(tr.released[s, r])
            and int(tr.cells[s, r]) != int(system.schedule.task_cell[g]))


def _occupant(system: ComposedSystem, tr: Trace, cell: int, s: int, but: int) -> int:
    R = tr.cells.shape[1]
    for q in range(R):
        if q != but and int(tr.cells[s, q]) == cell:
            return q
    move = system.world.move
    for q in range(min(but, R)):
        d = int(tr.commands[s, q])
        if 0 <= d < 4 and int(move[int(tr.cells[s, q]), d]) == cell:
            return q
    return -1


def wanted_move(system: ComposedSystem, tr: Trace, r: int, s: int) -> Want | None:
    """The cell robot ``r`` wants at step ``s``: a neighbour on a shortest way to its task.

    A neighbour its sensors read blocked comes first (the one it cannot
    enter), then any.  None when the robot pursues no released task.
    """
    if not progressing(system, tr, r, s):
        return None
    goal = int(system.schedule.task_cell[int(tr.goals[s, r])])
    dist = distances_to(system, goal)
    c = int(tr.cells[s, r])
    best: Want | None = None
    for k in range(4):
        m = int(system.world.nbr[c, k])
        if m < 0 or dist[m] < 0 or dist[c] < 0 or dist[m] != dist[c] - 1:
            continue
        w = Want(r, s, m, k, _occupant(system, tr, m, s, r))
        if not tr.sensors[s, r, k] and w.blocked_by >= 0:
            return w
        best = best or w
    return best


def waits(system: ComposedSystem, tr: Trace, r: int, upto: int) -> list[tuple[int, int]]:
    """Steps before ``upto`` at which robot ``r`` stood still although it pursued a released
    task, with the robot in the cell it wanted (-1 if none), as ``(step, other)``.

    The hand-over step (the robot still holds the target it has just reached:
    its new one arrives the step after) is not a wait.
    """
    out = []
    port = system.robots[r]
    for s in range(min(upto, tr.cells.shape[0] - 1)):
        goal = int(system.schedule.task_cell[int(tr.goals[s, r])]) if tr.goals[s, r] >= 0 else -1
        handed = goal >= 0 and int(tr.targets[s, r]) == int(port.goal_value[int(tr.goals[s, r])])
        if progressing(system, tr, r, s) and handed \
                and int(tr.cells[s + 1, r]) == int(tr.cells[s, r]):
            w = wanted_move(system, tr, r, s)
            out.append((s, w.blocked_by if w is not None else -1))
    return out


def on_way(system: ComposedSystem, tr: Trace, r: int, s: int, cell: int) -> bool:
    """``cell`` lies on a shortest way from robot ``r``'s cell at step ``s`` to its task."""
    if not progressing(system, tr, r, s):
        return False
    here = int(tr.cells[s, r])
    to_goal = distances_to(system, int(system.schedule.task_cell[int(tr.goals[s, r])]))
    to_cell = distances_to(system, cell)
    return bool(to_goal[cell] >= 0 and to_cell[here] >= 0
                and to_cell[here] + to_goal[cell] == to_goal[here])
