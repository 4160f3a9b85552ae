'''Multi-robot scenarios: the TOML format, its loader and its checks.

A scenario is the design problem of the paper's case study (Spellini et
al., CODES+ISSS 2019, section 2.5): robots moving on an occupancy grid with
static obstacles must reach named targets, in a partial order, with some
targets done by the same robot (pick up -> deliver) and some by a deadline.

The file format (read with the standard library's ``tomllib``)::

    name = "demo"                 # optional; default: the file name
    description = "two robots"    # optional, free text
    max_steps = 40                # optional: the whole mission within 40 steps
    traffic = "lanes"             # optional: one-way lanes (mcsynth.robots.lanes);
                                  # default "free": every move between free cells

    # the grid, one text line per row, row-major cell numbers from 0
    # (cell = row * cols + col).  "." free, "#" obstacle, a letter or digit
    # marks a free cell that robots and targets refer to.  Blanks between
    # cells are optional: ". A #" and ".A#" are the same row.
    map = """
    A . . 1
    . # . .
    . . # 2
    B . . 3
    """

    [robots]
    r1 = "A"                      # a marker, a cell number ...
    r2 = ["B", 13]                # ... or a list: the admissible initial cells
    # r3 = { start = [0, 1] }     # the same as a table

    [targets]
    pick = "1"                              # a marker or a cell number
    drop = { at = "2", deadline = 25 }      # reached within 25 steps (at step 25
                                            # at the latest: a robot d cells away
                                            # reaches its target at step d)
    last = { at = "3", after = ["drop"] }   # only after "drop" was reached

    [mission]                     # optional
    order = [["pick", "last"]]    # pairs [a, b]: a is reached before b
    chains = [["pick", "drop"]]   # the same robot does these, in this order
    deadlines = { last = 40 }     # the same as a target's ``deadline``

Errors are :class:`~mcsynth.errors.ScenarioError` with ``file:line:col``;
for anything about a cell (a robot or target on an obstacle, an
unreachable target, a ragged row) the location is the cell's character in
the map text of the TOML file, so the caret points at it.

Names are data, never syntax.  ``name`` is one line of at most
:data:`MAX_TEXT` (200) characters (no control characters; default: the file
name), ``description`` free text of at most :data:`MAX_DESCRIPTION` (10,000).
Robot and target names are identifiers (letters, digits, ``_``, not
starting with a digit) of at most :data:`MAX_IDENT` (64) characters, because
they become parts of file names (``C_R_<robot>.mcs``,
``strategies/<robot>.json``), variables (``position_<robot>``,
``done_<target>``) and generated C++/Python identifiers.  Two robots, or
two targets, whose names are equal ignoring case and underscores
(``robot_1`` and ``robot1``, ``T_1`` and ``T__1``, ``R1`` and ``r1``) are
refused: the code generator's identifiers merge and strip underscores,
and case-insensitive file systems merge ``C_R_R1.mcs`` and ``C_R_r1.mcs``.
'''

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from mcsynth.errors import Loc, ScenarioError, read_source
from mcsynth.robots.grid import UNREACHABLE, Grid
from mcsynth.robots.lanes import orient
from mcsynth.text import CONTROL_RE, one_line

__all__ = ["Robot", "Target", "Scenario", "load_scenario", "parse_scenario", "MAX_IDENT",
           "MAX_TEXT", "MAX_DESCRIPTION", "name_key"]

#: longest robot or target name (a path component is at most 255 bytes)
MAX_IDENT = 64
#: longest scenario name
MAX_TEXT = 200
#: longest scenario description
MAX_DESCRIPTION = 10_000


def name_key(name: str) -> str:
    """What is left of a robot or target name after every sanitizer: no case, no ``_``.

    Two names with one key would be merged by some output (codegen's
    identifiers, a case-insensitive file system), so a scenario may not
    have both.
    """
    return name.replace("_", "").lower()

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_MARKER = re.compile(r"[A-Za-z0-9]\Z")
_TOP_KEYS = ("name", "description", "max_steps", "traffic", "map", "robots", "targets",
             "mission")
_TRAFFIC = ("free", "lanes")
# sane bounds: beyond these the contracts, the game or the simulation cannot fit a
# machine (steps x cells of the simulation, cells x robots of the contracts)
MAX_STEPS = 100_000         # max_steps and every deadline
MAX_CELLS = 10_000          # cells of the map (e.g. 100 x 100)
MAX_ROBOTS = 100
MAX_TARGETS = 1_000
_MISSION_KEYS = ("order", "chains", "deadlines")


