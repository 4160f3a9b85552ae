"""C_E, the environment contract of a scenario, written in size linear in cells x robots.

C_E (Spellini et al., CODES+ISSS 2019, section 4.3; the choices are in
:mod:`mcsynth.robots.contracts`) moves the robots, keeps the occupancy grid
``free_p`` and the sensors, resolves two robots claiming one cell (the
robot listed first moves) and guarantees that no two robots share a cell.
Written as the paper writes it -- one clause per cell, robot pair and
command, comparing variables with constants -- it grows with cells x
robots^2: on a 30x30 floor with 12 robots it was 56 MB of text, over half
of it the sensor clauses, each spelling out which earlier robot may be
entering the cell looked at.

Here every relation that holds between two robots is one clause per robot
pair, direction and command, comparing two variables (the logic and every
engine take ``position_q' = position_r' + 1``: the explicit engine and the
evaluator evaluate it, the SAT and BDD engines bit-blast it, slugs reads
it; gr1c, which compares variables with constants only, gets a note
instead, :func:`mcsynth.robots.system.gr1c_text`).  Only ``free_p`` keeps
a clause per cell, and which cells open towards which direction is a set
of cells written once per robot (runs of cell numbers, :func:`in_cells`).

The contract means what the per-cell one meant: on every state where the
robots stand on free cells and ``free_p`` agrees with the positions -- the
initial states, and every state a step that keeps the guarantees leads to
-- both allow the same next states (``tests/test_compact_contracts.py``
proves it with BDDs on small maps, and compares realizability).  States
where a robot stands inside an obstacle are never reached; there the two
may differ.

Helpers shared with C_S (:mod:`mcsynth.robots.holistic`): the cell sets,
occupancy, sensor definitions and the static movement.
"""

from __future__ import annotations

from typing import Iterable, Sequence

from mcsynth.logic.ast import FALSE, TRUE, Const, Formula, Name, Op, conj, disj, neg
from mcsynth.logic.domains import BOOL, Domain
from mcsynth.logic.spec import Contract
from mcsynth.logic.typecheck import Kind
from mcsynth.robots.contracts import (
    COMMAND_DOMAIN, _Builder, _eq, _gc_paused, _iff, _imp, _initial_positions, _n, _ne,
    contract_name, var,
)
from mcsynth.robots.grid import COMMANDS, DIRECTIONS, Grid
from mcsynth.robots.scenario import Scenario

__all__ = ["environment_contract", "in_cells", "offset_eq", "delta", "open_cells",
           "declare_free", "occupancy_clauses", "sensor_definitions", "distinct_positions",
           "static_movement"]


def delta(g: Grid, command: str) -> int:
    """How much a move in ``command`` adds to a cell number (row-major cells)."""
    return {"stay": 0, "up": -g.cols, "down": g.cols, "left": -1, "right": 1}[command]


def offset_eq(a: str, b: str, k: int, primed: bool) -> Formula:
    """``a = b + k`` with non-negative constants only (``a + 1 = b`` for k = -1): slugs reads it."""
    return _plus(_n(a, primed), _n(b, primed), k)


def _plus(a: Name, b: Name, k: int) -> Formula:
    """``a = b + k``, written with non-negative constants."""
    if k > 0:
        return Op("=", (a, Op("+", (b, Const(k)))))
    if k < 0:
        return Op("=", (Op("+", (a, Const(-k))), b))
    return Op("=", (a, b))


def _runs(cells: Sequence[int]) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for c in cells:
        if out and out[-1][1] == c - 1:
            out[-1] = (out[-1][0], c)
        else:
            out.append((c, c))
    return out


def _merge(must: set[int], dont_care: set[int]) -> list[tuple[int, int]]:
    """Runs covering ``must`` that may stretch over ``dont_care`` cells (not into others)."""
    runs = _runs(sorted(must | dont_care))
    return [(a, b) for a, b in _shrink(runs, must)]


def _shrink(runs: list[tuple[int, int]], must: set[int]) -> Iterable[tuple[int, int]]:
    for a, b in runs:
        inner = [c for c in range(a, b + 1) if c in must]
        if inner:
            yield inner[0], inner[-1]


