"""The per-cell C_E and C_S that :mod:`mcsynth.robots.environment` and
:mod:`mcsynth.robots.holistic` replaced, kept as the reference their tests
compare against (one clause per cell, robot pair and command, constants only)."""

# flake8: noqa
from __future__ import annotations

from mcsynth.logic.ast import TRUE, Formula, conj, disj, neg
from mcsynth.logic.domains import BOOL, Domain
from mcsynth.logic.spec import Contract
from mcsynth.logic.typecheck import Kind
from mcsynth.robots.contracts import (
    COMMAND_DOMAIN, _Builder, _declare_mission_outputs, _declare_robot_inputs, _eq, _iff, _imp,
    _initial_positions, _mission_guarantees, _movement_clauses, _n, _ne, _robot_guarantees,
    _same, _steps_bound, _timer_assumptions, contract_name, horizon, var,
)
from mcsynth.robots.grid import COMMANDS, DIRECTIONS
from mcsynth.robots.scenario import Scenario

__all__ = ["old_environment_contract", "old_system_contract"]


# ---------------------------------------------------------------- occupancy

def _declare_free(b: _Builder, s: Scenario, owner: str) -> None:
    for p in range(s.grid.ncells):
        b.add_var(f"free_{p}", BOOL, owner)


def _occupancy_clauses(b: _Builder, s: Scenario, side: str, *, initial: bool,
                       claims: bool = False) -> None:
    """``free_p`` from the obstacles and the positions; sensors from ``free`` (4.1).

    With ``claims`` (C_E) the robots read their sensors in the order they are
    listed, and a free cell that a robot listed earlier is commanded into in
    the same step reads occupied: ``sensor_d_r' <-> free_m' & !entering_q(m)'``
    for every q before r, so robots that obey their sensors never claim one
    cell together (the flow's simulator and the ROS environment node do the
    same).
    """
    g = s.grid
    # open_[i, m]: m is free and no robot before robots[i] enters it; one node per (i, m),
    # each built on the previous robot's
    open_: dict[tuple[int, int], Formula] = {}

    def unclaimed(i: int, m: int) -> Formula:
        if (i, m) not in open_:
            if i == 0:
                open_[i, m] = _n(f"free_{m}", True)
            else:
                q = robots[i - 1]
                entering = disj([conj([_eq(var("position", q), n, True),
                                       _eq(var("command", q), c, True)])
                                 for _, n in around[m] if n in around
                                 for c in DIRECTIONS if g.move(n, c) == m])
                open_[i, m] = conj([unclaimed(i - 1, m), neg(entering)])
        return open_[i, m]
    add = b.assume if side == "assume" else b.guarantee
    robots = s.robot_names
    around = {n: [(d, g.neighbor(n, d)) for d in DIRECTIONS] for n in g.free_cells}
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
        for r in robots:
            pos = var("position", r)
            for n in g.free_cells:
                b.where = s.loc(f"cell:{n}")
                parts = []
                for d, m in around[n]:
                    sens = _n(var(f"sensor_{d}", r), primed)
                    free: Formula = _n(f"free_{m}", primed) if m is not None else TRUE
                    if claims and primed and m in around:
                        free = unclaimed(robots.index(r), m)
                    # a lane-closed direction reads blocked like a wall
                    shut = m is None or (m in around and not g.is_open(n, d))
                    parts.append(neg(sens) if shut else _iff(sens, free))
                add(kind, _imp(_eq(pos, n, primed), conj(parts)), f"{tag}sensors_{r}_{n}")


def _distinct_positions(b: _Builder, s: Scenario, side: str, kind: Kind) -> None:
    add = b.assume if side == "assume" else b.guarantee
    primed = kind == "safety"
    robots = s.robots
    for i, ri in enumerate(robots):
        for rj in robots[i + 1:]:
            if kind == "init":
                cells = sorted(set(ri.initial) & set(rj.initial))
            else:
                cells = list(s.grid.free_cells)
            for n in cells:
                b.where = s.loc(f"cell:{n}")
                add(kind, neg(conj([_eq(var("position", ri.name), n, primed),
                                    _eq(var("position", rj.name), n, primed)])),
                    f"{'no_collision' if primed else 'init_apart'}_{ri.name}_{rj.name}_{n}")


