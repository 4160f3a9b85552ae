"""Traffic on open floors: priority make-way, the rule that keeps robust robots moving.

Robust robots (:func:`~mcsynth.robots.contracts.robot_contract` with
``robust``) wait when a sensor shows another robot in the way, trusting
their assumption that the cell is eventually free again.  On an open floor
that trust is misplaced in two ways, both seen as head-on deadlocks of
Algorithm 1's allocations: two robots on their way face each other and
both wait, or a robot resting on its target (done, or waiting for a
release) stands on another's way and never moves.  One-way lanes
(:mod:`mcsynth.robots.lanes`, ``traffic = "lanes"``) avoid the first by
construction; this module is the default, for any map: a total priority
order among the robots and a *make-way* request.

**The rule** (scheme ``priority make-way``).  The priority of a robot is
its place in the scenario's robot list (the same order in which C_E, the
simulator and the ROS environment node let robots claim a cell within a
step).  A robot *waits* at a step when it stands where it stood at the step
before and is not on its target.  Robot ``r`` is asked to make way
(``make_way_r``) at a step iff a waiting robot ``q`` stands on a cell next
to ``r`` and ``q`` comes before ``r`` in the list, or ``r`` rests on its
target (a resting robot yields to every waiting neighbour).  Only positions
and targets enter the rule, so the scheduler (C_M, :func:`mission_clauses`)
can guarantee it and the simulator computes it exactly the same way
(:func:`make_way_requests`).

**C_R with make-way** (:func:`robot_assumptions` and the clauses of
``robot_contract`` it sits beside).  ``make_way_r`` is an input: false
initially, otherwise unconstrained.  When it is true the robot leaves its
cell if a sensor shows a free neighbour (``give_way_r``), even from its
target; otherwise it stays on its target as before.  Its liveness
guarantee becomes ``[]<>(position = target | make_way)``, which is
``<>[] !make_way -> []<> position = target``: the justice assumption that
the requests are eventually released for good, written as the GR(1)
disjunction it is equivalent to.  Without it no robot strategy exists: an
environment that blocks the way and asks the robot to make way every other
step pushes it back and forth forever.

**Why no deadlock** (and under which map condition).  Take a step of a run
and the first robot ``q`` in the list that is not on its target.  If ``q``
waits, every robot next to it is asked to make way (all come after ``q``
or rest on their targets), and each one that has a free neighbour leaves;
the cell ``q`` wants is then free at the next step, and since robots claim
cells in list order, ``q`` -- first among the robots on their way -- gets
it unless a resting robot listed earlier moves back into it, which it
does only after making way itself.  So the first robot on its way makes
progress unless a robot in the cell it wants has no free neighbour: the
condition is that every robot asked to make way has somewhere to go.  On
an open floor (free cells connected, no one-wide dead ends) with fewer
robots than the cells around any robot, that holds; in a one-wide corridor
it holds when the corridor has a side pocket or an open end beyond the
robot that makes way, and fails in a dead end whose last free cell is the
one wanted (:func:`dead_end_conflicts` refuses such a mission before
synthesis).  A robot that reached its target drops out and the argument
applies to the next; a robot that makes way is never asked again once the
robots before it are done, so the requests are released for good (C_R's
justice assumption).

Limits, stated plainly.  A robot makes way into *any* free neighbour its
machine picks, not necessarily one off the asker's way: in a one-wide
corridor it may be pushed ahead of the asker to the corridor's end instead
of into a pocket behind it, so a corridor swap validates when the pocket
lies on the pushed robot's side of the meeting point (tests/test_traffic.py)
and may deadlock otherwise; corridors are not reserved as a whole before
entering.  The flow then tries the next allocation (Z3), which often
passes (r1 pushing r2 to the far end and r2 following back).

The argument is a sketch: the validation
(:mod:`mcsynth.flow.validate`) checks it on every admissible initial
condition of the allocation at hand, which is the proof the flow reports.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from mcsynth.logic.domains import BOOL, Domain

if TYPE_CHECKING:
    from mcsynth.robots.scenario import Scenario

__all__ = ["SCHEME", "LANES_SCHEME", "scheme_name", "make_way_requests", "robot_assumptions",
           "mission_clauses", "waiting_var", "Conflict", "dead_end_conflicts",
           "deadline_conflicts", "infeasible"]

SCHEME = "priority make-way"
LANES_SCHEME = "one-way lanes"


def scheme_name(lanes: bool, make_way: bool) -> str:
    """The coordination scheme a composition runs, for the reports."""
    if lanes:
        return LANES_SCHEME + (" with make-way on targets" if make_way else "")
    return SCHEME if make_way else "none (robots wait for each other)"


def waiting_var(cell: int) -> str:
    """C_M's ``waiting_<cell>``: the list index of the first robot waiting in the cell, R if none."""
    return f"waiting_{cell}"