@dataclass(frozen=True)
class Robot:
    """A robot and the cells it may start in (one cell: a fixed start)."""

    name: str
    initial: tuple[int, ...]


@dataclass(frozen=True)
class Target:
    """A named target cell, optionally with a deadline (steps from the start)."""

    name: str
    cell: int
    deadline: int | None = None


@dataclass(frozen=True)
class Scenario:
    """A loaded, checked scenario (see the module docstring for the file format).

    ``order`` holds the pairs ``(a, b)``: target ``a`` is reached before
    ``b``, as written (``after`` lists and ``[mission] order``); chains
    add their consecutive pairs on top, see :attr:`precedence`.
    """

    name: str
    grid: Grid
    robots: tuple[Robot, ...]
    targets: tuple[Target, ...]
    order: tuple[tuple[str, str], ...] = ()
    chains: tuple[tuple[str, ...], ...] = ()
    max_steps: int | None = None
    description: str = ""
    markers: tuple[tuple[str, int], ...] = ()
    # "lanes": ``grid`` is a :class:`~mcsynth.robots.lanes.LaneGrid` (one-way lanes)
    traffic: str = "free"
    path: str | None = field(default=None, compare=False)
    # where things are written in the file: "cell:5" (the map character),
    # "robot:r1", "target:T1", "max_steps", "chains"; generated clauses carry
    # these locations so that explanations point into the scenario
    locs: Mapping[str, Loc] = field(default_factory=dict, compare=False, repr=False)

    def loc(self, key: str) -> Loc | None:
        """The source location of ``key`` (see ``locs``), if known."""
        return self.locs.get(key)

    # -- lookups ---------------------------------------------------------
    def robot(self, name: str) -> Robot:
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(name)

    def target(self, name: str) -> Target:
        for t in self.targets:
            if t.name == name:
                return t
        raise KeyError(name)

    @property
    def robot_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.robots)

    @property
    def target_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.targets)

    @property
    def target_cells(self) -> tuple[int, ...]:
        return tuple(t.cell for t in self.targets)

    @property
    def deadlines(self) -> dict[str, int]:
        return {t.name: t.deadline for t in self.targets if t.deadline is not None}

    @property
    def precedence(self) -> tuple[tuple[str, str], ...]:
        """All ``(before, after)`` pairs: ``order`` plus consecutive chain members."""
        pairs = list(self.order)
        for ch in self.chains:
            pairs.extend(zip(ch, ch[1:]))
        return tuple(dict.fromkeys(pairs))

    def predecessors(self, target: str) -> tuple[str, ...]:
        """The targets that must be reached before ``target`` (direct precedence)."""
        return tuple(a for a, b in self.precedence if b == target)

    def chain_of(self, target: str) -> tuple[str, ...] | None:
        for ch in self.chains:
            if target in ch:
                return ch
        return None

    def allowed_targets(self, robot: str) -> tuple[int, ...]:
        """Cells the mission may send ``robot`` to: its start cells (parking) and every
        target, except those that it cannot reach from one of its start cells and
        another robot can (so on a connected map: every target)."""
        r = self.robot(robot)
        mine = _reach(self.grid, r.initial)
        others = [_reach(self.grid, q.initial) for q in self.robots if q.name != robot]
        cells = [t.cell for t in self.targets
                 if t.cell in mine or not any(t.cell in o for o in others)]
        return tuple(sorted(set(cells + list(r.initial))))

    def steps_bound(self) -> int:
        """The saturation bound of the robots' ``steps`` counters.

        The longest shortest path between two cells a robot may be sent
        between (its start cells and every target): a robot following
        shortest paths never saturates it, one that waits or detours does.
        """
        g = self.grid
        best = 1
        for r in self.robots:
            ends = self.allowed_targets(r.name)
            for a in ends:
                d = g.shortest_path_lengths(a)
                best = max(best, max(int(d[b]) for b in ends))
        return best

    def cell_label(self, cell: int) -> str:
        """A short human name for ``cell``: its marker, else its number."""
        for m, c in self.markers:
            if c == cell:
                return f"{cell} ({m})"
        return str(cell)


# ---------------------------------------------------------------------------
# loading


