"""Helpers for the code generation and ROS tests.

* :func:`greedy_mealy`: a hand-built Mealy machine in the robot-contract
  shape (inputs: four sensors, position, target; outputs: command, steps)
  that moves along a shortest path of the static grid when the next cell is
  sensed free and stays otherwise -- a stand-in strategy for small designs.
* :func:`flow_design` / :func:`flow_trace`: a scenario through the flow
  (steps 1-7) and the flow's system-level simulation of the same run.
* the ROS process handling of :mod:`mcsynth.codegen.rosrun`, re-exported.
"""

from __future__ import annotations

import functools
import json
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcsynth.codegen.design import COMMANDS, DELTAS, RobotDesign, RosDesign, Task, step_cell
from mcsynth.codegen.rosrun import (  # noqa: F401  (re-exported for the tests)
    DEBIAN_PY, BagRun, LaunchResult, RosMaster, analyse_bag, build_workspace, free_port,
    read_bag, ros_available, ros_env, run_launch, tmp_home)
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.strategy.mealy import Mealy



# --------------------------------------------------------------------- strategies

def _next_hop(width: int, height: int, free: tuple[bool, ...], target: int) -> dict[int, int]:
    """For every cell, the canonical command of a shortest path towards ``target`` (BFS)."""
    hop: dict[int, int] = {target: 0}
    todo = deque([target])
    while todo:
        c = todo.popleft()
        r, k = divmod(c, width)
        for cmd in range(1, 5):
            dr, dc = DELTAS[cmd]
            nr, nk = r - dr, k - dc   # the cell from which `cmd` leads to c
            if 0 <= nr < height and 0 <= nk < width:
                n = nr * width + nk
                if free[n] and n not in hop:
                    hop[n] = cmd
                    todo.append(n)
    return hop


def greedy_mealy(width: int, height: int, free: tuple[bool, ...], targets: list[int],
                 initial: list[int], max_steps: int = 40) -> Mealy:
    """A robot strategy over the reachable (inputs, outputs) states (see the module docstring).

    Environment moves: the position follows the last command (when the
    sensor of that direction was free), the target may change only when
    reached (to any of ``targets``), the sensors show the static map with
    at most one free neighbour taken by another robot.
    """
    n_cells = width * height
    tset = sorted(set(targets))
    hops = {t: _next_hop(width, height, free, t) for t in tset}
    inputs = (Variable("sensor_up", BOOL, "env"), Variable("sensor_down", BOOL, "env"),
              Variable("sensor_left", BOOL, "env"), Variable("sensor_right", BOOL, "env"),
              Variable("position", Domain.int_range(0, n_cells - 1), "env"),
              Variable("target", Domain.int_range(0, n_cells - 1), "env"))
    outputs = (Variable("command", Domain.enum(list(COMMANDS)), "sys"),
               Variable("steps", Domain.int_range(0, max_steps), "sys"))

    def answer(sensors: tuple[int, ...], pos: int, tgt: int) -> int:
        cmd = hops[tgt].get(pos, 0)
        return cmd if cmd and sensors[cmd - 1] else 0

    index: dict[tuple[int, ...], int] = {}
    states: list[list[int]] = []
    succ: list[list[int]] = []

    def node(s: tuple[int, ...]) -> int:
        if s not in index:
            index[s] = len(states)
            states.append(list(s))
            succ.append([])
            todo.append(s)
        return index[s]

    todo: deque[tuple[int, ...]] = deque()
    grid = _Grid(width, height, free)

    def readings(pos: int) -> list[tuple[int, ...]]:
        # the static map, and the map with one free neighbour taken by another robot
        base = tuple(int(step_cell(grid, pos, c) is not None) for c in (1, 2, 3, 4))  # type: ignore[arg-type]
        out = [base]
        for j in range(4):
            if base[j]:
                out.append(tuple(0 if k == j else b for k, b in enumerate(base)))
        return out

    init = []
    for p in initial:
        for t in tset:
            for sv in readings(p):
                init.append(node(sv + (p, t, answer(sv, p, t), 0)))
    while todo:
        s = todo.popleft()
        i = index[s]
        sv, pos, tgt, cmd, steps = s[:4], s[4], s[5], s[6], s[7]
        nxt = step_cell(grid, pos, cmd) if cmd else pos  # type: ignore[arg-type]
        npos = pos if nxt is None else nxt
        moved = int(npos != pos)
        nsteps = min(steps + moved, max_steps)
        tgts = tset if pos == tgt else [tgt]
        for t in tgts:
            for nsv in readings(npos):
                succ[i].append(node(nsv + (npos, t, answer(nsv, npos, t), nsteps)))
    return Mealy.from_lists(inputs, outputs, states, [0] * len(states), init, succ)


