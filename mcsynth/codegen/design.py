"""The validated design that ROS code generation consumes.

A :class:`RosDesign` is what step 8 of the paper's flow (Spellini et al.,
Sec. 6) needs from steps 1-7: the occupancy grid, each robot's initial cell,
its synthesized Mealy machine (the C_R strategy), the mission's tasks (cell,
predecessors, deadline) and each robot's allocated tasks in order, with the
cells it may be told to hold in (the flow's scheduler parks a robot on its
own cell while its next task is not released).  :func:`load_design` reads
it from a design directory written by ``mcsynth flow`` (``scenario.toml``,
``strategies/<robot>.json``, ``allocation.json``);
:func:`design_from_scenario` builds it from the flow's objects.

Strategy variables may carry the robot's name as in the paper's contracts
(``position_r1``); :func:`input_fields` maps them onto the ``EnvOutput``
fields (four sensors, position, target).

Grid convention: cells are numbered row-major from the top-left corner,
``cell = row * width + col``; ``up`` decreases the row.  Commands are
carried in ROS messages in a canonical numbering (:data:`COMMANDS`), into
which each strategy's own ``command`` domain is translated at generation
time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from mcsynth.errors import Loc, McsynthError, read_source
from mcsynth.strategy.mealy import Mealy

__all__ = [
    "COMMANDS", "DELTAS", "SENSOR_INPUTS", "Task", "RobotDesign", "RosDesign",
    "load_design", "design_verdict", "design_from_scenario", "command_codes", "command_index",
    "output_index",
    "input_fields", "cell_of", "step_cell",
]

# canonical command numbering on the ROS wire (RobotOutput.command)
COMMANDS: tuple[str, ...] = ("stay", "up", "down", "left", "right")
# (drow, dcol) of each canonical command
DELTAS: tuple[tuple[int, int], ...] = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))
SENSOR_INPUTS: tuple[str, ...] = ("sensor_up", "sensor_down", "sensor_left", "sensor_right")
# make_way: robust robots on one-way lanes (mcsynth.robots.lanes) step aside when asked
_KNOWN_INPUTS = SENSOR_INPUTS + ("position", "target", "make_way")


@dataclass(frozen=True)
class Task:
    """A target of the mission: its cell, the tasks that must be reached first, a deadline."""

    name: str
    cell: int
    preds: tuple[int, ...] = ()
    deadline: int | None = None


@dataclass(frozen=True, eq=False)
class RobotDesign:
    """One robot: its scenario name, initial cell, strategy, allocated tasks in order.

    ``tasks`` index :attr:`RosDesign.tasks`; ``hold_cells`` are the cells the
    mission may give as target to make the robot wait where it is (the flow
    parks a robot on its own cell while its next task is not released).
    """

    name: str
    initial: int
    strategy: Mealy
    tasks: tuple[int, ...] = ()
    hold_cells: frozenset[int] = frozenset()


@dataclass(frozen=True, eq=False)
class RosDesign:
    """The grid (row-major ``free`` flags), the tasks and the robots; see the module docstring.

    ``closed`` holds the (cell, canonical command) moves that one-way lanes
    forbid (:mod:`mcsynth.robots.lanes`): such a move is like a move into a
    wall, and the sensor that way reads blocked.
    """

    name: str
    width: int
    height: int
    free: tuple[bool, ...]
    robots: tuple[RobotDesign, ...]
    tasks: tuple[Task, ...] = ()
    cell_size: float = 0.5
    closed: frozenset[tuple[int, int]] = frozenset()
    # who raises a robot's ``make_way`` input (a robust robot that has one): "lanes" (it
    # rests on its target and a lane leads another robot into it, mcsynth.robots.lanes)
    # or "priority" (priority make-way off lanes, mcsynth.robots.traffic), as the flow's
    # simulator does (mcsynth.flow.compose.make_way_rule)
    make_way_rule: str = "lanes"
    # why this design is generated although it did not pass validation (codegen --force),
    # said in the generated README; None for a validated design
    unvalidated: str | None = None

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    @property
    def n_targets(self) -> int:
        return sum(len(r.tasks) for r in self.robots)

    def robot_cells(self, i: int) -> tuple[int, ...]:
        """The cells of robot ``i``'s tasks, in allocated order."""
        return tuple(self.tasks[t].cell for t in self.robots[i].tasks)

    def validate(self) -> None:
        """Raise :class:`McsynthError` if the design cannot be turned into ROS code."""
        if self.width < 1 or self.height < 1 or len(self.free) != self.n_cells:
            raise McsynthError(f"design {self.name!r}: grid {self.width}x{self.height} "
                               f"does not match {len(self.free)} cell flags")
        if not self.robots:
            raise McsynthError(f"design {self.name!r} has no robots")
        if len(self.robots) > 99:
            raise McsynthError(f"design {self.name!r}: at most 99 robots (topics /r01../r99)")
        if not 0.05 <= self.cell_size <= 100.0:
            raise McsynthError(f"cell size {self.cell_size} m is outside 0.05..100")
        for t in self.tasks:
            if not 0 <= t.cell < self.n_cells or not self.free[t.cell]:
                raise McsynthError(f"task {t.name!r}: cell {t.cell} is not a free cell")
            if any(not 0 <= p < len(self.tasks) for p in t.preds):
                raise McsynthError(f"task {t.name!r}: unknown predecessor")
        starts: set[int] = set()
        for r in self.robots:
            if not 0 <= r.initial < self.n_cells or not self.free[r.initial]:
                raise McsynthError(f"robot {r.name!r}: initial cell {r.initial} is not a free "
                                   f"cell of the {self.width}x{self.height} grid")
            if r.initial in starts:
                raise McsynthError(f"robot {r.name!r} starts in an occupied cell {r.initial}")
            starts.add(r.initial)
            if any(not 0 <= t < len(self.tasks) for t in r.tasks):
                raise McsynthError(f"robot {r.name!r}: allocated an unknown task")
            if any(not 0 <= c < self.n_cells for c in r.hold_cells):
                raise McsynthError(f"robot {r.name!r}: hold cell outside the grid")
            m = r.strategy
            input_fields(m, r.name)
            command_index(m, r.name)
            command_codes(m, r.name)
            if m.initial.size == 0:
                raise McsynthError(f"robot {r.name!r}: strategy has no initial node")


