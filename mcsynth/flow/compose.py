"""Wiring a scenario's robots, world and schedule into a :class:`ComposedSystem` (step 4).

The robot machines are the strategies of the generated C_R contracts
(:mod:`mcsynth.robots`), whose variables follow the paper (section 4):
inputs ``sensor_up``, ``sensor_down``, ``sensor_left``, ``sensor_right``
(true = the neighbour cell is free), ``position`` (the cell number) and
``target`` (the cell the robot is sent to); output ``command`` (an enum
over ``stay, up, down, left, right`` or the integers 0..4 in that order).
A ``_<robot>`` suffix on a name is accepted.  Any other input must have a
one-value domain (it is held constant).

The world is the grid of C_E (:func:`world_of`); the schedule comes from an
allocation (:func:`schedule_of`).  The robots' priority in the world model
(within a step, a cell claimed by the command of a robot listed earlier
reads occupied: :mod:`mcsynth.flow.simulate`) is their order in the
scenario, as in C_E and the ROS environment node.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from mcsynth.errors import McsynthError
from mcsynth.flow.allocate import Allocation
from mcsynth.flow.simulate import DIRS, ComposedSystem, MachineTable, RobotPort, Schedule, World
from mcsynth.robots.grid import COMMANDS, Grid
from mcsynth.robots.scenario import Scenario
from mcsynth.strategy.mealy import Mealy

__all__ = ["world_of", "robot_port", "schedule_of", "compose", "cmd_dir_of", "make_way_rule"]


def world_of(grid: Grid) -> World:
    """The static part of C_E: for each cell, its free neighbour in each direction."""
    C = grid.ncells
    nbr = np.full((C, 4), -1, dtype=np.int64)
    for c in grid.free_cells:
        for d, name in enumerate(DIRS):
            # is_open: a lane-closed direction is like a wall (mcsynth.robots.lanes)
            m = grid.neighbor(c, name)
            if m is not None and grid.is_open(c, name):
                nbr[c, d] = m
    rc = np.array([grid.coords(c) for c in range(C)], dtype=np.int64).reshape(C, 2)
    free = np.array([grid.is_free(c) for c in range(C)], dtype=bool)
    return World(nbr, rc, free)


def _find(names: Sequence[str], base: str, robot: str) -> int:
    for want in (base, f"{base}_{robot}", f"{robot}_{base}"):
        if want in names:
            return list(names).index(want)
    return -1


def cmd_dir_of(m: Mealy, robot: str) -> tuple[int, int, np.ndarray]:
    """(output index of ``command``, its lowest code, code -> direction index, 4 = stay)."""
    outs = [v.name for v in m.outputs]
    j = _find(outs, "command", robot)
    if j < 0:
        raise McsynthError(f"robot {robot}: its strategy has no output 'command' "
                           f"(outputs: {', '.join(outs) or 'none'})")
    dom = m.outputs[j].domain
    canon = {"stay": 4, "up": 0, "down": 1, "left": 2, "right": 3}
    if dom.is_enum:
        bad = [v for v in dom.values if v not in canon]
        if bad:
            raise McsynthError(f"robot {robot}: command value {bad[0]!r} is not one of "
                               f"{', '.join(COMMANDS)}")
        table = [canon[v] for v in dom.values]
    elif dom.is_int and 0 <= dom.lo and dom.hi < len(COMMANDS):
        table = [canon[COMMANDS[c]] for c in range(dom.lo, dom.hi + 1)]
    else:
        raise McsynthError(f"robot {robot}: command domain {dom} is neither an enum of "
                           f"{', '.join(COMMANDS)} nor an integer range within 0..4")
    return j, dom.lo, np.asarray(table, dtype=np.int64)


def robot_port(name: str, m: Mealy, scenario: Scenario, tasks: Sequence[str],
               table: MachineTable | None = None) -> RobotPort:
    """How robot ``name``'s machine reads the world (see the module docstring)."""
    ins = [v.name for v in m.inputs]
    pos = _find(ins, "position", name)
    if pos < 0:
        raise McsynthError(f"robot {name}: its strategy has no input 'position' "
                           f"(inputs: {', '.join(ins)})")
    sensors = tuple(_find(ins, f"sensor_{d}", name) for d in DIRS)
    tgt = _find(ins, "target", name)
    make_way = _find(ins, "make_way", name)
    used = {pos, tgt, make_way, *sensors}
    consts = []
    for i, v in enumerate(m.inputs):
        if i in used:
            continue
        if v.domain.size != 1:
            raise McsynthError(f"robot {name}: strategy input {v.name!r} is not produced by the "
                               f"environment model (position, sensor_*, target)")
        consts.append((i, v.domain.lo))
    j, lo, cmd_dir = cmd_dir_of(m, name)
    C = scenario.grid.ncells
    pdom = m.inputs[pos].domain
    cell_value = np.array([c if pdom.lo <= c <= pdom.hi else -1 for c in range(C)], dtype=np.int64)
    cells = {t.name: t.cell for t in scenario.targets}
    if tgt >= 0:
        tdom = m.inputs[tgt].domain
        if tdom.is_enum:
            raise McsynthError(f"robot {name}: an enum 'target' input is not supported; "
                               f"use the cell number")
        allowed = set(scenario.allowed_targets(name))
        goal_value = np.array([cells[t] for t in tasks], dtype=np.int64)
        hold = np.array([c if (c in allowed and tdom.lo <= c <= tdom.hi) else -1
                         for c in range(C)], dtype=np.int64)
    else:
        goal_value = np.zeros(len(tasks), dtype=np.int64)
        hold = np.full(C, -1, dtype=np.int64)
    return RobotPort(name, table or MachineTable.from_mealy(m), pos,
                     (sensors[0], sensors[1], sensors[2], sensors[3]), tgt, tuple(consts),
                     j, lo, cmd_dir, cell_value, goal_value, hold, make_way_in=make_way)


def schedule_of(scenario: Scenario, alloc: Mapping[str, Sequence[str]] | Allocation) -> Schedule:
    robots = alloc.robots if isinstance(alloc, Allocation) else alloc
    tasks = scenario.target_names
    preds = {t: scenario.predecessors(t) for t in tasks}
    return Schedule.build(tasks, [scenario.target(t).cell for t in tasks],
                          [list(robots.get(r, ())) for r in scenario.robot_names],
                          preds, scenario.deadlines)


def make_way_rule(scenario: Scenario) -> str:
    """Who raises the robots' ``make_way`` inputs: ``lanes`` on a lanes map, else ``priority``."""
    from mcsynth.robots.lanes import LaneGrid
    return "lanes" if isinstance(scenario.grid, LaneGrid) else "priority"


def compose(scenario: Scenario, machines: Mapping[str, Mealy],
            alloc: Mapping[str, Sequence[str]] | Allocation,
            tables: Mapping[str, MachineTable] | None = None) -> ComposedSystem:
    """The composed simulator of the robots' machines, the world of C_E and the schedule."""
    tasks = scenario.target_names
    ports = tuple(robot_port(r, machines[r], scenario, tasks, (tables or {}).get(r))
                  for r in scenario.robot_names)
    return ComposedSystem(world_of(scenario.grid), ports, schedule_of(scenario, alloc),
                          make_way_rule(scenario))
