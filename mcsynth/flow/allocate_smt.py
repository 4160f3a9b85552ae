"""Exact task allocation with Z3 (step 6 of the flow, beside Algorithm 1).

The model is the multi-vehicle routing formulation with time windows:
``x[r, u, v]`` says robot ``r`` goes from ``u`` (its start or a task) to
task ``v`` next; every task is entered exactly once and left at most once,
a robot leaves a task only if it entered it, and each robot leaves its
start at most once.  Times follow the release rule of
:func:`mcsynth.flow.allocate.schedule`: ``dep[v] >= fin[u]`` on the arc
used and ``dep[v] >= fin[p]`` for every task ``p`` ordered before ``v``,
``fin[v] >= dep[v] + travel[r, u, v]``; sequence numbers (Miller-Tucker-
Zemlin) exclude sub-tours even when a travel time is zero.  Same-robot
chains tie the robot variables; deadlines bound ``fin``.

Objectives: makespan (``max fin``) or total cost (sum of travel on the arcs
used), minimized by descent on a Z3 ``Solver`` (a model, then "better than
it" until unsat) under a time budget: anytime, the best model found is
returned with ``optimal`` telling whether optimality was proved.

The order, chain and deadline constraints are *named* (``deadline t5``,
``order t1<t3``, ``chain t2->t4``) and tracked, so that when no allocation
meets the deadlines, :func:`smt_allocate` reports an unsat core over those
names and, for each deadline in the core, the earliest step its task can be
reached at all (:class:`DeadlineConflict`) -- this is the check of C_M's
timing assumptions.  :func:`enumerate_allocations` yields the next best
allocation after blocking the ones already seen (the flow's retry loop).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Iterator, Literal

import z3

from mcsynth.errors import TimeoutExpired
from mcsynth.flow.allocate import (
    START, Allocation, AllocationError, AllocationProblem, make_allocation)

__all__ = ["DeadlineConflict", "SmtOutcome", "smt_allocate", "enumerate_allocations"]

Objective = Literal["makespan", "cost"]


@dataclass(frozen=True)
class DeadlineConflict:
    """Why no allocation meets the deadlines: an unsat core over named constraints."""

    core: tuple[str, ...]
    earliest: tuple[tuple[str, int, int], ...]   # (task, deadline, earliest possible finish)
    message: str


@dataclass(frozen=True)
class SmtOutcome:
    allocation: Allocation | None
    conflict: DeadlineConflict | None = None
    exhausted: bool = False   # no further allocation exists (enumeration)


class _Model:
    """The Z3 variables and constraints of one allocation problem."""

    def __init__(self, problem: AllocationProblem, *, deadlines: bool = True) -> None:
        self.p = problem
        tasks, robots = problem.tasks, problem.robots
        self.hard: list[z3.BoolRef] = []
        self.named: dict[str, z3.BoolRef] = {}
        self.x: dict[tuple[str, str, str], z3.BoolRef] = {}
        for r in robots:
            for v in tasks:
                for u in (START,) + tasks:
                    if u != v and problem.cost(r, u, v) is not None:
                        self.x[r, u, v] = z3.Bool(f"x_{r}_{u}_{v}")
        self.fin = {t: z3.Int(f"fin_{t}") for t in tasks}
        self.dep = {t: z3.Int(f"dep_{t}") for t in tasks}
        self.seq = {t: z3.Int(f"seq_{t}") for t in tasks}
        self.rob = {t: z3.Int(f"rob_{t}") for t in tasks}
        idx = {r: i for i, r in enumerate(robots)}
        n = len(tasks)
        into: dict[str, list[z3.BoolRef]] = {t: [] for t in tasks}
        out: dict[str, list[z3.BoolRef]] = {t: [] for t in tasks}
        out_r: dict[tuple[str, str], list[z3.BoolRef]] = {}
        in_r: dict[tuple[str, str], list[z3.BoolRef]] = {}
        for (r, u, v), b in self.x.items():
            into[v].append(b)
            in_r.setdefault((r, v), []).append(b)
            out_r.setdefault((r, u), []).append(b)
            if u != START:
                out[u].append(b)
            c = problem.cost(r, u, v)
            assert c is not None
            h = self.hard
            h.append(z3.Implies(b, self.rob[v] == idx[r]))
            h.append(z3.Implies(b, self.fin[v] >= self.dep[v] + c))
            if u != START:
                h.append(z3.Implies(b, self.dep[v] >= self.fin[u] + problem.handover))
                h.append(z3.Implies(b, self.seq[v] >= self.seq[u] + 1))
        for t in tasks:
            if not into[t]:
                raise AllocationError(f"no robot can reach task {t}", problem.locs.get(t))
            self.hard.append(z3.PbEq([(b, 1) for b in into[t]], 1))
            if out[t]:
                self.hard.append(z3.AtMost(*out[t], 1))
            self.hard += [self.dep[t] >= 0, self.seq[t] >= 1, self.seq[t] <= n,
                          self.rob[t] >= 0, self.rob[t] < len(robots)]
        for r in robots:
            starts = out_r.get((r, START), [])
            if len(starts) > 1:
                self.hard.append(z3.AtMost(*starts, 1))
            for t in tasks:
                leave = out_r.get((r, t), [])
                if leave:
                    arrive = in_r.get((r, t), [])
                    self.hard.append(z3.Implies(z3.Or(*leave), z3.Or(*arrive)) if arrive
                                     else z3.Not(z3.Or(*leave)))
        for a, b in problem.before:
            self.named[f"order {a}<{b}"] = self.dep[b] >= self.fin[a]
        for a, b in problem.chains:
            self.named[f"chain {a}->{b}"] = z3.And(self.rob[a] == self.rob[b],
                                                   self.dep[b] >= self.fin[a])
        if deadlines:
            for t, d in problem.deadlines.items():
                self.named[f"deadline {t}"] = self.fin[t] <= int(d)
        self.makespan = z3.Int("makespan")
        self.hard += [self.makespan >= f for f in self.fin.values()]
        self.total = z3.Sum([z3.If(b, problem.cost(r, u, v) or 0, 0)
                             for (r, u, v), b in self.x.items()]) if self.x else z3.IntVal(0)

    def objective(self, which: Objective) -> z3.ArithRef:
        return self.makespan if which == "makespan" else self.total

    def decode(self, m: z3.ModelRef) -> dict[str, tuple[str, ...]]:
        nxt: dict[tuple[str, str], str] = {}
        for (r, u, v), b in self.x.items():
            if z3.is_true(m.eval(b, model_completion=True)):
                nxt[r, u] = v
        robots: dict[str, tuple[str, ...]] = {}
        for r in self.p.robots:
            s: list[str] = []
            u = START
            while (r, u) in nxt and len(s) <= len(self.p.tasks):
                u = nxt[r, u]
                s.append(u)
            robots[r] = tuple(s)
        return robots

    def blocking(self, robots: dict[str, tuple[str, ...]]) -> z3.BoolRef:
        used = []
        for r, s in robots.items():
            for u, v in zip((START,) + s, s):
                used.append(self.x[r, u, v])
        return z3.Not(z3.And(*used)) if used else z3.BoolVal(True)


def _remaining(deadline: float | None) -> int:
    if deadline is None:
        return 0
    left = deadline - time.monotonic()
    if left <= 0:
        raise TimeoutExpired("timeout during SMT task allocation")
    return max(1, int(left * 1000))


def _optimize(model: _Model, which: Objective, extra: list[z3.BoolRef],
              deadline: float | None, bound: int | None = None
              ) -> tuple[z3.ModelRef | None, bool, z3.CheckSatResult]:
    """Minimize by descent: a model, then ``objective < best`` until unsat or out of time.

    Anytime: on timeout the best model so far is returned (``optimal``
    False); with none, :class:`TimeoutExpired`.  ``bound`` (e.g. the greedy
    allocation's value) is tried first as ``objective <= bound``.
    """
    s = z3.Solver()
    s.add(*model.hard, *model.named.values(), *extra)
    obj = model.objective(which)
    best: z3.ModelRef | None = None
    first = True
    while True:
        try:
            ms = _remaining(deadline)
        except TimeoutExpired:
            if best is not None:
                return best, False, z3.unknown
            raise
        if ms:
            s.set("timeout", ms)
        s.push()
        if best is not None:
            s.add(obj < best.eval(obj, model_completion=True))
        elif first and bound is not None:
            s.add(obj <= bound)
        res = s.check()
        m = s.model() if res == z3.sat else None
        s.pop()
        if res == z3.sat:
            best = m
            first = False
            continue
        if res == z3.unknown:
            if best is not None:
                return best, False, res
            raise TimeoutExpired("timeout during SMT task allocation")
        if best is None and first and bound is not None:
            first = False   # nothing within the bound: search without it
            continue
        return best, best is not None, z3.sat if best is not None else res


def _conflict(problem: AllocationProblem, deadline: float | None) -> DeadlineConflict:
    model = _Model(problem)
    s = z3.Solver()
    ms = _remaining(deadline)
    if ms:
        s.set("timeout", ms)
    s.add(*model.hard)
    for name, c in model.named.items():
        s.assert_and_track(c, name)
    res = s.check()
    if res == z3.unknown:
        raise TimeoutExpired("timeout while explaining the deadline conflict")
    if res == z3.sat:   # cannot happen when called after an unsat optimize
        return DeadlineConflict((), (), "the deadlines are feasible")
    core = tuple(sorted(str(c) for c in s.unsat_core()))
    relaxed = _Model(problem, deadlines=False)
    earliest = []
    for name in core:
        if not name.startswith("deadline "):
            continue
        t = name.split(" ", 1)[1]
        opt = z3.Optimize()
        ms = _remaining(deadline)
        if ms:
            opt.set("timeout", ms)
        opt.add(*relaxed.hard, *relaxed.named.values())
        opt.minimize(relaxed.fin[t])
        if opt.check() == z3.sat:
            earliest.append((t, int(problem.deadlines[t]), opt.model().eval(relaxed.fin[t]).as_long()))
    parts = []
    for t, d, e in earliest:
        if e > d:
            parts.append(f"task {t} cannot be reached before step {e}, its deadline is {d}")
    if not parts:
        dl = [n.split(" ", 1)[1] for n in core if n.startswith("deadline ")]
        parts.append("the deadlines of " + ", ".join(dl) + " cannot all be met by one allocation"
                     if len(dl) > 1 else f"the deadline of {', '.join(dl)} cannot be met")
    others = [n for n in core if not n.startswith("deadline ")]
    why = "; ".join(parts) + (f" (given {', '.join(others)})" if others else "")
    return DeadlineConflict(core, tuple(earliest), f"no allocation meets the deadlines: {why}")


def smt_allocate(problem: AllocationProblem, *, objective: Objective = "makespan",
                 timeout: float | None = None,
                 exclude: tuple[Allocation, ...] = (), bound: int | None = None) -> SmtOutcome:
    """The optimal allocation (or the best within ``timeout``), or why none meets the deadlines.

    ``exclude``: allocations (task sequences) that must not be returned
    again; ``bound``: a known value of the objective to start below or at.
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    model = _Model(problem)
    blocks = [model.blocking(dict(a.robots)) for a in exclude]
    m, optimal, res = _optimize(model, objective, blocks, deadline, bound)
    if m is None:
        if exclude:
            # is it the blocking or the deadlines? without blocks it was sat once
            return SmtOutcome(None, None, exhausted=True)
        return SmtOutcome(None, _conflict(problem, deadline))
    robots = model.decode(m)
    obj = m.eval(model.objective(objective), model_completion=True)
    alloc = make_allocation(problem, robots, f"smt-{objective}",
                            algorithm_cost=float(obj.as_long()), optimal=optimal)
    return SmtOutcome(alloc)


def enumerate_allocations(problem: AllocationProblem, *, objective: Objective = "makespan",
                          timeout: float | None = None,
                          exclude: tuple[Allocation, ...] = ()) -> Iterator[SmtOutcome]:
    """Allocations in order of the objective, each blocked after it is yielded."""
    seen = list(exclude)
    while True:
        out = smt_allocate(problem, objective=objective, timeout=timeout, exclude=tuple(seen))
        yield out
        if out.allocation is None:
            return
        seen.append(out.allocation)