def load_scenario(path: str | Path, *, strict: bool = True) -> Scenario:
    """Read and check a scenario file.

    ``strict=False`` skips the reachability check (every target reachable
    from every admissible start), so that a deliberately walled-off
    target can be turned into an unrealizable contract.
    """
    p = Path(path)
    text = read_source(p, "scenario", ScenarioError)
    return parse_scenario(text, str(p), strict=strict, default_name=p.stem)


def parse_scenario(text: str, filename: str = "<string>", *, strict: bool = True,
                   default_name: str = "scenario") -> Scenario:
    """Parse scenario TOML ``text`` (see :func:`load_scenario`)."""
    return _Loader(text, filename, strict, default_name).load()


class _Loader:
    """One parse: keeps the raw text so that errors point into it."""

    def __init__(self, text: str, filename: str, strict: bool, default_name: str) -> None:
        self.text = text
        self.filename = filename
        self.lines = text.splitlines()
        self.strict = strict
        self.default_name = default_name
        self.cell_loc: dict[int, Loc] = {}
        self.map_loc: Loc | None = None
        # "robot"/"target" -> name_key -> the first name with that key
        self.name_keys: dict[str, dict[str, str]] = {}

    # -- locations -------------------------------------------------------
    def loc(self, line: int, col: int) -> Loc:
        src = self.lines[line - 1] if 0 < line <= len(self.lines) else None
        return Loc(self.filename, line, col, src)

    def _section_range(self, section: str | None) -> tuple[int, int]:
        """0-based line range [start, end) of a ``[section]`` (None: the top level)."""
        start, end = 0, len(self.lines)
        header = re.compile(r"\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
        if section is None:
            for i, ln in enumerate(self.lines):
                if header.match(ln):
                    return 0, i
            return start, end
        found = None
        for i, ln in enumerate(self.lines):
            m = header.match(ln)
            if m is None:
                continue
            name = m.group(1)
            if found is None and (name == section or name.startswith(section + ".")):
                found = i
            elif found is not None and not (name == section or name.startswith(section + ".")):
                return found, i
        if found is None:
            return 0, 0
        return found, end

    def key_loc(self, key: str, section: str | None = None) -> Loc:
        """Where ``key = ...`` (or ``[section.key]``) is written; the section header else."""
        lo, hi = self._section_range(section)
        pat = re.compile(r'\s*(["\']?)' + re.escape(key) + r'\1\s*=')
        for i in range(lo, hi):
            m = pat.match(self.lines[i])
            if m:
                return self.loc(i + 1, len(self.lines[i]) - len(self.lines[i].lstrip()) + 1)
        if section is None:
            head = re.compile(r"\s*\[\[?\s*[\"']?" + re.escape(key) + r"[\"']?\s*[\].]")
            for i, ln in enumerate(self.lines):
                if head.match(ln):
                    return self.loc(i + 1, ln.index("[") + 1)
        if section is not None:
            sub = re.compile(r"\s*\[\s*" + re.escape(section) + r"\s*\.\s*[\"']?"
                             + re.escape(key) + r"[\"']?\s*\]")
            for i, ln in enumerate(self.lines):
                if sub.match(ln):
                    return self.loc(i + 1, ln.index("[") + 1)
            if hi > lo:
                return self.loc(lo + 1, 1)
        return self.loc(1, 1)

    def value_loc(self, needle: str, section: str | None, key: str | None = None) -> Loc:
        """Where the quoted string ``needle`` is written in ``section`` (key line else)."""
        lo, hi = self._section_range(section)
        if key is not None:
            kl = self.key_loc(key, section)
            lo = max(lo, kl.line - 1)
        pat = re.compile(r'(["\'])' + re.escape(needle) + r"\1")
        for i in range(lo, hi):
            m = pat.search(self.lines[i])
            if m:
                return self.loc(i + 1, m.start() + 1)
        return self.key_loc(key, section) if key else self.loc(max(lo, 0) + 1, 1)

    def err(self, message: str, loc: Loc | None) -> ScenarioError:
        return ScenarioError(message, loc)

    # -- parsing ---------------------------------------------------------
    def load(self) -> Scenario:
        try:
            data = tomllib.loads(self.text)
        except tomllib.TOMLDecodeError as e:
            line, col = _toml_error_position(str(e))
            msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(e))
            raise self.err(f"invalid TOML: {msg}", self.loc(line, col)) from None
        except RecursionError:
            raise self.err("invalid TOML: arrays or tables nested too deeply",
                           self.loc(1, 1)) from None
        for k in data:
            if k not in _TOP_KEYS:
                raise self.err(f'unknown key "{k}", the keys of a scenario are: '
                               f'{", ".join(_TOP_KEYS)}', self.key_loc(k))
        name = data.get("name", one_line(self.default_name, MAX_TEXT))
        if not isinstance(name, str) or not name:
            raise self.err("name must be a non-empty string", self.key_loc("name"))
        if CONTROL_RE.search(name):
            raise self.err(f'name must be one line of text without control characters, got '
                           f'"{one_line(name, 60)}"', self.key_loc("name"))
        if len(name) > MAX_TEXT:
            raise self.err(f"name is {len(name)} characters long, at most {MAX_TEXT}",
                           self.key_loc("name"))
        description = data.get("description", "")
        if not isinstance(description, str):
            raise self.err("description must be a string", self.key_loc("description"))
        if len(description) > MAX_DESCRIPTION:
            raise self.err(f"description is {len(description)} characters long, at most "
                           f"{MAX_DESCRIPTION}", self.key_loc("description"))
        max_steps = data.get("max_steps")
        if max_steps is not None and (not isinstance(max_steps, int) or isinstance(max_steps, bool)
                                      or max_steps < 1):
            raise self.err(f"max_steps must be a positive integer, got {max_steps!r}",
                           self.key_loc("max_steps"))
        if max_steps is not None and max_steps > MAX_STEPS:
            raise self.err(f"max_steps = {max_steps} is too large (at most {MAX_STEPS:,} steps)",
                           self.key_loc("max_steps"))
        if "map" not in data:
            raise self.err('a scenario needs a "map"', self.loc(1, 1))
        grid, markers = self.parse_map(data["map"])
        traffic = data.get("traffic", "free")
        if traffic not in _TRAFFIC:
            raise self.err(f"traffic must be one of {', '.join(map(repr, _TRAFFIC))}, got "
                           f"{traffic!r}", self.key_loc("traffic"))
        if traffic == "lanes":
            grid = orient(grid)
        self.grid = grid
        self.markers = markers
        robots = self.parse_robots(data.get("robots"))
        if len(robots) > MAX_ROBOTS:
            raise self.err(f"{len(robots)} robots are too many (at most {MAX_ROBOTS})",
                           self.key_loc("robots"))
        mission = data.get("mission", {})
        if not isinstance(mission, dict):
            raise self.err("[mission] must be a table", self.key_loc("mission"))
        for k in mission:
            if k not in _MISSION_KEYS:
                raise self.err(f'unknown key "{k}" in [mission], the keys are: '
                               f'{", ".join(_MISSION_KEYS)}', self.key_loc(k, "mission"))
        targets, after = self.parse_targets(data.get("targets"), mission.get("deadlines", {}))
        if len(targets) > MAX_TARGETS:
            raise self.err(f"{len(targets)} targets are too many (at most {MAX_TARGETS})",
                           self.key_loc("targets"))
        self.check_markers_used()
        order = self.parse_order(mission.get("order", []), after, {t.name for t in targets})
        chains = self.parse_chains(mission.get("chains", []), {t.name for t in targets})
        self.check_acyclic(order, chains)
        self.check_starts(robots)
        if self.strict:
            self.check_reachable(robots, targets, chains)
        if max_steps is not None:
            for t in targets:
                if t.deadline is not None and t.deadline > max_steps:
                    raise self.err(
                        f"the deadline {t.deadline} of target {t.name} is after max_steps = "
                        f"{max_steps}", self._deadline_loc(t.name))
        locs: dict[str, Loc] = {f"cell:{c}": loc for c, loc in self.cell_loc.items()}
        for r in robots:
            locs[f"robot:{r.name}"] = self.key_loc(r.name, "robots")
        for t in targets:
            locs[f"target:{t.name}"] = self.key_loc(t.name, "targets")
        if max_steps is not None:
            locs["max_steps"] = self.key_loc("max_steps")
        if chains:
            locs["chains"] = self.key_loc("chains", "mission")
        return Scenario(
            name=name, grid=grid, robots=robots, targets=targets, order=order,
            chains=chains, max_steps=max_steps, description=description, traffic=traffic,
            markers=tuple(sorted(markers.items(), key=lambda kv: kv[1])),
            path=self.filename, locs=locs)

    # the map -------------------------------------------------------------
    def _map_origin(self, value: str) -> tuple[int, int] | None:
        """(0-based raw line, 0-based col) where the map string's text starts."""
        m = re.search(r'^[ \t]*map[ \t]*=[ \t]*("""|\'\'\'|"|\')', self.text, re.MULTILINE)
        if m is None:
            return None
        pos = m.end()
        if m.group(1) in ('"""', "'''") and self.text[pos:pos + 1] == "\n":
            pos += 1
        elif m.group(1) in ('"""', "'''") and self.text[pos:pos + 2] == "\r\n":
            pos += 2
        line = self.text.count("\n", 0, pos)
        col = pos - (self.text.rfind("\n", 0, pos) + 1)
        # a basic string with escapes would shift columns: check the text matches
        if not self.text[pos:].startswith(value[:min(len(value), 200)].split("\n")[0]):
            return None
        return line, col

    def parse_map(self, value: Any) -> tuple[Grid, dict[str, int]]:
        mloc = self.key_loc("map")
        self.map_loc = mloc
        if not isinstance(value, str):
            raise self.err("map must be a string (use a multi-line \"\"\" string)", mloc)
        origin = self._map_origin(value)
        vlines = value.split("\n")
        rows: list[list[tuple[str, Loc]]] = []
        for i, vl in enumerate(vlines):
            lloc: tuple[int, int | None]
            if origin is None:
                lloc = (mloc.line, None)
            else:
                lloc = (origin[0] + 1 + i, origin[1] if i == 0 else 0)
            cells = []
            for j, ch in enumerate(vl):
                if ch in " \t\r":
                    continue
                base = lloc[1]
                cloc = mloc if base is None else self.loc(lloc[0], base + j + 1)
                cells.append((ch, cloc))
            rows.append(cells)
        while rows and not rows[-1]:
            rows.pop()
        while rows and not rows[0]:
            rows.pop(0)
        if not rows:
            raise self.err("the map is empty", mloc)
        for r in rows:
            if not r:
                raise self.err("the map has an empty row", mloc)
        width = len(rows[0])
        for i, r in enumerate(rows[1:], start=2):
            if len(r) != width:
                if len(r) > width:
                    where = r[width][1]
                else:
                    last = r[-1][1]
                    where = Loc(last.file, last.line, last.col + 1, last.source_line)
                raise self.err(f"ragged map: row {i} has {len(r)} cells, row 1 has {width}", where)
        nrows = len(rows)
        if nrows * width > MAX_CELLS:
            raise self.err(f"the map has {nrows} x {width} = {nrows * width:,} cells, too many "
                           f"(at most {MAX_CELLS:,})", mloc)
        obstacles: set[int] = set()
        markers: dict[str, int] = {}
        self.marker_loc: dict[str, Loc] = {}
        for i, r in enumerate(rows):
            for j, (ch, cloc) in enumerate(r):
                cell = i * width + j
                self.cell_loc[cell] = cloc
                if ch == ".":
                    continue
                if ch == "#":
                    obstacles.add(cell)
                    continue
                if not _MARKER.match(ch):
                    raise self.err(
                        f'unexpected character "{ch}" in the map: use "." (free), "#" '
                        f"(obstacle) or a letter or digit (a marked free cell)", cloc)
                if ch in markers:
                    first = self.marker_loc[ch]
                    raise self.err(f'marker "{ch}" is used twice in the map '
                                   f"(first at line {first.line}, column {first.col})", cloc)
                markers[ch] = cell
                self.marker_loc[ch] = cloc
        return Grid(nrows, width, frozenset(obstacles)), markers

    def at(self, cell: int) -> Loc | None:
        return self.cell_loc.get(cell, self.map_loc)

    def resolve_cell(self, ref: Any, what: str, loc: Loc) -> int:
        """A cell from a marker (str) or a cell number (int)."""
        if isinstance(ref, bool):
            raise self.err(f"{what}: expected a map marker or a cell number, got {ref!r}", loc)
        if isinstance(ref, str):
            if ref not in self.markers:
                known = ", ".join(f'"{m}"' for m in self.markers) or "(none)"
                raise self.err(f'{what}: unknown map marker "{ref}", the markers are: {known}',
                               loc)
            self.used_markers.add(ref)
            return self.markers[ref]
        if isinstance(ref, int):
            if not 0 <= ref < self.grid.ncells:
                raise self.err(f"{what}: cell {ref} is outside the map (cells 0.."
                               f"{self.grid.ncells - 1})", loc)
            return ref
        raise self.err(f"{what}: expected a map marker or a cell number, got {ref!r}", loc)

    # names ---------------------------------------------------------------
    def check_name(self, name: str, what: str, loc: Loc) -> None:
        """A robot or target name: an identifier, not too long, not too like another."""
        if not _IDENT.match(name):
            raise self.err(f'{what} name "{one_line(name, 60)}" is not an identifier '
                           f"(letters, digits, _)", loc)
        if len(name) > MAX_IDENT:
            raise self.err(f'{what} name "{name[:20]}..." is {len(name)} characters long, '
                           f"at most {MAX_IDENT}", loc)
        seen = self.name_keys.setdefault(what, {})
        other = seen.get(name_key(name))
        if other is not None:
            raise self.err(f'{what} names "{other}" and "{name}" differ only in case or '
                           f"underscores, which generated code and file names do not keep "
                           f"apart; rename one", loc)
        seen[name_key(name)] = name

    # robots --------------------------------------------------------------
    def parse_robots(self, value: Any) -> tuple[Robot, ...]:
        self.used_markers: set[str] = set()
        if not isinstance(value, dict) or not value:
            raise self.err("a scenario needs a [robots] table with at least one robot",
                           self.key_loc("robots"))
        robots = []
        for name, spec in value.items():
            kloc = self.key_loc(name, "robots")
            self.check_name(name, "robot", kloc)
            if isinstance(spec, dict):
                extra = set(spec) - {"start"}
                if extra:
                    raise self.err(f'unknown key "{sorted(extra)[0]}" for robot {name}, '
                                   f'the key is: start', kloc)
                if "start" not in spec:
                    raise self.err(f"robot {name} needs a start cell", kloc)
                spec = spec["start"]
            refs = spec if isinstance(spec, list) else [spec]
            if not refs:
                raise self.err(f"robot {name} needs at least one start cell", kloc)
            cells = []
            for ref in refs:
                rloc = self.value_loc(ref, "robots", name) if isinstance(ref, str) else kloc
                c = self.resolve_cell(ref, f"robot {name}", rloc)
                if c in self.grid.obstacles:
                    raise self.err(f"robot {name} starts on an obstacle (cell {c})", self.at(c))
                if c in cells:
                    raise self.err(f"robot {name}: start cell {c} is listed twice", rloc)
                cells.append(c)
            robots.append(Robot(name, tuple(cells)))
        return tuple(robots)

    # targets -------------------------------------------------------------
    def _deadline_loc(self, name: str) -> Loc:
        lo, hi = self._section_range("targets")
        kl = self.key_loc(name, "targets")
        return kl if hi > lo else self.key_loc("deadlines", "mission")

    def parse_targets(self, value: Any, deadlines: Any
                      ) -> tuple[tuple[Target, ...], list[tuple[str, str, Loc]]]:
        if not isinstance(value, dict) or not value:
            raise self.err("a scenario needs a [targets] table with at least one target",
                           self.key_loc("targets"))
        if not isinstance(deadlines, dict):
            raise self.err("[mission] deadlines must be a table target = steps",
                           self.key_loc("deadlines", "mission"))
        targets: list[Target] = []
        after: list[tuple[str, str, Loc]] = []
        by_cell: dict[int, str] = {}
        for name, spec in value.items():
            kloc = self.key_loc(name, "targets")
            self.check_name(name, "target", kloc)
            deadline = None
            if isinstance(spec, dict):
                extra = set(spec) - {"at", "after", "deadline"}
                if extra:
                    raise self.err(f'unknown key "{sorted(extra)[0]}" for target {name}, '
                                   f"the keys are: at, after, deadline", kloc)
                if "at" not in spec:
                    raise self.err(f"target {name} needs a cell: at = ...", kloc)
                ref = spec["at"]
                deadline = spec.get("deadline")
                preds = spec.get("after", [])
                if isinstance(preds, str):
                    preds = [preds]
                if not isinstance(preds, list) or not all(isinstance(p, str) for p in preds):
                    raise self.err(f"target {name}: after must be a list of target names", kloc)
                for p in preds:
                    after.append((p, name, self.value_loc(p, "targets", name)))
            else:
                ref = spec
            if name in deadlines:
                if deadline is not None:
                    raise self.err(f"target {name} has two deadlines",
                                   self.key_loc(name, "mission"))
                deadline = deadlines[name]
            if deadline is not None and (not isinstance(deadline, int) or isinstance(deadline, bool)
                                         or deadline < 1):
                raise self.err(f"target {name}: a deadline is a positive number of steps, "
                               f"got {deadline!r}", kloc)
            if deadline is not None and deadline > MAX_STEPS:
                raise self.err(f"target {name}: the deadline {deadline} is too large (at most "
                               f"{MAX_STEPS:,} steps)", kloc)
            rloc = self.value_loc(ref, "targets", name) if isinstance(ref, str) else kloc
            cell = self.resolve_cell(ref, f"target {name}", rloc)
            if cell in self.grid.obstacles:
                raise self.err(f"target {name} is on an obstacle (cell {cell})", self.at(cell))
            if cell in by_cell:
                raise self.err(f"targets {by_cell[cell]} and {name} are both at cell {cell}",
                               self.at(cell))
            by_cell[cell] = name
            targets.append(Target(name, cell, deadline))
        names = {t.name for t in targets}
        for d in deadlines:
            if d not in names:
                raise self.err(f'deadline for unknown target "{d}", the targets are: '
                               f'{", ".join(sorted(names))}', self.key_loc(d, "mission"))
        return tuple(targets), after

    def check_markers_used(self) -> None:
        for m, _cell in self.markers.items():
            if m not in self.used_markers:
                raise self.err(f'map marker "{m}" is not used by any robot or target',
                               self.marker_loc[m])

    # order and chains ----------------------------------------------------
    def parse_order(self, value: Any, after: list[tuple[str, str, Loc]],
                    names: set[str]) -> tuple[tuple[str, str], ...]:
        pairs: list[tuple[str, str, Loc]] = list(after)
        oloc = self.key_loc("order", "mission")
        if not isinstance(value, list):
            raise self.err("order must be a list of pairs [before, after]", oloc)
        for item in value:
            if (not isinstance(item, list) or len(item) != 2
                    or not all(isinstance(x, str) for x in item)):
                raise self.err(f"order: expected a pair [before, after] of target names, "
                               f"got {item!r}", oloc)
            pairs.append((item[0], item[1], oloc))
        out = []
        for a, b, loc in pairs:
            for x in (a, b):
                if x not in names:
                    raise self.err(f'unknown target "{x}" in the order, the targets are: '
                                   f'{", ".join(sorted(names))}', self._name_loc(x, loc))
            if a == b:
                raise self.err(f"target {a} cannot come after itself", self._name_loc(a, loc))
            out.append((a, b))
        self.order_locs = {(a, b): loc for a, b, loc in pairs}
        return tuple(dict.fromkeys(out))

    def _name_loc(self, name: str, near: Loc) -> Loc:
        """The quoted ``name`` on line ``near.line`` if it is there, else ``near``."""
        if 0 < near.line <= len(self.lines):
            ln = self.lines[near.line - 1]
            m = re.search(r'(["\'])' + re.escape(name) + r"\1", ln)
            if m:
                return self.loc(near.line, m.start() + 1)
        mission = self._section_range("mission")
        for i in range(*mission):
            m = re.search(r'(["\'])' + re.escape(name) + r"\1", self.lines[i])
            if m:
                return self.loc(i + 1, m.start() + 1)
        return near

    def parse_chains(self, value: Any, names: set[str]) -> tuple[tuple[str, ...], ...]:
        cloc = self.key_loc("chains", "mission")
        if not isinstance(value, list):
            raise self.err("chains must be a list of lists of target names", cloc)
        chains: list[tuple[str, ...]] = []
        seen: dict[str, int] = {}
        for item in value:
            if (not isinstance(item, list) or len(item) < 2
                    or not all(isinstance(x, str) for x in item)):
                raise self.err(f"chains: expected a list of at least two target names, "
                               f"got {item!r}", cloc)
            for x in item:
                if x not in names:
                    raise self.err(f'unknown target "{x}" in a chain, the targets are: '
                                   f'{", ".join(sorted(names))}', self._name_loc(x, cloc))
            if len(set(item)) != len(item):
                raise self.err(f"chain {item} lists a target twice", cloc)
            for x in item:
                if x in seen:
                    raise self.err(f"target {x} is in two chains; merge them into one",
                                   self._name_loc(x, cloc))
                seen[x] = len(chains)
            chains.append(tuple(item))
        for ch in chains:
            for a, b in zip(ch, ch[1:]):
                self.order_locs.setdefault((a, b), cloc)
        return tuple(chains)

    def check_acyclic(self, order: tuple[tuple[str, str], ...],
                      chains: tuple[tuple[str, ...], ...]) -> None:
        if not order and not chains:
            return
        import networkx as nx   # (imported when there is an order to check: it costs 0.2 s)

        g = nx.DiGraph()
        g.add_edges_from(order)
        for ch in chains:
            g.add_edges_from(zip(ch, ch[1:]))
        try:
            cycle = nx.find_cycle(g)
        except nx.NetworkXNoCycle:
            return
        names = [a for a, _b in cycle] + [cycle[0][0]]
        first = cycle[0]
        loc = self.order_locs.get((first[0], first[1]))
        loc = self._name_loc(first[0], loc) if loc else None
        raise self.err(f"cyclic order: {' -> '.join(names)} (read a -> b as: a before b)", loc)

    # feasibility ---------------------------------------------------------
    def check_starts(self, robots: tuple[Robot, ...]) -> None:
        """Distinct start cells must exist for all robots at once (a matching)."""
        if all(len(r.initial) == 1 for r in robots) \
                and len({r.initial[0] for r in robots}) == len(robots):
            return              # one start cell each, all distinct: the matching is plain
        import networkx as nx

        g = nx.Graph()
        left = [("r", r.name) for r in robots]
        g.add_nodes_from(left)
        for r in robots:
            for c in r.initial:
                g.add_edge(("r", r.name), ("c", c))
        match = nx.bipartite.maximum_matching(g, top_nodes=left)
        lost = [r for r in robots if ("r", r.name) not in match]
        if lost:
            r = lost[0]
            others = [o.name for o in robots if o is not r and set(o.initial) & set(r.initial)]
            raise self.err(
                f"robot {r.name} cannot start in a cell of its own: its start cells "
                f"{list(r.initial)} are all taken by {', '.join(others)}",
                self.key_loc(r.name, "robots"))

    def check_reachable(self, robots: tuple[Robot, ...], targets: tuple[Target, ...],
                        chains: tuple[tuple[str, ...], ...] = ()) -> None:
        """Every target can be done by some robot: one that reaches it from each of its
        start cells (a same-robot chain: one robot that reaches every member)."""
        g = self.grid
        reach = {r.name: _reach(g, r.initial) for r in robots}
        cell = {t.name: t.cell for t in targets}
        groups = [tuple(ch) for ch in chains]
        chained = {x for ch in chains for x in ch}
        groups += [(t.name,) for t in targets if t.name not in chained]
        for grp in groups:
            if any(all(cell[x] in reach[r.name] for x in grp) for r in robots):
                continue
            bad = next((x for x in grp if not any(cell[x] in reach[r.name] for r in robots)),
                       grp[-1])
            if len(grp) == 1 or bad != grp[-1] or not any(cell[bad] in reach[r.name]
                                                            for r in robots):
                raise self.err(f"target {bad} (cell {cell[bad]}) cannot be reached by any robot "
                               f"from all of its start cells", self.at(cell[bad]))
            raise self.err(f"no robot can reach every target of the chain {' -> '.join(grp)} "
                           f"from all of its start cells", self.at(cell[bad]))


@lru_cache(maxsize=1024)
def _reach(g: Grid, starts: tuple[int, ...]) -> frozenset[int]:
    """Cells reachable from every one of ``starts`` (cached: contracts ask per clause)."""
    out: set[int] | None = None
    for s in starts:
        d = g.shortest_path_lengths(s)
        here = {c for c in range(g.ncells) if d[c] != UNREACHABLE}
        out = here if out is None else out & here
    return frozenset(out or ())


def _toml_error_position(msg: str) -> tuple[int, int]:
    m = re.search(r"at line (\d+), column (\d+)", msg)
    if m:
        return int(m.group(1)), int(m.group(2))
    return 1, 1
