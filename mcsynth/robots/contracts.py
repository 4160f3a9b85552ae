"""The paper's contracts of a scenario: C_S, C_R (plain and robust), C_E, C_M.

Spellini et al., CODES+ISSS 2019, section 4, made into a generator.  Every
contract is built through :func:`mcsynth.logic.typecheck.build_contract`, so
it is type-checked and classified into GR(1) sections like a parsed file.
C_R and C_M are written as the paper writes them, one clause per cell,
value and command, comparing a variable with a constant (``position_r = n
& command_r = c -> position_r' = m``); gr1c can read such atoms directly.
C_E (:mod:`mcsynth.robots.environment`) and C_S
(:mod:`mcsynth.robots.holistic`) relate every pair of robots, and are
written with one clause per robot pair comparing two variables
(``position_r1' != position_r2'``), so that they grow linearly with cells
x robots; this module re-exports them.

Variables (robot ``r``'s names carry the suffix ``_r``, so contracts of
different robots share nothing and the composition lines them up by name):

==================  =============================  ==========================
``sensor_up_r``     bool (also down, left, right)  is the cell that way free
``position_r``      ``0..ncells-1``                the robot's cell
``target_r``        ``0..ncells-1``                the cell it is sent to
``command_r``       ``{stay, up, down, left, right}``
``steps_r``         ``0..B``                       moves since the last target
``free_p``          bool, one per cell             no obstacle, no robot in p
``timer``           ``0..H``                       global time, saturating
``done_t``          bool, one per target           target t was reached
``by_t``            ``0..R-1``, per chain head     which robot did the head
==================  =============================  ==========================

Choices the paper leaves open, and why:

* **Movement.**  A command into a wall or an obstacle leaves the robot
  where it is, so the movement relation is total and deterministic.
* **Targets.**  ``target_r`` is an input of C_R that only changes when it is
  reached (``target_r = t & position_r != t -> target_r' = t``), and then
  to any cell the mission may send the robot to: every target and the
  robot's own start cells (so an idle robot can park).  One robot machine
  thus serves any sequence of targets, which is how the flow uses it.
  With ``any_cell`` the target may be any free cell and the machine does
  not depend on the mission at all (as in the paper's Table 2).
* **At the target the robot stays** (``position_r = target_r -> command_r =
  stay``, written on the next state): the paper's guarantee, stated as an
  invariant so that no step is lost when a new target arrives.
* **The first command is free.**  The paper's initial guarantee
  ``command_r = stay`` cost every robot a step at the start: a robot at
  distance d from its first target reached it at step d + 1.  Here the
  initial command only obeys the initial sensors and is ``stay`` on the
  target, so a robot at distance d with nothing in the way reaches its
  target at step d, and C_E no longer assumes an initial ``stay``.  (A
  new target still costs the step the robot stands on the old one: the
  target changes the step after it is reached.)
* **steps_r** counts moves (a command other than ``stay`` moves the robot,
  since it only commands towards free cells) and restarts at 0 the step
  after a target is reached, so at arrival it is the leg's travel time.  It
  saturates at ``B`` = :meth:`Scenario.steps_bound` (the longest shortest
  path between two cells a robot is sent between): an optimal robot never
  reaches it, and the counter keeps the state space at ``B+1`` times the
  counter-free one instead of unbounded.
* **timer** exists when there is a deadline or ``max_steps``; it counts
  from 0 and saturates at ``H`` = the largest of them.  Deadlines are
  safety (``timer' >= d -> done_t'``) instead of the paper's goal
  ``[]<>(position = target & timer <= T)``, which no run with a saturating
  timer can satisfy infinitely often.
* **C_S keeps occupancy on the environment's side.**  The paper repeats
  C_S's initial assumptions as safety guarantees; occupancy and sensors
  are functions of the positions, which the environment moves, so they
  are safety *assumptions* here, and only "no two robots in one cell",
  which the commands decide, is a guarantee.
* **done_t** becomes true when a robot whose current target is t stands on
  t and every predecessor of t was done before; a chain member after the
  head only counts when the robot is ``by_head``.
* **C_E resolves conflicts.**  Robots command on the sensors they saw, so
  two may claim the same free cell in one step; C_E lets the robot with
  the lowest index move and keeps the others in place, so it can guarantee
  both the movement and "no two robots in one cell".  (GR(1) cannot let
  C_E assume the robots' sensor discipline: in C_E the robots move first
  and would have to react to sensors not yet produced.)
* **Robust C_R** (beyond the paper): a sensor may also be False towards a
  free cell (another robot is there), with a justice assumption per
  direction that a statically free neighbour is eventually reported free
  again; the robot then waits or detours instead of colliding.
* **Robust C_R on one-way lanes** (a scenario with ``traffic = "lanes"``,
  :mod:`mcsynth.robots.lanes`).  Robust robots that only wait deadlock when
  they meet head-on or when one rests on another's path: each one's
  free-again assumption is the other's to keep, and neither does.  On
  lanes the map's moves are one-way (``is_open`` / ``move`` of the
  :class:`~mcsynth.robots.lanes.LaneGrid`, so C_R, C_E, C_S and the
  simulator read a lane-closed direction like a wall), which makes head-on
  meetings impossible.  The robust C_R there also reads ``make_way_r``:
  the scheduler (C_M, :func:`_make_way_clauses`) raises it when the robot
  stands on its target and another robot stands on a cell whose lane leads
  into it; the robot, which otherwise stays on its target, then moves to a
  free neighbour if it has one (``give_way_r``).  So a robot that waits
  for a release or is done never blocks a lane for good, and the
  free-again assumption of the robot behind it is kept.  C_R assumes
  ``make_way_r`` only on its target; the step counter, when kept, restarts
  when the robot leaves its target that way.
* **Robust C_R off lanes: priority make-way** (the default,
  :mod:`mcsynth.robots.traffic`).  The robust C_R reads ``make_way_r``
  anywhere: the scheduler raises it when a robot listed earlier (or any
  robot, if r rests on its target) waits beside r; r then moves to a free
  neighbour (``give_way_r``).  Its goal becomes ``[]<>(position = target |
  make_way_r)``, i.e. it reaches its target once the requests stop for
  good; the module explains why the requests stop and the robots do not
  deadlock, and the validation checks it.
"""