def _find(names: list[str], base: str, robot: str) -> int:
    # the paper's contracts suffix every variable with its robot: position_r1
    for want in (base, f"{base}_{robot}", f"{robot}_{base}"):
        if want in names:
            return names.index(want)
    return -1


def input_fields(m: Mealy, robot: str = "?") -> list[str | None]:
    """For each strategy input, the EnvOutput field carrying it (None: a one-value constant)."""
    names = [v.name for v in m.inputs]
    out: list[str | None] = [None] * len(names)
    for f in _KNOWN_INPUTS:
        j = _find(names, f, robot)
        if j >= 0:
            out[j] = f
    for j, v in enumerate(m.inputs):
        if out[j] is None and v.domain.size != 1:
            raise McsynthError(
                f"robot {robot!r}: strategy input {v.name!r} is not carried by EnvOutput; "
                f"the inputs must be among {', '.join(_KNOWN_INPUTS)} (or have one value)")
        if out[j] is not None and v.domain.is_enum:
            raise McsynthError(f"robot {robot!r}: input {v.name!r} must be Boolean or integer")
    return out


def output_index(m: Mealy, base: str, robot: str = "?") -> int:
    return _find([v.name for v in m.outputs], base, robot)


def command_index(m: Mealy, robot: str = "?") -> int:
    j = output_index(m, "command", robot)
    if j < 0:
        outs = [v.name for v in m.outputs]
        raise McsynthError(f"robot {robot!r}: strategy has no output 'command' "
                           f"(outputs: {', '.join(outs) or 'none'})")
    return j


def command_codes(m: Mealy, robot: str = "?") -> list[int]:
    """For each code of the strategy's ``command`` domain, its canonical command index."""
    dom = m.outputs[command_index(m, robot)].domain
    if dom.is_enum:
        out = []
        for val in dom.values:
            if val not in COMMANDS:
                raise McsynthError(f"robot {robot!r}: command value {val!r} is not one of "
                                   f"{', '.join(COMMANDS)}")
            out.append(COMMANDS.index(val))
        return out
    if dom.is_int and 0 <= dom.lo and dom.hi < len(COMMANDS):
        # integer commands follow the enum's order: 0 stay, 1 up, 2 down, 3 left, 4 right
        return list(range(dom.lo, dom.hi + 1))
    raise McsynthError(f"robot {robot!r}: command domain {dom} is neither an enum of "
                       f"{', '.join(COMMANDS)} nor an integer range within 0..4")


def cell_of(design: RosDesign, row: int, col: int) -> int:
    return row * design.width + col


def step_cell(design: RosDesign, cell: int, command: int) -> int | None:
    """The cell reached from ``cell`` by canonical ``command`` (None if off-grid or blocked)."""
    if (cell, command) in getattr(design, "closed", ()):  # test doubles carry only the grid
        return None
    dr, dc = DELTAS[command]
    row, col = divmod(cell, design.width)
    row, col = row + dr, col + dc
    if not (0 <= row < design.height and 0 <= col < design.width):
        return None
    nxt = row * design.width + col
    return nxt if design.free[nxt] else None


