"""Exact task allocation with Z3 (step 6 of the flow, beside Algorithm 1).

The model is the multi-vehicle routing formulation with time windows:
``x[r, u, v]`` says robot ``r`` goes from ``u`` (its start or a task) to
task ``v`` next and ``a[r, v]`` that ``r`` does ``v``; every task is
entered exactly once and done by exactly one robot, a robot leaves a task
at most once and only if it entered it, and each robot leaves its start at
most once.  Times follow the release rule of
:func:`mcsynth.flow.allocate.schedule`: ``dep[v] >= fin[u] + handover`` on
the arc used and ``dep[v] >= fin[p]`` for every task ``p`` ordered before
``v``, ``fin[v] >= dep[v] + travel[r, u, v]``.  When every arc takes at
least one step (a hand-over or a move) ``fin`` strictly increases along a
robot's tour, which already excludes sub-tours; only otherwise are
Miller-Tucker-Zemlin sequence numbers added.  Same-robot chains tie the
assignment variables; deadlines bound ``fin``; ``fin`` is bounded below by
the earliest finish the order allows (the cheapest way into each task after
its predecessors' earliest finishes), which prunes the search.

Objectives: makespan (``max fin``) or total cost (sum of travel on the arcs
used).  Instead of Z3's ``Optimize`` the allocation is found by descent on
an incremental ``Solver``: "better than the incumbent" until unsat, each
check under a time cap (``patience``) and all of them under the budget, so
the answer is anytime (``optimal`` says whether it was proved).  The first
incumbent never comes from Z3: Algorithm 1's allocation (:func:`greedy_
allocate`), improved by a local search over task moves and swaps on the
same release-rule schedule (:class:`_Schedule`, a plain loop instead of
networkx), and for the next allocation after failed ones the best
neighbour of those that is not one of them.  So the result is never worse
than Algorithm 1, and on instances too large for the Z3 model to pay off
within the budget (more than :data:`Z3_MAX_ARCS` arcs) the local search's
answer is returned (``optimal`` False) unless no allocation it saw meets
the deadlines, in which case Z3 decides.  Allocations already tried are
excluded by blocking clauses (one per allocation, over its arcs).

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
from dataclasses import dataclass, field
from typing import Iterator, Literal, Mapping, Sequence

import z3

from mcsynth.errors import TimeoutExpired
from mcsynth.flow.allocate import (
    START, Allocation, AllocationError, AllocationProblem, greedy_allocate, make_allocation)
from mcsynth.logic.printer import gc_paused

__all__ = ["DeadlineConflict", "SmtOutcome", "smt_allocate", "enumerate_allocations",
           "Z3_MAX_ARCS", "LOCAL_RESTARTS", "local_search", "makespan_feasible_relaxed"]

Objective = Literal["makespan", "cost"]

LOCAL_RESTARTS = 30
"""Kicks of the iterated local search that seeds the Z3 descent."""

Z3_MAX_ARCS = 4000
"""Above this many arcs x[r, u, v] the Z3 model is only built to decide deadline feasibility."""

Robots = dict[str, tuple[str, ...]]
AllocKey = tuple[tuple[str, tuple[str, ...]], ...]


@dataclass(frozen=True)
class DeadlineConflict:
    """Why no allocation meets the deadlines: an unsat core over named constraints."""

    core: tuple[str, ...]
    earliest: tuple[tuple[str, int, int], ...]   # (task, deadline, earliest possible finish)
    message: str
    # task -> the robot of an allocation that reaches it earliest (without its deadline)
    who: Mapping[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class SmtOutcome:
    allocation: Allocation | None
    conflict: DeadlineConflict | None = None
    exhausted: bool = False   # no further allocation exists (enumeration)


def _key(robots: Mapping[str, Sequence[str]]) -> AllocKey:
    return tuple(sorted((r, tuple(s)) for r, s in robots.items()))


# ---------------------------------------------------------------------------
# the release-rule schedule as a plain loop, and the local search on it

class _Schedule:
    """(makespan, cost) of an allocation under :func:`~mcsynth.flow.allocate.schedule`'s rule.

    The same numbers as :func:`make_allocation`, without networkx: each
    robot's sequence is walked in step with the others, a task being timed
    once its predecessors are; ``None`` for an allocation that splits a
    chain, contradicts the order, uses a leg a robot cannot travel or misses
    a deadline.
    """

    def __init__(self, p: AllocationProblem) -> None:
        self.p = p
        self.preds = {t: p.preds(t) for t in p.tasks}
        self.h = p.handover
        self.dl = dict(p.deadlines)
        self.chain_of: dict[str, str] = {}
        for a, b in p.chains:
            self.chain_of[b] = a

    def evaluate(self, robots: Mapping[str, Sequence[str]]) -> tuple[int, int] | None:
        p, h, preds = self.p, self.h, self.preds
        owner: dict[str, str] = {}
        for r, s in robots.items():
            for t in s:
                owner[t] = r
        if len(owner) != len(p.tasks):
            return None
        for b, a in self.chain_of.items():
            if owner[a] != owner[b]:
                return None
        fin: dict[str, int] = {}
        pos = {r: 0 for r in robots}
        free = {r: 0 for r in robots}
        where = {r: START for r in robots}
        cost = 0
        left = len(p.tasks)
        while left:
            moved = False
            for r, s in robots.items():
                while pos[r] < len(s):
                    t = s[pos[r]]
                    rel = free[r]
                    ok = True
                    for q in preds[t]:
                        f = fin.get(q)
                        if f is None:
                            ok = False
                            break
                        if f > rel:
                            rel = f
                    if not ok:
                        break
                    c = p.travel.get(r, {}).get((where[r], t))
                    if c is None:
                        return None
                    f = rel + c
                    d = self.dl.get(t)
                    if d is not None and f > d:
                        return None
                    fin[t] = f
                    free[r] = f + h
                    where[r] = t
                    cost += c
                    pos[r] += 1
                    left -= 1
                    moved = True
            if not moved:
                return None
        return max(fin.values(), default=0), cost


def _units(p: AllocationProblem) -> list[tuple[str, ...]]:
    """Tasks moved together by the local search: each chain as one unit, other tasks alone."""
    nxt = {a: b for a, b in p.chains}
    has_pred = {b for _, b in p.chains}
    out = []
    for t in p.tasks:
        if t in has_pred:
            continue
        u = [t]
        while u[-1] in nxt:
            u.append(nxt[u[-1]])
        out.append(tuple(u))
    return out


def _neighbours(robots: Robots, units: Sequence[tuple[str, ...]]) -> Iterator[Robots]:
    """Relocate a unit (anywhere in any robot's sequence) or swap two single tasks."""
    names = list(robots)
    owner = {t: r for r, s in robots.items() for t in s}
    for u in units:
        src = owner[u[0]]
        rest = tuple(t for t in robots[src] if t not in u)
        for dst in names:
            base = rest if dst == src else robots[dst]
            for j in range(len(base) + 1):
                cand = dict(robots)
                cand[src] = rest
                cand[dst] = base[:j] + u + base[j:]
                if cand[dst] != robots[dst] or dst != src:
                    yield cand
    singles = [u[0] for u in units if len(u) == 1]
    for i, a in enumerate(singles):
        ra = owner[a]
        for b in singles[i + 1:]:
            rb = owner[b]
            if ra == rb:
                continue
            cand = dict(robots)
            cand[ra] = tuple(b if t == a else t for t in robots[ra])
            cand[rb] = tuple(a if t == b else t for t in robots[rb])
            yield cand


def local_search(problem: AllocationProblem, start: Mapping[str, Sequence[str]], *,
                 objective: Objective = "makespan", exclude: Sequence[AllocKey] = (),
                 deadline: float | None = None, restarts: int = 0, seed: int = 0
                 ) -> tuple[Robots | None, tuple[int, int] | None]:
    """Iterated local search: best-improvement descent over :func:`_neighbours` from ``start``.

    Minimizes (objective, the other measure) over allocations meeting the
    deadlines; then, up to ``restarts`` times (and until ``deadline``), kicks
    the best allocation with a few random unit moves and descends again (a
    fixed seed: the same answer every run).  Returns the best allocation seen
    that is not in ``exclude`` (with its (makespan, cost)), or (None, None)
    when none met the deadlines.
    """
    import random

    sched = _Schedule(problem)
    units = _units(problem)
    banned = set(exclude)
    rng = random.Random(seed)

    def rank(v: tuple[int, int]) -> tuple[int, int]:
        return v if objective == "makespan" else (v[1], v[0])

    best: Robots | None = None
    best_v: tuple[int, int] | None = None
    # the local optimum kicked next (excluded allocations included: their neighbours count)
    home: Robots | None = None
    home_v: tuple[int, int] | None = None

    def offer(cand: Robots, v: tuple[int, int]) -> None:
        nonlocal best, best_v
        if (best_v is None or rank(v) < rank(best_v)) and _key(cand) not in banned:
            best, best_v = cand, v

    def descend(cur: Robots) -> None:
        nonlocal home, home_v
        cur_v = sched.evaluate(cur)
        if cur_v is not None:
            offer(cur, cur_v)
        while deadline is None or time.monotonic() <= deadline:
            step: Robots | None = None
            step_v = cur_v
            for cand in _neighbours(cur, units):
                v = sched.evaluate(cand)
                if v is None:
                    continue
                offer(cand, v)
                if step_v is None or rank(v) < rank(step_v):
                    step, step_v = cand, v
            if step is None:
                break
            cur, cur_v = step, step_v
        if cur_v is not None and (home_v is None or rank(cur_v) <= rank(home_v)):
            home, home_v = cur, cur_v

    descend({r: tuple(start.get(r, ())) for r in problem.robots})
    stale, last = 0, best_v
    for _ in range(restarts):
        if home is None or (deadline is not None and time.monotonic() > deadline):
            break
        # a third of the kicks in a row without a better allocation: the search has settled
        stale = 0 if best_v != last else stale + 1
        last = best_v
        if stale > max(3, restarts // 3):
            break
        cur = home
        for _k in range(rng.randint(2, 4)):
            moves = list(_neighbours(cur, units))
            if not moves:
                break
            cur = rng.choice(moves)
        descend(cur)
    return best, best_v


def makespan_feasible_relaxed(problem: AllocationProblem, limit: int, *,
                              max_states: int = 200_000) -> bool | None:
    """Can the tasks be split among the robots with every robot done by step ``limit``?

    See :func:`_relaxed`; False proves that no allocation has makespan <= ``limit``.
    """
    return _relaxed(problem, limit, max_states=max_states)[0]


def _relaxed(problem: AllocationProblem, limit: int, *, max_states: int = 200_000
             ) -> tuple[bool | None, set[tuple[str, str, str]] | None]:
    """The relaxation check, and the arcs (r, u, v) any schedule within ``limit`` may use.

    A relaxation of the makespan problem: robot r doing the set S finishes
    no earlier than its cheapest tour through S from its start, with a
    hand-over between tasks, predecessors inside S visited first, and a
    task never left before the earliest step any robot can have finished
    each of its predecessors (the waiting across robots is bounded by that,
    not computed).  The tours are grown layer by layer (states (set, last
    task), kept only while within ``limit``); the earliest finishes are
    refined from the tours until they stop changing; the sets are combined
    robot by robot over bitmasks of covered tasks.  False proves that no
    allocation has makespan <= ``limit``; None: more than ``max_states``
    tour states or tasks (no answer).  A robot's prefix in a real schedule
    within ``limit`` is such a tour, so an arc on no tour is on no schedule.
    """
    import numpy as np

    tasks = problem.tasks
    T = len(tasks)
    if T > 20:
        return None, None
    ix = {t: i for i, t in enumerate(tasks)}
    h = problem.handover
    arcs: set[tuple[str, str, str]] = set()
    preds = [[ix[q] for q in problem.preds(t)] for t in tasks]
    succ = [0] * T
    for i, ps in enumerate(preds):
        for q in ps:
            succ[q] |= 1 << i
    legs: dict[str, dict[str, list[tuple[int, int]]]] = {}
    for r in problem.robots:
        for (u, v), c in problem.travel.get(r, {}).items():
            if v in ix and u != v:
                legs.setdefault(r, {}).setdefault(u, []).append((ix[v], int(c)))
    earliest = [0] * T
    states = 0

    def tours(r: str, rel: list[int]) -> tuple[set[int], list[int]] | None:
        nonlocal states
        lr = legs.get(r, {})
        best_fin = [limit + 1] * T
        layer: dict[tuple[int, str], int] = {}
        for i, c in lr.get(START, []):
            f = rel[i] + c
            if f <= limit:
                key = (1 << i, tasks[i])
                layer[key] = min(layer.get(key, f), f)
                arcs.add((r, START, tasks[i]))
        sets: set[int] = set()
        while layer:
            states += len(layer)
            if states > max_states:
                return None
            for (m, last), f in layer.items():
                sets.add(m)
                k = ix[last]
                best_fin[k] = min(best_fin[k], f)
            nxt: dict[tuple[int, str], int] = {}
            for (m, last), f in layer.items():
                for i, c in lr.get(last, []):
                    if m >> i & 1 or m & succ[i]:
                        continue
                    g = max(f + h, rel[i]) + c
                    if g <= limit:
                        key = (m | 1 << i, tasks[i])
                        arcs.add((r, last, tasks[i]))
                        if g < nxt.get(key, limit + 1):
                            nxt[key] = g
            layer = nxt
        return sets, best_fin

    per_robot: dict[str, set[int]] = {}
    for _ in range(4):
        rel = [max([0] + [earliest[q] for q in preds[i]]) for i in range(T)]
        fin_lb = [limit + 1] * T
        per_robot = {}
        arcs.clear()
        for r in problem.robots:
            out = tours(r, rel)
            if out is None:
                return None, None
            per_robot[r], bf = out
            fin_lb = [min(a, b) for a, b in zip(fin_lb, bf)]
        if any(f > limit for f in fin_lb):
            return False, arcs      # some task cannot be finished in time at all
        if fin_lb == earliest:
            break
        earliest = [max(a, b) for a, b in zip(earliest, fin_lb)]
    full = (1 << T) - 1
    masks = np.arange(1 << T, dtype=np.int64)
    reach = np.zeros(1 << T, dtype=bool)
    reach[0] = True
    for r in problem.robots:
        new = reach.copy()              # the robot may do nothing
        for S in per_robot[r]:
            src = masks[reach & ((masks & S) == 0)]
            new[src | S] = True
        reach = new
        if reach[full]:
            return True, arcs
    return bool(reach[full]), arcs


# ---------------------------------------------------------------------------
# the Z3 model


class _Model:
    """The Z3 variables and constraints of one allocation problem."""

    def __init__(self, problem: AllocationProblem, *, deadlines: bool = True) -> None:
        self.p = problem
        tasks, robots = problem.tasks, problem.robots
        h = problem.handover
        self.hard: list[z3.BoolRef] = []
        self.named: dict[str, z3.BoolRef] = {}
        self.x: dict[tuple[str, str, str], z3.BoolRef] = {}
        cost: dict[tuple[str, str, str], int] = {}
        for r in robots:
            tr = problem.travel.get(r, {})
            for v in tasks:
                for u in (START,) + tasks:
                    c = tr.get((u, v))
                    if u != v and c is not None:
                        self.x[r, u, v] = z3.Bool(f"x_{r}_{u}_{v}")
                        cost[r, u, v] = int(c)
        self.cost = cost
        self.a = {(r, v): z3.Bool(f"a_{r}_{v}") for r in robots for v in tasks}
        self.fin = {t: z3.Int(f"fin_{t}") for t in tasks}
        self.dep = {t: z3.Int(f"dep_{t}") for t in tasks}
        # sub-tours need a cycle of zero-step arcs: only then are sequence numbers needed
        need_seq = h <= 0 and any(c <= 0 for (r, u, v), c in cost.items() if u != START)
        self.seq = {t: z3.Int(f"seq_{t}") for t in tasks} if need_seq else {}
        n = len(tasks)
        into: dict[str, list[z3.BoolRef]] = {t: [] for t in tasks}
        out_r: dict[tuple[str, str], list[z3.BoolRef]] = {}
        in_r: dict[tuple[str, str], list[z3.BoolRef]] = {}
        hard = self.hard
        fin, dep, a = self.fin, self.dep, self.a
        for (r, u, v), b in self.x.items():
            into[v].append(b)
            in_r.setdefault((r, v), []).append(b)
            out_r.setdefault((r, u), []).append(b)
            c = cost[r, u, v]
            if u == START:
                hard.append(z3.Implies(b, fin[v] >= dep[v] + c))
            else:
                hard.append(z3.Implies(b, z3.And(a[r, u], fin[v] >= dep[v] + c,
                                                 dep[v] >= fin[u] + h)))
                if need_seq:
                    hard.append(z3.Implies(b, self.seq[v] >= self.seq[u] + 1))
        est = self._earliest(problem, cost)
        for t in tasks:
            if not into[t]:
                raise AllocationError(f"no robot can reach task {t}", problem.locs.get(t))
            hard.append(z3.PbEq([(b, 1) for b in into[t]], 1))
            hard.append(z3.PbEq([(a[r, t], 1) for r in robots], 1))
            hard += [dep[t] >= 0, fin[t] >= est[t]]
            if need_seq:
                hard += [self.seq[t] >= 1, self.seq[t] <= n]
        for r in robots:
            starts = out_r.get((r, START), [])
            if len(starts) > 1:
                hard.append(z3.AtMost(*starts, 1))
            for t in tasks:
                leave = out_r.get((r, t), [])
                if len(leave) > 1:
                    hard.append(z3.AtMost(*leave, 1))
                arrive = in_r.get((r, t), [])
                # r does t iff r enters t
                hard.append(a[r, t] == (z3.Or(*arrive) if arrive else z3.BoolVal(False)))
        for p_, q in problem.before:
            self.named[f"order {p_}<{q}"] = dep[q] >= fin[p_]
        for p_, q in problem.chains:
            self.named[f"chain {p_}->{q}"] = z3.And(dep[q] >= fin[p_],
                                                    *[a[r, p_] == a[r, q] for r in robots])
        if deadlines:
            for t, d in problem.deadlines.items():
                self.named[f"deadline {t}"] = fin[t] <= int(d)
        self.makespan = z3.Int("makespan")
        hard += [self.makespan >= f for f in fin.values()]
        self.total = (z3.Sum([z3.If(b, cost[k], 0) for k, b in self.x.items()])
                      if self.x else z3.IntVal(0))

    @staticmethod
    def _earliest(p: AllocationProblem, cost: Mapping[tuple[str, str, str], int]) -> dict[str, int]:
        """A lower bound on each task's finish: its predecessors' bounds plus the cheapest arc in."""
        cheapest: dict[str, int] = {}
        for (_r, _u, v), c in cost.items():
            cheapest[v] = min(cheapest.get(v, c), c)
        est: dict[str, int] = {}
        for t in p.tasks:     # a linear extension of the order
            est[t] = max([0] + [est[q] for q in p.preds(t) if q in est]) + cheapest.get(t, 0)
        return est

    def objective(self, which: Objective) -> z3.ArithRef:
        return self.makespan if which == "makespan" else self.total

    def decode(self, m: z3.ModelRef) -> Robots:
        nxt: dict[tuple[str, str], str] = {}
        for (r, u, v), b in self.x.items():
            if z3.is_true(m.eval(b, model_completion=True)):
                nxt[r, u] = v
        robots: Robots = {}
        for r in self.p.robots:
            s: list[str] = []
            u = START
            while (r, u) in nxt and len(s) <= len(self.p.tasks):
                u = nxt[r, u]
                s.append(u)
            robots[r] = tuple(s)
        return robots

    def blocking(self, robots: Mapping[str, Sequence[str]]) -> z3.BoolRef:
        used = []
        for r, s in robots.items():
            for u, v in zip((START,) + tuple(s), s):
                b = self.x.get((r, u, v))
                if b is None:
                    return z3.BoolVal(True)   # not expressible: cannot be found again anyway
                used.append(b)
        return z3.Not(z3.And(*used)) if used else z3.BoolVal(True)


_last_model: list[tuple[AllocationProblem, _Model]] = []


def _model_of(problem: AllocationProblem) -> _Model:
    """The Z3 model of ``problem``, kept for the next call on the same problem object.

    The flow asks for the next allocation of one problem after each failed
    validation; building the model (z3py, one expression at a time) costs
    more than the descent steps that follow.
    """
    if _last_model and _last_model[0][0] is problem:
        return _last_model[0][1]
    m = _Model(problem)
    _last_model[:] = [(problem, m)]
    return m


def _remaining(deadline: float | None) -> int:
    if deadline is None:
        return 0
    left = deadline - time.monotonic()
    if left <= 0:
        raise TimeoutExpired("timeout during SMT task allocation")
    return max(1, int(left * 1000))


def _descend(model: _Model, which: Objective, extra: list[z3.BoolRef], deadline: float | None,
             incumbent: tuple[Robots, int] | None, patience: float | None
             ) -> tuple[Robots | None, int | None, bool, z3.CheckSatResult]:
    """Minimize by descent: ``objective < best`` until unsat, out of time or out of patience.

    ``incumbent`` (an allocation and its objective value) is the first
    "best".  Each check runs at most ``patience`` seconds (and never past
    ``deadline``); when one gives up, the best so far is returned with
    ``optimal`` False.  With no incumbent and nothing found:
    :class:`TimeoutExpired`, or (None, None, False, unsat) when unsat.
    """
    s = z3.Solver()
    s.add(*model.hard, *model.named.values(), *extra)
    obj = model.objective(which)
    best, best_v = (incumbent if incumbent is not None else (None, None))
    sched = _Schedule(model.p)
    while True:
        try:
            ms = _remaining(deadline)
        except TimeoutExpired:
            if best is not None:
                return best, best_v, False, z3.unknown
            raise
        cap = int(patience * 1000) if patience is not None and best is not None else 0
        if ms or cap:
            s.set("timeout", min(x for x in (ms, cap) if x) )
        s.push()
        if best_v is not None:
            s.add(obj < best_v)
            if which == "makespan":
                ok, usable = _relaxed(model.p, best_v - 1)
                if ok is False:
                    s.pop()
                    return best, best_v, best is not None, z3.sat if best is not None else z3.unsat
                if usable is not None:
                    s.add(*[z3.Not(b) for k, b in model.x.items() if k not in usable])
        res = s.check()
        m = s.model() if res == z3.sat else None
        s.pop()
        if m is not None:
            best = model.decode(m)
            v = sched.evaluate(best)
            # the release-rule schedule may be tighter than the model's times
            mv = m.eval(obj, model_completion=True).as_long()
            best_v = mv if v is None else min(mv, v[0] if which == "makespan" else v[1])
            continue
        if res == z3.unknown:
            if best is not None:
                return best, best_v, False, res
            raise TimeoutExpired("timeout during SMT task allocation")
        return best, best_v, best is not None, z3.sat if best is not None else res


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
    who: dict[str, str] = {}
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
            om = opt.model()
            earliest.append((t, int(problem.deadlines[t]), om.eval(relaxed.fin[t]).as_long()))
            by = [r for r, q in relaxed.decode(om).items() if t in q]
            if by:
                who[t] = by[0]
    parts = []
    for t, d, e in earliest:
        if e > d:
            parts.append(f"task {t} is reached at step {e} at the earliest"
                         + (f" (by robot {who[t]})" if t in who else "")
                         + f", after its deadline {d}")
    if not parts:
        dl = [n.split(" ", 1)[1] for n in core if n.startswith("deadline ")]
        parts.append("the deadlines of " + ", ".join(dl) + " cannot all be met by one allocation"
                     if len(dl) > 1 else f"the deadline of {', '.join(dl)} cannot be met")
    others = [n for n in core if not n.startswith("deadline ")]
    why = "; ".join(parts) + (f" (given {', '.join(others)})" if others else "")
    return DeadlineConflict(core, tuple(earliest), f"no allocation meets the deadlines: {why}", who)


def smt_allocate(problem: AllocationProblem, *, objective: Objective = "makespan",
                 timeout: float | None = None,
                 exclude: tuple[Allocation, ...] = (), bound: int | None = None,
                 patience: float | None = 1.5) -> SmtOutcome:
    """The optimal allocation (or the best within ``timeout``), or why none meets the deadlines.

    ``exclude``: allocations (task sequences) that must not be returned
    again; ``bound``: a known value of the objective (e.g. Algorithm 1's);
    the answer is never worse than it nor than Algorithm 1's allocation when
    that meets the deadlines and is not excluded.  ``patience``: seconds one
    descent step of Z3 may take before the best allocation so far is
    returned (``optimal`` False); None: up to ``timeout``.
    """
    del bound   # subsumed: the incumbent is at least as good as Algorithm 1's allocation
    with gc_paused():   # the local search allocates many small dicts beside the flow's heap
        return _smt_allocate(problem, objective, timeout, exclude, patience)


def _smt_allocate(problem: AllocationProblem, objective: Objective, timeout: float | None,
                  exclude: tuple[Allocation, ...], patience: float | None) -> SmtOutcome:
    t0 = time.monotonic()
    deadline = None if timeout is None else t0 + timeout
    banned = [_key(a.robots) for a in exclude]
    greedy = greedy_allocate(problem)
    # the heuristic phase gets a slice of the budget
    ls_end = t0 + (1.0 if timeout is None else min(1.0, 0.3 * timeout))
    pick = 0 if objective == "makespan" else 1
    n_arcs = sum(1 for r in problem.robots for (u, v) in problem.travel.get(r, {})
                 if u != v and v in problem.tasks)
    # the neighbours of the allocations already tried first (one descent each), then
    # Algorithm 1's allocation with restarts for the rest of the slice
    starts = [(a.robots, 0) for a in exclude] + [(greedy.robots, LOCAL_RESTARTS)]
    best: Robots | None = None
    best_v: tuple[int, int] | None = None
    for start, restarts in starts:
        if restarts and best is not None and n_arcs > Z3_MAX_ARCS:
            break   # a large instance: the tried allocations' best neighbour is the answer
        cand, v = local_search(problem, start, objective=objective, exclude=banned,
                               deadline=ls_end, restarts=restarts)
        if v is not None and (best_v is None or (v[pick], v) < (best_v[pick], best_v)):
            best, best_v = cand, v
    incumbent = (best, best_v[pick]) if best is not None and best_v is not None else None
    if incumbent is not None and n_arcs > Z3_MAX_ARCS:
        return SmtOutcome(make_allocation(problem, incumbent[0], f"smt-{objective}",
                                          algorithm_cost=float(incumbent[1]), optimal=False))
    if (incumbent is not None and objective == "makespan"
            and makespan_feasible_relaxed(problem, incumbent[1] - 1) is False):
        # nothing beats the incumbent even without the order: optimal, no Z3 needed
        return SmtOutcome(make_allocation(problem, incumbent[0], f"smt-{objective}",
                                          algorithm_cost=float(incumbent[1]), optimal=True))
    model = _model_of(problem)
    blocks = [model.blocking(dict(a.robots)) for a in exclude]
    robots, value, optimal, _res = _descend(model, objective, blocks, deadline, incumbent,
                                            patience)
    if robots is None or value is None:
        if exclude:
            # is it the blocking or the deadlines? without blocks it was sat once
            return SmtOutcome(None, None, exhausted=True)
        return SmtOutcome(None, _conflict(problem, deadline))
    alloc = make_allocation(problem, robots, f"smt-{objective}",
                            algorithm_cost=float(value), optimal=optimal)
    return SmtOutcome(alloc)


def enumerate_allocations(problem: AllocationProblem, *, objective: Objective = "makespan",
                          timeout: float | None = None,
                          exclude: tuple[Allocation, ...] = ()) -> Iterator[SmtOutcome]:
    """Allocations in order of the objective, each blocked after it is yielded."""
    seen = list(exclude)
    while True:
        out = smt_allocate(problem, objective=objective, timeout=timeout, exclude=tuple(seen),
                           patience=None)
        yield out
        if out.allocation is None:
            return
        seen.append(out.allocation)