def in_cells(name: str, inside: set[int], outside: set[int], hi: int,
             primed: bool = False) -> Formula:
    """``name`` is in ``inside``, not in ``outside``; any other value may go either way.

    Written as runs of consecutive values (``x >= a & x <= b``, or their
    complement, whichever is shorter), a run stretching over the values
    that may go either way (obstacle cells, which no robot stands on).
    """
    if not outside:
        return TRUE
    if not inside:
        return FALSE
    x = _n(name, primed)
    dc = set(range(hi + 1)) - inside - outside
    keep, drop = _merge(inside, dc), _merge(outside, dc)

    def run(a: int, b: int) -> Formula:
        if a == b:
            return Op("=", (x, Const(a)))
        if a == 0:
            return Op("<=", (x, Const(b)))
        if b == hi:
            return Op(">=", (x, Const(a)))
        return conj([Op(">=", (x, Const(a))), Op("<=", (x, Const(b)))])

    if len(keep) <= len(drop):
        return disj([run(a, b) for a, b in keep])
    return conj([neg(run(a, b)) if a != b else _ne(name, a, primed) for a, b in drop])


def open_cells(g: Grid, d: str) -> set[int]:
    """The free cells from which direction ``d`` leads into a free cell (and is open)."""
    return {n for n in g.free_cells if g.is_open(n, d)}


def declare_free(b: _Builder, s: Scenario, owner: str) -> None:
    for p in range(s.grid.ncells):
        b.add_var(f"free_{p}", BOOL, owner)


def occupancy_clauses(b: _Builder, s: Scenario, side: str, *, initial: bool) -> None:
    """``free_p`` from the obstacles and the positions (4.1): one clause per cell."""
    g = s.grid
    add = b.assume if side == "assume" else b.guarantee
    robots = s.robot_names
    for primed in ((False, True) if initial else (True,)):
        kind: Kind = "safety" if primed else "init"
        tag = "" if primed else "init_"
        for p in range(g.ncells):
            b.where = s.loc(f"cell:{p}")
            fp = _n(f"free_{p}", primed)
            if p in g.obstacles:
                add(kind, neg(fp), f"{tag}obstacle_{p}")
            else:
                add(kind, _iff(fp, conj([_ne(var("position", r), p, primed) for r in robots])),
                    f"{tag}free_{p}")


def _claim_guard(g: Grid, r_pos: str, d: str, c: str, primed: bool) -> Formula | None:
    """Where ``position_q = position_r + delta(d) - delta(c)`` with command c enters r's
    d-neighbour: None if nowhere, else the cells of r for which it does."""
    k = delta(g, d) - delta(g, c)
    good = open_cells(g, d)
    inside: set[int] = set()
    outside: set[int] = set()
    for n in good:
        m, p = n + delta(g, d), n + k
        if not g.is_free(p):
            continue      # no robot stands there
        (inside if g.move(p, c) == m and p != m else outside).add(n)
    if not inside:
        return None
    return in_cells(r_pos, inside, outside, g.ncells - 1, primed)


def sensor_definitions(b: _Builder, s: Scenario, side: str, *, primed: bool,
                       claims: bool = False) -> None:
    """``sensor_d_r <-> <r's d-neighbour is open> & <no robot stands on it>`` (4.1).

    One definition per robot and direction: the neighbour is open for the
    cells of :func:`open_cells` and occupied when ``position_q =
    position_r + delta(d)`` for another robot q.  With ``claims`` (C_E's
    next-state sensors) a cell a robot q listed before r is commanded into
    reads occupied too: ``command_q = c & position_q = position_r +
    delta(d) - delta(c)``, on the cells of r where that move really enters
    the neighbour (not across the map's edge, not against a lane).
    """
    g = s.grid
    add = b.assume if side == "assume" else b.guarantee
    kind: Kind = "safety" if primed else "init"
    tag = "" if primed else "init_"
    names = s.robot_names
    hi = g.ncells - 1
    free = set(g.free_cells)
    for i, r in enumerate(names):
        pos = var("position", r)
        b.where = s.loc(f"robot:{r}")
        for d in DIRECTIONS:
            good = open_cells(g, d)
            parts = [in_cells(pos, good, free - good, hi, primed)]
            parts += [neg(offset_eq(var("position", q), pos, delta(g, d), primed))
                      for q in names if q != r]
            if claims and i:
                for c in DIRECTIONS:
                    guard = _claim_guard(g, pos, d, c, primed)
                    if guard is None:
                        continue
                    k = delta(g, d) - delta(g, c)
                    # some robot listed before r is commanded into the cell
                    enters = disj([conj([_eq(var("command", q), c, primed),
                                         offset_eq(var("position", q), pos, k, primed)])
                                   for q in names[:i]])
                    parts.append(neg(conj([guard, enters])))
            add(kind, _iff(_n(var(f"sensor_{d}", r), primed), conj(parts)),
                f"{tag}sensor_{d}_{r}")