def design_from_scenario(scenario: Any, machines: Mapping[str, Mealy],
                         allocation: Mapping[str, Sequence[str]], *,
                         initial: Mapping[str, int] | None = None,
                         cell_size: float = 0.5) -> RosDesign:
    """The design of a scenario (:class:`mcsynth.robots.scenario.Scenario`), its robots'
    machines and an allocation (robot -> task names in order).

    A robot with several admissible initial cells starts in the first one
    unless ``initial`` names another (the generated launch file runs one
    initial condition; the flow validated them all).
    """
    grid = scenario.grid
    names = list(scenario.target_names)
    ix = {t: i for i, t in enumerate(names)}
    tasks = tuple(Task(t.name, int(t.cell), tuple(ix[p] for p in scenario.predecessors(t.name)),
                       t.deadline) for t in scenario.targets)
    known = {r.name for r in scenario.robots}
    strangers = sorted(set(initial or {}) - known)
    if strangers:
        raise McsynthError(f"no robot {strangers[0]!r} in scenario {scenario.name!r}; its robots "
                           f"are {', '.join(sorted(known))}")
    robots = []
    for r in scenario.robots:
        if r.name not in machines:
            raise McsynthError(f"no strategy for robot {r.name!r}")
        seq = list(allocation.get(r.name, ()))
        unknown = [t for t in seq if t not in ix]
        if unknown:
            raise McsynthError(f"robot {r.name!r} is allocated unknown target {unknown[0]!r}")
        start = int((initial or {}).get(r.name, r.initial[0]))
        if start not in r.initial:
            raise McsynthError(f"robot {r.name!r}: {start} is not one of its admissible initial "
                               f"cells {', '.join(map(str, r.initial))}")
        m = machines[r.name]
        fields = input_fields(m, r.name)
        hold = set(scenario.allowed_targets(r.name))
        if "target" in fields:
            dom = m.inputs[fields.index("target")].domain
            hold = {c for c in hold if dom.lo <= c <= dom.hi}
        robots.append(RobotDesign(r.name, start, m, tuple(ix[t] for t in seq), frozenset(hold)))
    # one-way lanes (a LaneGrid's closed (cell, direction) pairs), by canonical command
    closed = frozenset((int(c), COMMANDS.index(d)) for c, d in getattr(grid, "closed", ()))
    from mcsynth.flow.compose import make_way_rule
    design = RosDesign(str(scenario.name), int(grid.cols), int(grid.rows),
                       tuple(bool(grid.is_free(c)) for c in range(grid.ncells)),
                       tuple(robots), tasks, cell_size, closed, make_way_rule(scenario))
    design.validate()
    return design


def load_design(design_dir: str | Path, *, initial: Mapping[str, int] | None = None,
                machines: Mapping[str, Mealy] | None = None) -> RosDesign:
    """Read a design directory written by ``mcsynth flow`` (see the module docstring).

    ``machines`` are the robots' strategies when the caller holds them
    already (the flow, which has just written them): they are not read back.
    """
    d = Path(design_dir)
    scen_path = d / "scenario.toml"
    if not scen_path.is_file():
        raise McsynthError(f"{d}: not a design directory (no scenario.toml); "
                           f"write one with `mcsynth flow SCENARIO -o {d}`")
    from mcsynth.formats.strategy_json import read_strategy
    from mcsynth.robots.scenario import load_scenario
    scen = load_scenario(scen_path)
    alloc_path = d / "allocation.json"
    if not alloc_path.is_file():
        raise McsynthError(f"{alloc_path}: missing (the flow found no allocation?)")
    text = read_source(alloc_path, "allocation", McsynthError)
    try:
        alloc = json.loads(text)
    except json.JSONDecodeError as e:
        lines = text.splitlines()
        raise McsynthError(f"malformed allocation JSON: {e.msg}",
                           Loc(str(alloc_path), e.lineno, e.colno,
                               lines[e.lineno - 1] if 0 < e.lineno <= len(lines) else None)
                           ) from None
    except RecursionError:
        raise McsynthError("malformed allocation JSON: nested too deeply",
                           Loc(str(alloc_path), 1, 1, text.split("\n", 1)[0])) from None
    robots = alloc.get("robots") if isinstance(alloc, dict) else None
    if not isinstance(robots, dict) or not all(
            isinstance(v, list) and all(isinstance(t, str) for t in v) for v in robots.values()):
        raise McsynthError(f"{alloc_path}: expected {{\"robots\": {{robot: [target, ...]}}}}")
    got: dict[str, Mealy] = {}
    for r in scen.robots:
        if machines is not None and r.name in machines:
            got[r.name] = machines[r.name]
            continue
        path = d / "strategies" / f"{r.name}.json"
        if not path.is_file():
            raise McsynthError(f"{path}: missing strategy for robot {r.name!r}")
        # an instance of the robots' shared machine: its template, so that the
        # robots' controllers share one table (strategy_json.read_strategy)
        got[r.name] = read_strategy(path, cut=False)
    return design_from_scenario(scen, got, robots, initial=initial)


def design_verdict(design_dir: str | Path) -> str | None:
    """The flow's verdict recorded in ``DIR/flow.json`` (``"validated"`` when the
    composed system passed validation), or ``None`` when there is no readable
    ``flow.json`` (an interrupted flow, or a folder not written by the flow)."""
    path = Path(design_dir) / "flow.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    verdict = data.get("verdict") if isinstance(data, dict) else None
    return verdict if isinstance(verdict, str) else None