@dataclass(frozen=True)
class _Grid:
    width: int
    height: int
    free: tuple[bool, ...]


CORRIDOR_TOML = '''
name = "corridor"
map = """
A . . 1
2 # 3 B
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
t1 = "2"
t2 = 2
t3 = "1"
t4 = { at = "3", after = ["t3"] }
'''


def scenario_of(text: str) -> Any:
    from mcsynth.robots.scenario import parse_scenario
    return parse_scenario(text)


@dataclass
class FlowDesign:
    scenario: Any
    machines: dict[str, Mealy]
    allocation: dict[str, tuple[str, ...]]
    design: RosDesign


def flow_design(scenario: Any, *, robust: bool = True) -> FlowDesign:
    """Steps 1-7 of the flow on ``scenario``; the design of its validated allocation."""
    from mcsynth.codegen.design import design_from_scenario
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    res = run_flow(scenario, FlowOptions(robust=robust))
    assert res.allocation is not None and res.validation is not None and res.validation.passed, \
        f"the flow did not validate {scenario.name}"
    alloc = {r: tuple(ts) for r, ts in res.allocation.robots.items()}
    return FlowDesign(scenario, dict(res.machines), alloc,
                      design_from_scenario(scenario, res.machines, alloc))


def flow_trace(fd: FlowDesign) -> Any:
    """The flow's system-level simulation of the design's initial condition (a Trace)."""
    from mcsynth.flow.compose import compose
    from mcsynth.flow.simulate import Status, run_trace
    system = compose(fd.scenario, fd.machines, fd.allocation)
    tr = run_trace(system, [r.initial for r in fd.design.robots], horizon=10_000)
    assert tr.status == Status.OK, tr.status
    return tr


@functools.lru_cache(maxsize=1)
def _greedy_corridor_mealy() -> Mealy:
    free = (True, True, True, True, True, False, True, True)
    return greedy_mealy(4, 2, free, [4, 2, 3, 6, 0, 7], [0, 7])


@functools.lru_cache(maxsize=8)
def greedy_design(names: tuple[str, str] = ("r1", "r2"),
                  task_names: tuple[str, ...] = ("t1", "t2", "t3", "t4"),
                  name: str = "greedy") -> RosDesign:
    """The corridor with :func:`greedy_mealy` strategies and any robot/task names."""
    width, height = 4, 2
    free = (True, True, True, True, True, False, True, True)
    cells = [4, 2, 3, 6]
    m = _greedy_corridor_mealy()
    tasks = tuple(Task(n, c) for n, c in zip(task_names, cells))
    # as the flow's scenarios: a robot may hold on any target and on its own start
    return RosDesign(name, width, height, free,
                     (RobotDesign(names[0], 0, m, (0, 1), frozenset(cells + [0])),
                      RobotDesign(names[1], 7, m, (2, 3), frozenset(cells + [7]))), tasks)


GREEDY_TOML = '''
name = "greedy"
map = """
A . . 3
1 # 4 B
"""
[robots]
r1 = "A"
r2 = "B"
[targets]
t1 = "1"
t2 = 2
t3 = "3"
t4 = "4"
'''


def greedy_trace(design: RosDesign) -> Any:
    """The flow's simulation of :func:`greedy_design` (same grid, machines, allocation)."""
    from mcsynth.flow.compose import compose
    from mcsynth.flow.simulate import Status, run_trace
    scen = scenario_of(GREEDY_TOML)
    machines = {"r1": design.robots[0].strategy, "r2": design.robots[1].strategy}
    system = compose(scen, machines, {"r1": ["t1", "t2"], "r2": ["t3", "t4"]})
    tr = run_trace(system, [0, 7], horizon=1000)
    assert tr.status == Status.OK, tr.status
    return tr




def design_dir_trace(design_dir: Path, initial: list[int]) -> Any:
    """The flow's simulation of a design directory's allocation from ``initial`` (a Trace)."""
    from mcsynth.flow.compose import compose
    from mcsynth.flow.simulate import Status, run_trace
    from mcsynth.formats.strategy_json import read_strategy
    from mcsynth.robots.scenario import load_scenario
    scen = load_scenario(design_dir / "scenario.toml")
    machines = {r: read_strategy(design_dir / "strategies" / f"{r}.json") for r in scen.robot_names}
    alloc = json.loads((design_dir / "allocation.json").read_text())["robots"]
    system = compose(scen, machines, alloc)
    tr = run_trace(system, initial, horizon=10_000)
    assert tr.status == Status.OK, tr.status
    return tr