from __future__ import annotations

import gc
from dataclasses import dataclass, field
from functools import lru_cache, wraps
from itertools import product
from typing import Any, Callable, Iterable, Mapping, TypeVar, cast

import numpy as np

from mcsynth import limits
from mcsynth.errors import Loc
from mcsynth.logic.ast import TRUE, Const, Formula, Name, Op, conj, disj, neg, prime
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import Contract
from mcsynth.logic.typecheck import Kind, RawClause, build_contract
from mcsynth.robots.grid import COMMANDS, DIRECTIONS, Grid
from mcsynth.robots import traffic
from mcsynth.robots.lanes import LaneGrid
from mcsynth.robots.scenario import Scenario

__all__ = [
    "COMMAND_DOMAIN", "TravelTimes", "robot_contract", "environment_contract",
    "mission_contract", "system_contract", "all_contracts", "contract_name",
    "var", "horizon", "normalize_travel_times", "shared_robot_contract", "shared_robot_name",
    "SHARED_ROBOT",
]

COMMAND_DOMAIN = Domain.enum(COMMANDS)

# (robot, from cell, to cell) -> steps, robot -> {(from, to): steps}, or (robot, I, D, T) rows
TravelTimes = (Mapping[tuple[str, int, int], int] | Mapping[str, Mapping[tuple[int, int], int]]
               | Iterable[tuple[str, int, int, int]])


def var(base: str, owner: str) -> str:
    """The variable name of ``base`` for robot (or target) ``owner``: ``position_r1``."""
    return f"{base}_{owner}"


def contract_name(kind: str, robot: str | None = None) -> str:
    """``C_S``, ``C_R_r1``, ``C_E``, ``C_M``."""
    return f"C_{kind}_{robot}" if robot else f"C_{kind}"


def horizon(scenario: Scenario) -> int:
    """The timer's saturation value: the latest deadline or ``max_steps`` (0: no timer)."""
    vals = [t.deadline for t in scenario.targets if t.deadline is not None]
    if scenario.max_steps is not None:
        vals.append(scenario.max_steps)
    return max(vals, default=0)


# ---------------------------------------------------------------- speed
#
# A large map means ~10^5 clauses and ~10^6 nodes.  Three things keep that
# cheap: atoms are shared (cached below: the same ``position_r = n`` node in
# every clause that mentions it, so build_contract's memo checks it once),
# per-cell pieces are built once per cell rather than once per clause, and
# the cyclic garbage collector is paused while a contract is generated --
# formula trees are acyclic, so it would only rescan the growing heap of
# live nodes again and again (over half the time on a 20x20 map).

_F = TypeVar("_F", bound=Callable[..., Any])


def _gc_paused(fn: _F) -> _F:
    """Run ``fn`` with the cyclic GC off (restored after, also on errors)."""
    @wraps(fn)
    def inner(*args: Any, **kwargs: Any) -> Any:
        was = gc.isenabled()
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            if was:
                gc.enable()
    return cast(_F, inner)


# typed: True and 1 must not share a cache entry (Const(True) != Const(1))
_atom_cache = lru_cache(maxsize=1 << 17, typed=True)