# ---------------------------------------------------------------- the simulator's side

def make_way_requests(nbr: Sequence[np.ndarray], cells: np.ndarray, old: np.ndarray,
                      targets: np.ndarray, n_cells: int, scratch: np.ndarray) -> np.ndarray:
    """``make_way`` of every robot and lane, ``(R, B)`` bool (the rule of the module docstring).

    ``nbr[d][c]`` is the neighbour of cell ``c`` in direction ``d`` or
    ``n_cells`` (a slot that never holds a robot); ``cells``, ``old`` and
    ``targets`` are ``(R, B)``: positions now and one step before, target
    cells now.  ``scratch`` is a ``B * (n_cells + 2)`` array filled with R
    (any integer type holding R), restored before returning.
    """
    R, B = cells.shape
    W = n_cells + 2
    base = np.arange(B, dtype=np.int64) * W
    waiting = (cells == old) & (cells != targets)
    written = []
    for q in range(R - 1, -1, -1):          # the first robot in the list wins a cell
        sel = np.nonzero(waiting[q])[0]
        if sel.size:
            at = base[sel] + cells[q, sel]
            scratch[at] = q
            written.append(at)
    out = np.zeros((R, B), dtype=bool)
    if written:
        for r in range(R):
            c = cells[r]
            first = scratch[base + nbr[0][c]].astype(np.int64)
            for d in range(1, 4):
                np.minimum(first, scratch[base + nbr[d][c]], out=first)
            out[r] = (first < r) | ((c == targets[r]) & (first < R))
        for at in written:
            scratch[at] = R
    return out


# ---------------------------------------------------------------- the contracts' side

def robot_assumptions(b: Any, s: "Scenario", r: str) -> None:
    """C_R's assumptions on ``make_way_r`` (priority make-way): false at the start, and
    raised only while a sensor shows a robot beside r (the one that asks).

    The rest of the robot's side lives in ``robot_contract`` beside the
    lanes variant it generalizes: ``give_way_r``, ``stay_at_target_r``
    (unless asked) and the goal ``[]<>(position = target | make_way)``.
    """
    from mcsynth.logic.ast import conj, disj, neg
    from mcsynth.robots.contracts import _eq, _imp, _n, var
    from mcsynth.robots.grid import DIRECTIONS
    b.where = s.loc(f"robot:{r}")
    mw = _n(var("make_way", r))
    b.assume("init", neg(mw), f"init_make_way_{r}")
    # the robot that asks stands next to r: a sensor towards an open neighbour reads blocked
    # (this also keeps the game small: no request while every neighbour is free)
    g = s.grid
    pos = var("position", r)
    for n in g.free_cells:
        dirs = [d for d in DIRECTIONS if g.is_open(n, d)]
        b.where = s.loc(f"cell:{n}")
        b.assume("safety", _imp(conj([_eq(pos, n, True), _n(mw.name, True)]),
                                disj([neg(_n(var(f"sensor_{d}", r), True)) for d in dirs])),
                 f"make_way_beside_{r}_{n}")