def distinct_positions(b: _Builder, s: Scenario, side: str, kind: Kind) -> None:
    """No two robots in one cell: ``position_r != position_q``, one clause per pair.

    Initially only for pairs that share a start cell (the others start apart anyway).
    """
    add = b.assume if side == "assume" else b.guarantee
    primed = kind == "safety"
    robots = s.robots
    for i, ri in enumerate(robots):
        for rj in robots[i + 1:]:
            if kind == "init" and not set(ri.initial) & set(rj.initial):
                continue
            b.where = s.loc(f"robot:{rj.name}")
            a, c = var("position", ri.name), var("position", rj.name)
            add(kind, neg(offset_eq(a, c, 0, primed)),
                f"{'no_collision' if primed else 'init_apart'}_{ri.name}_{rj.name}")


def static_movement(b: _Builder, s: Scenario, r: str, side: str) -> None:
    """The map's movement (4.1): a command towards an open cell moves there, else the robot stays."""
    g = s.grid
    pos, cmd = var("position", r), var("command", r)
    add = b.assume if side == "assume" else b.guarantee
    free = set(g.free_cells)
    b.where = s.loc(f"robot:{r}")
    for c in COMMANDS:
        if c == "stay":
            add("safety", _imp(_eq(cmd, c), Op("=", (_n(pos, True), _n(pos)))), f"move_{r}_{c}")
            continue
        good = open_cells(g, c)
        ok = in_cells(pos, good, free - good, g.ncells - 1)
        add("safety", _imp(conj([_eq(cmd, c), ok]), _moved(pos, delta(g, c))), f"move_{r}_{c}")
        if ok != TRUE:
            add("safety", _imp(conj([_eq(cmd, c), neg(ok)]), Op("=", (_n(pos, True), _n(pos)))),
                f"blocked_{r}_{c}")


def _moved(pos: str, k: int) -> Formula:
    """``pos' = pos + k``."""
    return _plus(_n(pos, True), _n(pos), k)


# ---------------------------------------------------------------- C_E

@_gc_paused
def environment_contract(scenario: Scenario, *, name: str | None = None) -> Contract:
    """C_E (section 4.3): the world computes positions, occupancy and sensors.

    Inputs: every robot's ``command``; outputs: every ``position``, the
    sensors and ``free_p``.  It guarantees the start cells, the occupancy
    grid, the sensors, the movement (a move into a cell that is occupied,
    or claimed in the same step by a robot listed earlier, is refused: the
    robot stays) and that no two robots ever share a cell.  Clauses: one
    per cell for ``free_p``, per robot and direction or command for the
    sensors and the movement, per robot pair for "apart".
    """
    s = scenario
    g = s.grid
    b = _Builder()
    for r in s.robot_names:
        b.add_var(var("command", r), COMMAND_DOMAIN, "env")
    for r in s.robot_names:
        for d in DIRECTIONS:
            b.add_var(var(f"sensor_{d}", r), BOOL, "sys")
        b.add_var(var("position", r), Domain.int_range(0, g.ncells - 1), "sys")
    declare_free(b, s, "sys")
    _initial_positions(b, s, "guarantee")
    distinct_positions(b, s, "guarantee", "init")
    occupancy_clauses(b, s, "guarantee", initial=True)
    sensor_definitions(b, s, "guarantee", primed=False)
    sensor_definitions(b, s, "guarantee", primed=True, claims=True)
    names = s.robot_names
    free = set(g.free_cells)
    for i, r in enumerate(names):
        pos, cmd = var("position", r), var("command", r)
        b.where = s.loc(f"robot:{r}")
        stay = Op("=", (_n(pos, True), _n(pos)))
        b.guarantee("safety", _imp(_eq(cmd, "stay"), stay), f"move_{r}_stay")
        for c in DIRECTIONS:
            good = open_cells(g, c)
            k = delta(g, c)
            # the cell is free now, and no robot listed earlier ends up there
            ok = conj([in_cells(pos, good, free - good, g.ncells - 1)]
                      + [neg(offset_eq(var("position", q), pos, k, False))
                         for q in names if q != r]
                      + [neg(_ahead(var("position", q), pos, k)) for q in names[:i]])
            b.guarantee("safety", _imp(conj([_eq(cmd, c), ok]), _moved(pos, k)),
                        f"move_{r}_{c}")
            b.guarantee("safety", _imp(conj([_eq(cmd, c), neg(ok)]), stay), f"refuse_{r}_{c}")
    distinct_positions(b, s, "guarantee", "safety")
    return b.build(name or contract_name("E"))


def _ahead(q_pos: str, pos: str, k: int) -> Formula:
    """``q_pos' = pos + k``: robot q's next cell is the one r moves into."""
    return _plus(_n(q_pos, True), _n(pos), k)
