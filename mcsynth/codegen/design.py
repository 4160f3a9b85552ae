"""The validated design that ROS code generation consumes.

A :class:`RosDesign` is what step 8 of the paper's flow (Spellini et al.,
Sec. 6) needs from steps 1-7: the occupancy grid, each robot's initial cell,
its synthesized Mealy machine (the C_R strategy) and its allocated targets
in order.  :func:`load_design` reads it from a design directory written by
``mcsynth flow`` (``scenario.toml``, ``strategies/<robot>.json``,
``allocation.json``); tests may build one directly.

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
from typing import Any

from mcsynth.errors import McsynthError
from mcsynth.strategy.mealy import Mealy

__all__ = [
    "COMMANDS", "DELTAS", "SENSOR_INPUTS", "RobotDesign", "RosDesign",
    "load_design", "command_codes", "cell_of", "step_cell",
]

# canonical command numbering on the ROS wire (RobotOutput.command)
COMMANDS: tuple[str, ...] = ("stay", "up", "down", "left", "right")
# (drow, dcol) of each canonical command
DELTAS: tuple[tuple[int, int], ...] = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))
SENSOR_INPUTS: tuple[str, ...] = ("sensor_up", "sensor_down", "sensor_left", "sensor_right")
_KNOWN_INPUTS = SENSOR_INPUTS + ("position", "target")


@dataclass(frozen=True, eq=False)
class RobotDesign:
    """One robot: its scenario name, initial cell, strategy and targets (cells, in order)."""

    name: str
    initial: int
    strategy: Mealy
    targets: tuple[int, ...] = ()
    target_names: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class RosDesign:
    """The grid (row-major ``free`` flags) and the robots; see the module docstring."""

    name: str
    width: int
    height: int
    free: tuple[bool, ...]
    robots: tuple[RobotDesign, ...]
    cell_size: float = 0.5

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    @property
    def n_targets(self) -> int:
        return sum(len(r.targets) for r in self.robots)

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
        starts: set[int] = set()
        for r in self.robots:
            for cell in (r.initial,) + r.targets:
                if not 0 <= cell < self.n_cells or not self.free[cell]:
                    raise McsynthError(f"robot {r.name!r}: cell {cell} is not a free cell "
                                       f"of the {self.width}x{self.height} grid")
            if r.initial in starts:
                raise McsynthError(f"robot {r.name!r} starts in an occupied cell {r.initial}")
            starts.add(r.initial)
            if len(r.target_names) not in (0, len(r.targets)):
                raise McsynthError(f"robot {r.name!r}: {len(r.target_names)} target names "
                                   f"for {len(r.targets)} targets")
            m = r.strategy
            names = [v.name for v in m.inputs]
            extra = [n for n in names if n not in _KNOWN_INPUTS]
            if extra:
                raise McsynthError(
                    f"robot {r.name!r}: strategy input {extra[0]!r} is not carried by "
                    f"EnvOutput; the inputs must be among {', '.join(_KNOWN_INPUTS)}")
            outs = [v.name for v in m.outputs]
            if "command" not in outs:
                raise McsynthError(f"robot {r.name!r}: strategy has no output 'command' "
                                   f"(outputs: {', '.join(outs) or 'none'})")
            command_codes(m, r.name)
            if m.initial.size == 0:
                raise McsynthError(f"robot {r.name!r}: strategy has no initial node")


def command_codes(m: Mealy, robot: str = "?") -> list[int]:
    """For each code of the strategy's ``command`` domain, its canonical command index."""
    var = next(v for v in m.outputs if v.name == "command")
    dom = var.domain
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
    dr, dc = DELTAS[command]
    row, col = divmod(cell, design.width)
    row, col = row + dr, col + dc
    if not (0 <= row < design.height and 0 <= col < design.width):
        return None
    nxt = row * design.width + col
    return nxt if design.free[nxt] else None


def load_design(design_dir: str | Path) -> RosDesign:
    """Read a design directory written by ``mcsynth flow`` (see the module docstring)."""
    d = Path(design_dir)
    scen_path = d / "scenario.toml"
    if not scen_path.is_file():
        raise McsynthError(f"{d}: not a design directory (no scenario.toml); "
                           f"write one with `mcsynth flow SCENARIO -o {d}`")
    try:
        from mcsynth.robots import load_scenario  # type: ignore[attr-defined]
        from mcsynth.formats import strategy_json  # type: ignore[attr-defined]
    except ImportError as e:  # the scenario/format helpers are not part of this build
        raise McsynthError(f"cannot read design directories in this build: {e}") from e
    scen: Any = load_scenario(scen_path)
    alloc_path = d / "allocation.json"
    try:
        alloc = json.loads(alloc_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise McsynthError(f"{alloc_path}: missing (run `mcsynth flow` first)") from None
    except json.JSONDecodeError as e:
        raise McsynthError(f"{alloc_path}:{e.lineno}:{e.colno}: {e.msg}") from None
    return _design_from_scenario(d, scen, alloc, strategy_json)


def _design_from_scenario(d: Path, scen: Any, alloc: dict[str, Any],
                          strategy_json: Any) -> RosDesign:
    grid = scen.grid
    width, height = int(grid.width), int(grid.height)
    free = tuple(bool(grid.is_free(c)) for c in range(width * height))
    targets = {t.name: t for t in scen.targets}
    by_robot = alloc.get("robots", {})
    robots = []
    for r in scen.robots:
        path = d / "strategies" / f"{r.name}.json"
        if not path.is_file():
            raise McsynthError(f"{path}: missing strategy for robot {r.name!r}")
        m = strategy_json.load(path)
        names = list(by_robot.get(r.name, []))
        unknown = [n for n in names if n not in targets]
        if unknown:
            raise McsynthError(f"{d / 'allocation.json'}: robot {r.name!r} is allocated "
                               f"unknown target {unknown[0]!r}")
        robots.append(RobotDesign(
            name=r.name, initial=int(r.initial), strategy=m,
            targets=tuple(int(targets[n].cell) for n in names),
            target_names=tuple(names)))
    design = RosDesign(name=str(getattr(scen, "name", d.name)), width=width, height=height,
                       free=free, robots=tuple(robots))
    design.validate()
    return design