def mission_clauses(b: Any, s: "Scenario") -> None:
    """C_M's ``make_way_r`` by the rule of the module docstring, linear in cells x robots.

    Outputs ``waiting_<cell>`` (``0..R``) name the first robot in the list
    that waits in the cell, defined by a chain of one short clause per
    (cell, robot): ``waiting_c' <= i <-> W_i_c | waiting_c' <= i-1`` with
    ``W_i_c`` = robot i is in c now and was at the step before and c is
    not its target.  Then one clause per (robot, cell): ``position_r' = n ->
    (make_way_r' <-> some neighbour m of n has waiting_m' < r, or r rests
    on n and some neighbour has a waiting robot)``.  Initially no robot is
    asked.
    """
    from mcsynth.logic.ast import Const, Op, conj, disj, neg
    from mcsynth.robots.contracts import _eq, _imp, _iff, _n, _ne, var
    g = s.grid
    names = s.robot_names
    R = len(names)
    free = g.free_cells
    for c in free:
        b.add_var(waiting_var(c), Domain.int_range(0, R), "sys")

    def le(c: int, i: int) -> Any:
        return Op("<=", (_n(waiting_var(c), True), Const(i)))

    for c in free:
        b.where = s.loc(f"cell:{c}")
        for i, q in enumerate(names):
            w = conj([_eq(var("position", q), c, True), _eq(var("position", q), c),
                      _ne(var("target", q), c, True)])
            rhs = w if i == 0 else disj([w, le(c, i - 1)])
            b.guarantee("safety", _iff(le(c, i), rhs), f"waiting_{c}_{q}")
    for i, r in enumerate(names):
        mw = var("make_way", r)
        b.where = s.loc(f"robot:{r}")
        b.guarantee("init", neg(_n(mw)), f"init_make_way_{r}")
        pos, tgt = var("position", r), var("target", r)
        for n in free:
            around = [m for m in g.neighbors(n)]
            if not around:
                continue
            b.where = s.loc(f"cell:{n}")
            before = [le(m, i - 1) for m in around] if i else []
            anyone = [le(m, R - 1) for m in around]
            ask = disj(before + [conj([_eq(tgt, n, True), disj(anyone)])])
            b.guarantee("safety", _imp(_eq(pos, n, True), _iff(_n(mw, True), ask)),
                        f"make_way_{r}_{n}")


def declare_mission_make_way(b: Any, s: "Scenario") -> None:
    """The ``make_way_r`` outputs of C_M (one per robot)."""
    from mcsynth.robots.contracts import var
    for r in s.robot_names:
        b.add_var(var("make_way", r), BOOL, "sys")


# ---------------------------------------------------------------- infeasible missions

@dataclass(frozen=True)
class Conflict:
    """Why a mission cannot be done, found before synthesis: the cells, robots and reason."""

    kind: str                      # "dead end" | "deadline"
    robots: tuple[str, ...]
    cells: tuple[int, ...]
    target: str
    reason: str
    earliest: tuple[tuple[str, int, int], ...] = ()   # (target, deadline, earliest step)
    who: dict[str, str] = field(default_factory=dict)
    label: str = ""                # the C_M clause that cannot be kept (default: the deadline's)

    def __str__(self) -> str:
        return self.reason

    # the fields report and CLI read off an allocator's DeadlineConflict, so either can be shown
    @property
    def message(self) -> str:
        return self.reason

    @property
    def clause(self) -> str:
        """The label of the C_M guarantee that cannot be kept (the target's deadline)."""
        return self.label or f"deadline_{self.target}"

    @property
    def core(self) -> tuple[str, ...]:
        return (f"{self.kind} {self.target}",)


def _earliest(s: "Scenario", dist: dict[int, np.ndarray]) -> dict[str, dict[str, int]]:
    """A lower bound on the step each robot can reach each target at, from its worst start.

    Exact time: a robot ``d`` cells away reaches a target at step ``d``; in a
    same-robot chain the next leg starts the step after the previous target
    (one step of hand-over); a target is reached no earlier than the targets
    ordered before it.  Robots in the way are ignored, so this never exceeds
    the real earliest step.
    """
    names = s.robot_names
    chain_prev = {b: a for ch in s.chains for a, b in zip(ch, ch[1:])}
    out: dict[str, dict[str, int]] = {r: {} for r in names}
    BIG = 1 << 40

    def d(a: int, b: int) -> int:
        v = int(dist[b][a])
        return v if v >= 0 else BIG

    order = _topological(s)
    best: dict[str, int] = {}
    for t in order:
        cell = s.target(t).cell
        for r in names:
            if t in chain_prev:
                p = chain_prev[t]
                v = out[r][p] + 1 + d(s.target(p).cell, cell)
            else:
                v = max(d(c, cell) for c in s.robot(r).initial)
            out[r][t] = v
        lo = max([best[p] for p in s.predecessors(t) if p in best], default=0)
        for r in names:
            out[r][t] = max(out[r][t], lo)
        best[t] = min(out[r][t] for r in names)
    return out


def _topological(s: "Scenario") -> list[str]:
    import networkx as nx
    g = nx.DiGraph()
    g.add_nodes_from(s.target_names)
    for t in s.target_names:
        for p in s.predecessors(t):
            g.add_edge(p, t)
    for ch in s.chains:
        g.add_edges_from(zip(ch, ch[1:]))
    pos = {t: i for i, t in enumerate(s.target_names)}
    return list(nx.lexicographical_topological_sort(g, key=lambda t: pos[t]))


def _distances(s: "Scenario") -> dict[int, np.ndarray]:
    g = s.grid
    return {t.cell: g.distances_to(t.cell) for t in s.targets}