# ---------------------------------------------------------------- C_E

def old_environment_contract(scenario: Scenario, *, name: str | None = None) -> Contract:
    """C_E (section 4.3): the world computes positions, occupancy and sensors.

    Inputs: every robot's ``command``; outputs: every ``position``, the
    sensors and ``free_p``.  It guarantees the start cells, the occupancy grid, the sensors, the
    movement (a move into a cell that is occupied, or claimed in the same
    step by a robot listed earlier, is refused: the robot stays) and that
    no two robots ever share a cell.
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
    _declare_free(b, s, "sys")
    _initial_positions(b, s, "guarantee")
    _distinct_positions(b, s, "guarantee", "init")
    _occupancy_clauses(b, s, "guarantee", initial=True, claims=True)
    names = s.robot_names
    for i, r in enumerate(names):
        pos, cmd = var("position", r), var("command", r)
        # "cell m can be entered by robot i", and its negation: one node per cell, shared
        # by the up to four moves into m
        entry: dict[int, tuple[Formula, Formula]] = {}
        for n in g.free_cells:
            b.where = s.loc(f"cell:{n}")
            for c in COMMANDS:
                here = conj([_eq(pos, n), _eq(cmd, c)])
                m = g.move(n, c)
                if m == n:
                    b.guarantee("safety", _imp(here, _eq(pos, n, True)), f"move_{r}_{n}_{c}")
                    continue
                if m not in entry:
                    # robots listed earlier move first: the cell is taken iff one of them ends there
                    taken = [_eq(var("position", j), m, True) for j in names[:i]]
                    ok = conj([_n(f"free_{m}")] + [neg(t) for t in taken])
                    entry[m] = (ok, neg(ok))
                ok, blocked = entry[m]
                b.guarantee("safety", _imp(conj([here, ok]), _eq(pos, m, True)),
                            f"move_{r}_{n}_{c}")
                b.guarantee("safety", _imp(conj([here, blocked]), _eq(pos, n, True)),
                            f"refuse_{r}_{n}_{c}")
    _distinct_positions(b, s, "guarantee", "safety")
    return b.build(name or "C_E_old")


# ---------------------------------------------------------------- C_S

def old_system_contract(scenario: Scenario, *, steps_bound: int | None = None,
                    name: str | None = None) -> Contract:
    """C_S (section 4.1): every robot, the occupancy grid, timer and mission in one game.

    Inputs: every robot's sensors and position, ``free_p`` for every cell,
    the ``timer``.  Outputs: every robot's ``command``, ``steps`` and
    ``target`` (the holistic system allocates the targets itself), the
    ``done_t`` flags and chain owners.  Assumptions: distinct start cells,
    occupancy and sensors from the positions (initially and at every step),
    the movement of the paper, time advancing.  Guarantees: no two robots
    in one cell, every robot's guarantees of C_R, and the mission of C_M.
    """
    s = scenario
    g = s.grid
    H = horizon(s)
    bound = _steps_bound(s) if steps_bound is None else steps_bound
    b = _Builder()
    for r in s.robot_names:
        _declare_robot_inputs(b, s, r, with_target=False)
    _declare_free(b, s, "env")
    if H:
        b.add_var("timer", Domain.int_range(0, H), "env")
    for r in s.robot_names:
        b.add_var(var("command", r), COMMAND_DOMAIN, "sys")
        b.add_var(var("steps", r), Domain.int_range(0, bound), "sys")
    _declare_mission_outputs(b, s)
    _initial_positions(b, s, "assume")
    _distinct_positions(b, s, "assume", "init")
    _occupancy_clauses(b, s, "assume", initial=True)
    for r in s.robot_names:
        _movement_clauses(b, s, r, "assume")
    if H:
        _timer_assumptions(b, s, H)
    _distinct_positions(b, s, "guarantee", "safety")
    for r in s.robot_names:
        _robot_guarantees(b, s, r, bound)
    _mission_guarantees(b, s, H)
    for r in s.robot_names:
        b.where = s.loc(f"robot:{r}")
        b.guarantee("justice", _same(var("position", r), var("target", r), s.allowed_targets(r)),
                    f"reach_target_{r}")
    return b.build(name or "C_S_old")