def _bfs_rows(g: Grid, sources: Iterable[int]) -> np.ndarray:
    """BFS distances from each source, ``(len(sources), ncells)``, -1 where unreachable.

    Row ``i`` equals ``g.shortest_path_lengths(sources[i])``; all sources
    advance together, one array shift per direction and step.
    """
    src = np.asarray(list(sources), dtype=np.int64)
    if isinstance(g, LaneGrid):
        # one-way lanes: directed distances (the shifts below assume symmetric moves)
        return np.stack([g.shortest_path_lengths(int(c)) for c in src]) if len(src) \
            else np.zeros((0, g.ncells), dtype=np.int64)
    rows, cols = g.rows, g.cols
    free = np.ones(g.ncells, dtype=bool)
    free[list(g.obstacles)] = False
    free2 = free.reshape(rows, cols)
    dist = np.full((len(src), rows, cols), -1, dtype=np.int64)
    front = np.zeros((len(src), rows, cols), dtype=bool)
    ok = np.nonzero(free[src])[0] if len(src) else src
    front[ok, src[ok] // cols, src[ok] % cols] = True
    dist[front] = 0
    seen = front.copy()
    k = 0
    while front.any():
        k += 1
        nxt = np.zeros_like(front)
        nxt[:, 1:, :] |= front[:, :-1, :]
        nxt[:, :-1, :] |= front[:, 1:, :]
        nxt[:, :, 1:] |= front[:, :, :-1]
        nxt[:, :, :-1] |= front[:, :, 1:]
        nxt &= free2
        nxt &= ~seen
        dist[nxt] = k
        seen |= nxt
        front = nxt
    return dist.reshape(len(src), g.ncells)


@lru_cache(maxsize=8)
def _steps_bound(s: Scenario) -> int:
    """:meth:`Scenario.steps_bound`, from one batched BFS, once per scenario."""
    best = 1
    for r in s.robots:
        ends = list(s.allowed_targets(r.name))
        d = _bfs_rows(s.grid, ends)
        best = max(best, int(d[:, ends].max()))
    return best


@lru_cache(maxsize=8)
def _distance_max(s: Scenario) -> int:
    """The largest entry of ``grid.distance_matrix()``."""
    return int(_bfs_rows(s.grid, range(s.grid.ncells)).max())


# ---------------------------------------------------------------- formula helpers

@_atom_cache
def _n(name: str, primed: bool = False) -> Name:
    return Name(name, primed)


@_atom_cache
def _eq(name: str, value: int | str | bool, primed: bool = False) -> Formula:
    return Op("=", (_n(name, primed), Const(value)))


@_atom_cache
def _ne(name: str, value: int | str, primed: bool = False) -> Formula:
    return Op("!=", (_n(name, primed), Const(value)))


def _imp(a: Formula, b: Formula) -> Formula:
    return Op("->", (a, b))


def _iff(a: Formula, b: Formula) -> Formula:
    return Op("<->", (a, b))


@_atom_cache
def _lit(name: str, value: bool, primed: bool = False) -> Formula:
    n = _n(name, primed)
    return n if value else neg(n)


def _in(name: str, values: Iterable[int], primed: bool = False) -> Formula:
    return disj([_eq(name, v, primed) for v in values])


def _same(a: str, b: str, values: Iterable[int], primed: bool = False) -> Formula:
    """``a = b`` over the given possible values, with constant atoms only."""
    return disj([conj([_eq(a, v, primed), _eq(b, v, primed)]) for v in values])


@dataclass
class _Builder:
    """Collects variables and raw clauses; labels are made unique."""

    variables: list[Variable] = field(default_factory=list)
    clauses: list[RawClause] = field(default_factory=list)
    labels: set[str] = field(default_factory=set)
    # the scenario location given to the clauses added next (see Scenario.locs)
    where: Loc | None = None

    def add_var(self, name: str, domain: Domain, owner: str) -> None:
        self.variables.append(Variable(name, domain, "env" if owner == "env" else "sys"))

    def _label(self, label: str | None) -> str | None:
        if label is None:
            return None
        lab, k = label, 2
        while lab in self.labels:
            lab, k = f"{label}_{k}", k + 1
        self.labels.add(lab)
        return lab

    def assume(self, kind: Kind, f: Formula, label: str | None = None) -> None:
        if f != TRUE:
            self.clauses.append(RawClause("assume", kind, f, self.where, self._label(label)))
            if not len(self.clauses) & 255:
                limits.check("contract generation")

    def guarantee(self, kind: Kind, f: Formula, label: str | None = None) -> None:
        if f != TRUE:
            self.clauses.append(RawClause("guarantee", kind, f, self.where, self._label(label)))
            if not len(self.clauses) & 255:
                limits.check("contract generation")

    def build(self, name: str) -> Contract:
        limits.check("contract generation")
        return build_contract(name, self.variables, self.clauses)


def _primed_or_not(f: Formula, primed: bool) -> Formula:
    return prime(f) if primed else f


# ---------------------------------------------------------------- shared pieces

def _declare_robot_inputs(b: _Builder, s: Scenario, r: str, *, with_target: bool) -> None:
    n = s.grid.ncells
    for d in DIRECTIONS:
        b.add_var(var(f"sensor_{d}", r), BOOL, "env")
    b.add_var(var("position", r), Domain.int_range(0, n - 1), "env")
    if with_target:
        b.add_var(var("target", r), Domain.int_range(0, n - 1), "env")


def _static_sensor_clauses(b: _Builder, s: Scenario, r: str, *, robust: bool,
                           init_cells: Iterable[int]) -> None:
    """Sensors from the map alone: C_R's free-movement assumption (4.2).

    Plain C_R: one clause per cell, ``position' = n -> <its sensors>``, so a
    broken assumption names the cell.  Robust C_R: one clause listing every
    allowed (``position'``, sensors') point -- a sensor towards a statically
    free cell may read either way -- which the game builder and the
    verifier match with one lookup per row instead of evaluating hundreds of
    per-cell clauses (20x20 lanes map: the shared robot synthesis 15 -> 10 s,
    each robot's verification 2.4 -> 1.7 s); the initial clauses stay per cell.
    """
    g = s.grid
    pos = var("position", r)
    init_set = set(init_cells)
    if robust:
        terms: list[Formula] = []
        for n in g.free_cells:
            choices = []
            for d in DIRECTIONS:
                sv = var(f"sensor_{d}", r)
                choices.append((_lit(sv, True, True), _lit(sv, False, True)) if g.is_open(n, d)
                               else (_lit(sv, False, True),))
            terms.extend(conj([_eq(pos, n, True), *lits]) for lits in product(*choices))
        b.where = s.loc(f"robot:{r}")
        b.assume("safety", disj(terms), f"sensors_{r}")
    for n in g.free_cells:
        b.where = s.loc(f"cell:{n}")
        lits = []
        for d in DIRECTIONS:
            open_ = g.is_open(n, d)
            if robust and open_:
                continue  # another robot may be there: the sensor is unconstrained
            lits.append(_lit(var(f"sensor_{d}", r), open_))
        if not lits:
            continue
        body = conj(lits)
        if n in init_set:
            b.assume("init", _imp(_eq(pos, n), body), f"sensors_init_{r}_{n}")
        if not robust:
            b.assume("safety", _imp(_eq(pos, n, True), _primed_or_not(body, True)),
                     f"sensors_{r}_{n}")


def _movement_clauses(b: _Builder, s: Scenario, r: str, side: str) -> None:
    """``position = n & command = c -> position' = m`` (blocked: stay)."""
    g = s.grid
    pos, cmd = var("position", r), var("command", r)
    add = b.assume if side == "assume" else b.guarantee
    for n in g.free_cells:
        b.where = s.loc(f"cell:{n}")
        for c in COMMANDS:
            m = g.move(n, c)
            add("safety", _imp(conj([_eq(pos, n), _eq(cmd, c)]), _eq(pos, m, True)),
                f"move_{r}_{n}_{c}")


def _robot_guarantees(b: _Builder, s: Scenario, r: str, bound: int,
                      allowed: tuple[int, ...] | None = None, *, yielding: bool = False) -> None:
    """The robot's part of C_S (4.1) that C_R keeps (4.2).

    With ``yielding`` (the lanes variant) a robot standing on its target
    stays there only while ``make_way_r`` is false; when the scheduler asks it
    to make way, it steps aside if a sensor shows a free cell.
    """
    pos, tgt, cmd, steps = (var(x, r) for x in ("position", "target", "command", "steps"))
    allowed = s.allowed_targets(r) if allowed is None else allowed
    b.where = s.loc(f"robot:{r}")
    b.guarantee("init", _eq(steps, 0), f"init_steps_{r}")
    # the first command is free (the paper's is ``stay``, which made every first leg
    # one step longer than its path): it obeys the sensors and stays on a target
    for d in DIRECTIONS:
        b.guarantee("init", _imp(_eq(cmd, d), _n(var(f"sensor_{d}", r))),
                    f"init_obey_{d}_{r}")
        b.guarantee("safety", _imp(_eq(cmd, d, True), _n(var(f"sensor_{d}", r), True)),
                    f"obey_{d}_{r}")
    if yielding:
        b.guarantee("init", _imp(conj([_same(pos, tgt, allowed), neg(_n(var("make_way", r)))]),
                                 _eq(cmd, "stay")), f"init_stay_at_target_{r}")
    else:
        b.guarantee("init", _imp(_same(pos, tgt, allowed), _eq(cmd, "stay")),
                    f"init_stay_at_target_{r}")
    at = _same(pos, tgt, allowed, True)
    if yielding:
        mw = _n(var("make_way", r), True)
        b.guarantee("safety", _imp(conj([at, neg(mw)]), _eq(cmd, "stay", True)),
                    f"stay_at_target_{r}")
        free = disj([_n(var(f"sensor_{d}", r), True) for d in DIRECTIONS])
        b.guarantee("safety", _imp(conj([mw, free]), _ne(cmd, "stay", True)),
                    f"give_way_{r}")
    else:
        b.guarantee("safety", _imp(at, _eq(cmd, "stay", True)), f"stay_at_target_{r}")
    if bound == 0:
        return  # the counter was dropped: a one-value output needs no clauses
    reached = _same(pos, tgt, allowed)
    b.guarantee("safety", _imp(reached, _eq(steps, 0, True)), f"steps_reset_{r}")
    # a robot making way moves off its target: the reset wins over the count
    moving = conj([_ne(cmd, "stay"), neg(reached)]) if yielding else _ne(cmd, "stay")
    for k in range(bound + 1):
        b.guarantee("safety", _imp(conj([moving, _eq(steps, k)]),
                                   _eq(steps, min(k + 1, bound), True)), f"steps_count_{r}_{k}")
        b.guarantee("safety", _imp(conj([_eq(cmd, "stay"), neg(reached), _eq(steps, k)]),
                                   _eq(steps, k, True)), f"steps_hold_{r}_{k}")


def _target_rules(b: _Builder, s: Scenario, r: str, side: str,
                  allowed: tuple[int, ...] | None = None) -> None:
    """The target ranges over the allowed cells and changes only once reached."""
    pos, tgt = var("position", r), var("target", r)
    allowed = s.allowed_targets(r) if allowed is None else allowed
    add = b.assume if side == "assume" else b.guarantee
    b.where = s.loc(f"robot:{r}")
    add("init", _in(tgt, allowed), f"init_target_{r}")
    add("safety", _in(tgt, allowed, True), f"target_range_{r}")
    for t in allowed:
        add("safety", _imp(conj([_eq(tgt, t), _ne(pos, t)]), _eq(tgt, t, True)),
            f"keep_target_{r}_{t}")


def _goal_label(s: Scenario, r: str, cell: int) -> str:
    for t in s.targets:
        if t.cell == cell:
            return f"reach_{t.name}"
    return f"reach_home_{r}_{cell}"


# ---------------------------------------------------------------- C_R

@_gc_paused
def robot_contract(scenario: Scenario, robot: str, *, robust: bool = False,
                   per_target_goals: bool = False, steps_bound: int | None = None,
                   any_cell: bool = False, yielding: bool | None = None,
                   name: str | None = None) -> Contract:
    """C_R for ``robot`` (section 4.2), or its robust variant.

    Inputs: the four sensors, ``position``, ``target``; outputs ``command``
    and ``steps``.  Assumptions: the robot starts in one of its admissible
    cells, the sensors show the static map (robust: a sensor may also show
    another robot, and a statically free neighbour is infinitely often
    shown free), the position follows the command, the target changes only
    when reached.  Guarantees: ``steps = 0`` initially, commands (the first
    one too) only towards free cells, ``stay`` at the target, the ``steps`` counter,
    and the goal ``[]<> position = target`` -- one goal (``reach_target``)
    or, with ``per_target_goals``, one per cell the robot may be sent to
    (``reach_<target>``: ``[]<>(target != t | position = t)``), which lets an
    unrealizable core name the target that cannot be reached.

    ``steps_bound`` overrides the counter's saturation bound; 0 drops the
    counter (``steps`` becomes the one-value output ``0..0``), which divides
    the state space by ``B+1`` on large maps where travel times are
    measured by simulation anyway.

    ``yielding`` (default: ``robust``) adds the input ``make_way``: on a
    lanes map the lanes variant (asked only on its target), elsewhere
    priority make-way (:mod:`mcsynth.robots.traffic`).

    ``any_cell`` lets the target be any free cell, not only the mission's
    targets and the robot's start cells: the machine then does not depend
    on the mission at all, as in the paper's Table 2, where the robot
    machines have the same size for 2, 4 and 6 targets.  The default
    step bound then covers the whole map (the longest shortest path from a
    start cell or between two free cells).
    """
    s = scenario
    s.robot(robot)
    r = robot
    allowed = tuple(s.grid.free_cells) if any_cell else s.allowed_targets(r)
    if steps_bound is not None:
        bound = steps_bound
    elif any_cell:
        bound = max(1, _distance_max(s))
    else:
        bound = _steps_bound(s)
    if bound < 0:
        raise ValueError(f"steps_bound must be at least 0, got {bound}")
    b = _Builder()
    _declare_robot_inputs(b, s, r, with_target=True)
    lanes = isinstance(s.grid, LaneGrid)
    if yielding is None:
        yielding = robust
    # off lanes the robust robot makes way anywhere, when asked (mcsynth.robots.traffic)
    priority = yielding and not lanes
    if yielding:
        b.add_var(var("make_way", r), BOOL, "env")
    b.add_var(var("command", r), COMMAND_DOMAIN, "sys")
    b.add_var(var("steps", r), Domain.int_range(0, bound), "sys")
    pos, tgt = var("position", r), var("target", r)
    init = s.robot(r).initial
    b.where = s.loc(f"robot:{r}")
    b.assume("init", _in(pos, init), f"init_position_{r}")
    _target_rules(b, s, r, "assume", allowed)
    _static_sensor_clauses(b, s, r, robust=robust, init_cells=init)
    _movement_clauses(b, s, r, "assume")
    if priority:
        traffic.robot_assumptions(b, s, r)
    elif yielding:
        # the scheduler asks only a robot that stands on its target (C_M)
        mw, at = _n(var("make_way", r)), _same(pos, tgt, allowed)
        b.where = s.loc(f"robot:{r}")
        b.assume("init", _imp(mw, at), f"init_make_way_{r}")
        b.assume("safety", _imp(prime(mw), prime(at)), f"make_way_{r}")
    if robust:
        g = s.grid
        b.where = s.loc(f"robot:{r}")
        for d in DIRECTIONS:
            blocked = [n for n in g.free_cells if not g.is_open(n, d)]
            b.assume("justice", disj([_n(var(f"sensor_{d}", r))] + [_eq(pos, n) for n in blocked]),
                     f"free_again_{d}_{r}")
    _robot_guarantees(b, s, r, bound, allowed, yielding=yielding)
    if per_target_goals:
        for t in allowed:
            label = _goal_label(s, r, t)
            b.where = s.loc(f"target:{label[len('reach_'):]}") or s.loc(f"robot:{r}")
            asked: list[Formula] = [_n(var("make_way", r))] if priority else []
            b.guarantee("justice", disj([_ne(tgt, t), _eq(pos, t), *asked]), label)
    else:
        b.where = s.loc(f"robot:{r}")
        reach = _same(pos, tgt, allowed)
        if priority:
            # GF(reach | make_way) = (FG !make_way -> GF reach): see mcsynth.robots.traffic
            reach = disj([reach, _n(var("make_way", r))])
        b.guarantee("justice", reach, f"reach_target_{r}")
    kind = "R" if not robust else "Rrobust"
    return b.build(name or contract_name(kind, r))


SHARED_ROBOT = "rshared"


def shared_robot_name(scenario: Scenario) -> str:
    """The robot name of :func:`shared_robot_contract`: ``rshared``, unless a robot has it."""
    names = set(scenario.robot_names)
    name, k = SHARED_ROBOT, 2
    while name in names:
        name, k = f"{SHARED_ROBOT}{k}", k + 1
    return name


@_gc_paused
def shared_robot_contract(scenario: Scenario, *, robust: bool = False,
                          steps_bound: int | None = None,
                          yielding: bool | None = None) -> Contract:
    """One C_R shape for every robot of ``scenario`` (a synthesis shared by all robots).

    The robot contracts C_R_r differ only in their names, their initial
    cells and their target range (the tasks plus r's own start cells).
    This is :func:`robot_contract` for a robot named
    :func:`shared_robot_name` that may start in any robot's start cell and
    be sent to any cell some robot may be sent to.  Its environment
    includes every C_R_r's (more initial cells, more target values), and on
    the runs C_R_r allows its guarantees read as C_R_r's (``position =
    target`` compared over the larger range agrees where the target lies in
    the smaller one), so its strategy, with the variables renamed, serves
    every robot -- the reuse of strategies across targets the paper notes
    in section 7.1.  ``steps_bound`` defaults to the robots' own bound (the
    one :func:`robot_contract` uses), so the counter means the same thing.
    """
    from dataclasses import replace

    from mcsynth.robots.scenario import Robot

    name = shared_robot_name(scenario)
    cells = tuple(sorted({c for r in scenario.robots for c in r.initial}))
    allowed = tuple(sorted({c for r in scenario.robot_names for c in scenario.allowed_targets(r)}))
    tmpl = replace(scenario, robots=(Robot(name, cells),))
    assert tmpl.allowed_targets(name) == allowed
    bound = _steps_bound(scenario) if steps_bound is None else steps_bound
    return robot_contract(tmpl, name, robust=robust, steps_bound=bound, yielding=yielding)


def _make_way_clauses(b: _Builder, s: Scenario) -> None:
    """``make_way_r`` (lanes): r stands on its target and another robot waits behind it.

    "Behind": on a cell whose lane leads into r's cell.  Initially and at
    every step, from that step's positions and targets; the scheduler (C_M)
    guarantees it, the robust C_R on a lanes map reads it and steps aside.
    """
    g = s.grid
    names = s.robot_names
    into: dict[int, list[int]] = {n: [] for n in g.free_cells}
    for a in g.free_cells:
        for d in DIRECTIONS:
            m = g.move(a, d)
            if m != a:
                into[m].append(a)
    for primed in (False, True):
        kind: Kind = "safety" if primed else "init"
        tag = "" if primed else "init_"
        for r in names:
            mw = _n(var("make_way", r), primed)
            pos, tgt = var("position", r), var("target", r)
            allowed = s.allowed_targets(r)
            b.where = s.loc(f"robot:{r}")
            b.guarantee(kind, _imp(mw, _same(pos, tgt, allowed, primed)), f"{tag}make_way_{r}")
            for n in allowed:
                b.where = s.loc(f"cell:{n}")
                there = disj([_eq(var("position", q), a, primed)
                              for q in names if q != r for a in into[n]])
                b.guarantee(kind, _imp(conj([_eq(pos, n, primed), _eq(tgt, n, primed)]),
                                       _iff(mw, there)), f"{tag}make_way_{r}_{n}")


def _initial_positions(b: _Builder, s: Scenario, side: str) -> None:
    add = b.assume if side == "assume" else b.guarantee
    for r in s.robots:
        b.where = s.loc(f"robot:{r.name}")
        add("init", _in(var("position", r.name), r.initial), f"init_position_{r.name}")


# ---------------------------------------------------------------- mission pieces

def normalize_travel_times(scenario: Scenario,
                           travel_times: TravelTimes | None) -> dict[tuple[str, int, int], int]:
    """``{(robot, from_cell, to_cell): steps}`` from any accepted shape.

    Accepted: ``{(robot, I, D): T}``, ``{robot: {(I, D): T}}`` or an iterable
    of ``(robot, I, D, T)`` triples (``TravelTable.triples()`` of the flow);
    a leg given twice keeps its largest time (the worst admissible start).
    """
    out: dict[tuple[str, int, int], int] = {}
    if not travel_times:
        return out
    rows: list[tuple[str, int, int, int]] = []
    if isinstance(travel_times, Mapping):
        for k, v in travel_times.items():
            if isinstance(k, tuple) and len(k) == 3 and isinstance(v, int):
                rows.append((str(k[0]), int(k[1]), int(k[2]), int(v)))
            elif isinstance(k, str) and isinstance(v, Mapping):
                rows.extend((k, int(a), int(d), int(t)) for (a, d), t in v.items())
            else:
                raise ValueError(f"travel times: expected (robot, from, to) -> steps or "
                                 f"robot -> {{(from, to): steps}}, got {k!r}: {v!r}")
    else:
        for row in travel_times:
            if not (isinstance(row, tuple) and len(row) == 4):
                raise ValueError(f"travel times: expected (robot, from, to, steps), got {row!r}")
            rows.append((str(row[0]), int(row[1]), int(row[2]), int(row[3])))
    names = set(scenario.robot_names)
    for rname, a, d, t in rows:
        if rname not in names:
            raise ValueError(f'travel time for unknown robot "{rname}"')
        if t < 0:
            raise ValueError(f"negative travel time {t} for {rname} {a}->{d}")
        out[(rname, a, d)] = max(out.get((rname, a, d), 0), t)
    return out


def _declare_mission_outputs(b: _Builder, s: Scenario, *, make_way: bool = False) -> None:
    for r in s.robot_names:
        b.add_var(var("target", r), Domain.int_range(0, s.grid.ncells - 1), "sys")
        if make_way:
            b.add_var(var("make_way", r), BOOL, "sys")
    for t in s.targets:
        b.add_var(f"done_{t.name}", BOOL, "sys")
    nrob = len(s.robots)
    for ch in s.chains:
        b.add_var(f"by_{ch[0]}", Domain.int_range(0, nrob - 1), "sys")


def _timer_assumptions(b: _Builder, s: Scenario, H: int) -> None:
    b.where = s.loc("max_steps")
    b.assume("init", _eq("timer", 0), "init_timer")
    for t in range(H + 1):
        b.assume("safety", _imp(_eq("timer", t), _eq("timer", min(t + 1, H), True)),
                 f"timer_{t}")


def _mission_guarantees(b: _Builder, s: Scenario, H: int) -> None:
    """Targets, done flags, chain owners, order, deadlines, completion."""
    names = s.robot_names
    for r in names:
        _target_rules(b, s, r, "guarantee")
    for t in s.targets:
        b.where = s.loc(f"target:{t.name}")
        b.guarantee("init", neg(_n(f"done_{t.name}")), f"init_done_{t.name}")
    b.where = s.loc("chains")
    for ch in s.chains:
        b.guarantee("init", _eq(f"by_{ch[0]}", 0), f"init_by_{ch[0]}")
    heads = {ch[0]: ch for ch in s.chains}
    head_of = {x: ch[0] for ch in s.chains for x in ch[1:]}

    def visit(r: str, cell: int) -> Formula:
        return conj([_eq(var("position", r), cell, True), _eq(var("target", r), cell, True)])

    for t in s.targets:
        b.where = s.loc(f"target:{t.name}")
        done = f"done_{t.name}"
        pre = conj([_n(f"done_{a}") for a in s.predecessors(t.name)])
        if t.name in head_of:
            h = head_of[t.name]
            visits = disj([conj([_eq(f"by_{h}", i), visit(r, t.cell)])
                           for i, r in enumerate(names)])
        else:
            visits = disj([visit(r, t.cell) for r in names])
        b.guarantee("safety", _iff(_n(done, True), disj([_n(done), conj([pre, visits])])),
                    f"done_{t.name}")
        if t.name in heads:
            by = f"by_{t.name}"
            newly = conj([neg(_n(done)), pre])
            for i, r in enumerate(names):
                first = conj([newly, visit(r, t.cell)] +
                             [neg(visit(q, t.cell)) for q in names[:i]])
                b.guarantee("safety", _imp(first, _eq(by, i, True)), f"by_{t.name}_{r}")
                b.guarantee("safety", _imp(conj([_n(done), _eq(by, i)]), _eq(by, i, True)),
                            f"by_kept_{t.name}_{r}")
            b.guarantee("safety", _imp(neg(_n(done, True)), _eq(by, 0, True)),
                        f"by_unset_{t.name}")
        if t.deadline is not None:
            b.guarantee("safety", _imp(Op(">=", (_n("timer", True), Const(t.deadline))),
                                       _n(done, True)), f"deadline_{t.name}")
    b.where = s.loc("max_steps")
    if s.max_steps is not None:
        b.guarantee("safety", _imp(Op(">=", (_n("timer", True), Const(s.max_steps))),
                                   conj([_n(f"done_{t.name}", True) for t in s.targets])),
                    "mission_in_time")
    b.guarantee("justice", conj([_n(f"done_{t.name}") for t in s.targets]), "mission_done")


# ---------------------------------------------------------------- C_M

@_gc_paused
def mission_contract(scenario: Scenario, travel_times: TravelTimes | None = None, *,
                     make_way: bool = False, name: str | None = None) -> Contract:
    """C_M (section 4.4): the mission over abstract robots.

    Inputs: every ``position`` and the ``timer`` (when there is a time
    bound); with ``travel_times`` also, per robot, ``from_r`` (where the
    current leg started) and ``leg_r`` (steps since then).  Outputs: the
    targets, ``done_t`` and the chain owners.

    Assumptions: the robots start in their cells, time advances, a robot
    stays on its target until it gets a new one, every robot infinitely
    often reaches its target, and for every triple (I, D, T) of
    ``travel_times`` (``{(robot, I, D): T}`` or ``{robot: {(I, D): T}}``,
    cells): a leg of that robot from I to D ends within T steps.
    Guarantees: targets change only when reached, the order, the chains,
    the deadlines, completion within ``max_steps`` and ``[]<>`` all done.
    On a lanes map (:mod:`mcsynth.robots.lanes`) also the outputs
    ``make_way_r``: the scheduler asks a robot resting on its target to step
    aside when another robot waits behind it (:func:`_make_way_clauses`).
    With ``make_way`` (the robust robots' default) off lanes: the outputs
    ``make_way_r`` of priority make-way (:mod:`mcsynth.robots.traffic`), and
    a robot asked to make way may leave its target.
    """
    s = scenario
    g = s.grid
    H = horizon(s)
    tt = normalize_travel_times(s, travel_times)
    lmax = max(tt.values(), default=0)
    b = _Builder()
    for r in s.robot_names:
        b.add_var(var("position", r), Domain.int_range(0, g.ncells - 1), "env")
    if H:
        b.add_var("timer", Domain.int_range(0, H), "env")
    if tt:
        for r in s.robot_names:
            b.add_var(var("from", r), Domain.int_range(0, g.ncells - 1), "env")
            b.add_var(var("leg", r), Domain.int_range(0, lmax + 1), "env")
    lanes = isinstance(g, LaneGrid)
    priority = make_way and not lanes
    _declare_mission_outputs(b, s, make_way=lanes)
    if priority:
        traffic.declare_mission_make_way(b, s)
    _initial_positions(b, s, "assume")
    if H:
        _timer_assumptions(b, s, H)
    for r in s.robot_names:
        b.where = s.loc(f"robot:{r}")
        pos, tgt = var("position", r), var("target", r)
        allowed = s.allowed_targets(r)
        asked = [neg(_n(var("make_way", r)))] if priority else []
        for c in allowed:
            b.assume("safety", _imp(conj([_eq(pos, c), _eq(tgt, c), *asked]), _eq(pos, c, True)),
                     f"wait_at_target_{r}_{c}")
        b.assume("justice", _same(pos, tgt, allowed), f"robot_reaches_{r}")
    if tt:
        for r in s.robot_names:
            b.where = s.loc(f"robot:{r}")
            pos, tgt, frm, leg = (var(x, r) for x in ("position", "target", "from", "leg"))
            allowed = s.allowed_targets(r)
            reached = _same(pos, tgt, allowed)
            b.assume("init", conj([_eq(leg, 0)] + [_imp(_eq(pos, c), _eq(frm, c))
                                                   for c in s.robot(r).initial]),
                     f"init_leg_{r}")
            b.assume("safety", _imp(reached, _eq(leg, 0, True)), f"leg_reset_{r}")
            for k in range(lmax + 2):
                b.assume("safety", _imp(conj([neg(reached), _eq(leg, k)]),
                                        _eq(leg, min(k + 1, lmax + 1), True)), f"leg_{r}_{k}")
            for c in allowed:
                b.assume("safety", _imp(conj([_eq(pos, c), _eq(tgt, c)]), _eq(frm, c, True)),
                         f"leg_from_{r}_{c}")
                b.assume("safety", _imp(conj([neg(reached), _eq(frm, c)]), _eq(frm, c, True)),
                         f"leg_keep_{r}_{c}")
        for (r, a, d), t in sorted(tt.items()):
            if a == d or t == 0:
                continue
            pos, tgt, frm, leg = (var(x, r) for x in ("position", "target", "from", "leg"))
            b.where = s.loc(f"robot:{r}")
            b.assume("safety", _imp(conj([_eq(frm, a), _eq(tgt, d), _ne(pos, d),
                                          Op(">=", (_n(leg), Const(t - 1)))]),
                                    _eq(pos, d, True)), f"travel_{r}_{a}_{d}")
    _mission_guarantees(b, s, H)
    if lanes:
        _make_way_clauses(b, s)
    elif priority:
        traffic.mission_clauses(b, s)
    return b.build(name or contract_name("M"))


@_gc_paused
def all_contracts(scenario: Scenario, *, robust: bool = False,
                  travel_times: TravelTimes | None = None, steps_bound: int | None = None,
                  any_cell: bool = False) -> dict[str, Contract]:
    """Every contract of the decomposition, by name: C_S, C_R_<r>..., C_E, C_M.

    With ``robust`` the robust robot contracts are added as ``C_Rrobust_<r>``;
    ``steps_bound`` and ``any_cell`` are passed to :func:`robot_contract`
    (``steps_bound`` also to :func:`system_contract`).
    """
    out: dict[str, Contract] = {}
    c = system_contract(scenario, steps_bound=steps_bound)
    out[c.name] = c
    for rob in (False, True) if robust else (False,):
        for r in scenario.robot_names:
            c = robot_contract(scenario, r, robust=rob, steps_bound=steps_bound,
                               any_cell=any_cell)
            out[c.name] = c
    c = environment_contract(scenario)
    out[c.name] = c
    c = mission_contract(scenario, travel_times, make_way=robust)
    out[c.name] = c
    return out


# C_E and C_S live in their own modules, written compactly; they build on the helpers
# above, so they are imported after them (the package imports this module first)
from mcsynth.robots.environment import environment_contract  # noqa: E402
from mcsynth.robots.holistic import system_contract  # noqa: E402