def deadline_conflicts(s: "Scenario") -> list[Conflict]:
    """Targets no robot can reach by their deadline (or ``max_steps``), even alone on the map."""
    early = _earliest(s, _distances(s))
    out = []
    for t in s.targets:
        lims = [x for x in (t.deadline, s.max_steps) if x is not None]
        if not lims:
            continue
        dl = min(lims)
        who = min(s.robot_names, key=lambda r: early[r][t.name])
        e = early[who][t.name]
        if e > dl:
            what = "deadline" if t.deadline == dl else "max_steps"
            out.append(Conflict(
                "deadline", (who,), (t.cell,), t.name,
                f"{t.name} is reached at step {e} at the earliest (by robot {who}), after its "
                f"{what} {dl}: the mission is infeasible whatever the allocation (cell {t.cell})",
                earliest=((t.name, dl, e),), who={t.name: who},
                label="" if what == "deadline" else "mission_in_time"))
    return out


def _spurs(s: "Scenario") -> list[tuple[int, ...]]:
    """The one-wide dead ends of the free-cell graph: paths from a cell with one free
    neighbour up to (excluding) the first cell with three or more, deepest cell last."""
    g = s.grid
    deg = {c: len(g.neighbors(c)) for c in g.free_cells}
    out = []
    for end in g.free_cells:
        if deg[end] != 1:
            continue
        path, prev, cur = [end], -1, end
        while True:
            nxt = [m for m in g.neighbors(cur) if m != prev]
            if len(nxt) != 1:
                break
            prev, cur = cur, nxt[0]
            if deg[cur] >= 3:
                out.append(tuple(reversed(path)))
                break
            path.append(cur)
            if deg[cur] == 1:       # the whole component is one corridor: no dead end
                break
    return out


def dead_end_conflicts(s: "Scenario") -> list[Conflict]:
    """Missions in which a robot in a dead end blocks the only way to a target (see below).

    A dead end is a one-wide spur (:func:`_spurs`).  Robot ``p`` starts in it
    (a single start cell) and target ``t`` lies deeper, with no free cell of
    the spur beyond ``t``.  Under the contracts' traffic rule a robot leaves
    its cell only for its own targets or to make way into a free neighbour,
    which in the spur is deeper: another robot coming for ``t`` pushes ``p``
    to the spur's end, onto ``t``, and can go no further.  So ``t`` must be
    done by ``p``, or ``p`` must leave the spur for a task of its own first.
    The mission is refused when ``p`` cannot reach ``t`` by its deadline and
    every target outside the spur belongs to ``t``'s chain (taking one of
    them commits ``p`` to ``t`` too).
    """
    early = _earliest(s, _distances(s))
    out = []
    for spur in _spurs(s):
        depth = {c: i for i, c in enumerate(spur)}
        inside = [t for t in s.targets if t.cell in depth]
        for p in s.robots:
            if len(p.initial) != 1 or p.initial[0] not in depth:
                continue
            here = depth[p.initial[0]]
            for t in inside:
                if depth[t.cell] <= here or depth[t.cell] != len(spur) - 1:
                    continue
                chain = s.chain_of(t.name) or (t.name,)
                if any(x.cell not in depth and x.name not in chain for x in s.targets):
                    continue    # p may leave the spur for another task first
                lims = [x for x in (t.deadline, s.max_steps) if x is not None]
                e = early[p.name][t.name]
                if not lims or e <= min(lims):
                    continue    # p can do t itself
                others = [q.name for q in s.robots if q.name != p.name]
                cells = spur[here:]
                out.append(Conflict(
                    "dead end", (p.name, *others), tuple(cells), t.name,
                    f"robot {p.name} stands in cell {p.initial[0]} of the dead end "
                    f"{', '.join(map(str, spur))} (deepest last), on the only way to target "
                    f"{t.name} (cell {t.cell}, its last cell); it cannot make way (no free cell "
                    f"beyond {t.name}) and cannot reach {t.name} itself by step {min(lims)} "
                    f"(step {e} at the earliest), so {', '.join(others) or 'no other robot'} "
                    f"cannot pass it: the mission is infeasible",
                    earliest=((t.name, min(lims), e),), who={t.name: p.name}))
    return out


def infeasible(s: "Scenario") -> list[Conflict]:
    """Every reason found before synthesis why the mission cannot be done (empty: none)."""
    return dead_end_conflicts(s) + deadline_conflicts(s)
