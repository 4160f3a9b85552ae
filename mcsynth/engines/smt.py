"""Z3 in mcsynth: an encoder with integers kept as integers, and mission timing.

* :class:`Z3Encoder` is the :class:`~mcsynth.engines.encoding.Encoder` on a Z3
  solver: Booleans are Z3 Booleans, bounded integers and enums are Z3
  integers with range constraints, and the language's arithmetic maps to
  linear/non-linear integer arithmetic directly (floor ``/`` and ``%``, with
  the evaluator's ``x / 0 = 0``) -- no bit-blasting.
  The ``smt`` engine (:mod:`mcsynth.synthesis.smt`) enumerates and solves
  games on it; bounded-horizon games are
  :func:`mcsynth.engines.bounded.solve_bounded` with ``backend="smt"``.
* :func:`check_timing` checks a mission's timing -- travel times along each
  robot's task sequence, precedence between tasks, deadlines -- as a
  difference-logic problem (the start-time formulation of job-shop
  scheduling, Pinedo, *Scheduling*, ch. 7), with a minimal unsatisfiable
  core of named constraints when the deadlines cannot all be met.  The task
  allocator lives in :mod:`mcsynth.flow`; this is a check of a given order.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from mcsynth.engines.encoding import Terms
from mcsynth.engines.support import require
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.spec import GR1Spec

__all__ = ["Z3Encoder", "check_timing", "TimingCheck"]

_z3: Any = None


def _z3mod() -> Any:
    global _z3
    if _z3 is None:
        _z3 = require("z3", "smt")
    return _z3


class Z3Encoder:
    """:class:`~mcsynth.engines.encoding.Encoder` on one Z3 solver (integers as integers)."""

    def __init__(self, spec: GR1Spec) -> None:
        z3 = _z3mod()
        self.z3 = z3
        self.solver = z3.SolverFor("QF_NIA") if _nonlinear(spec) else z3.Solver()
        self.true = z3.BoolVal(True)
        self.false = z3.BoolVal(False)
        self.vmap = {v.name: v for v in spec.variables}
        self._n = itertools.count()
        self._model: Any = None

    def _is(self, a: Any, val: bool) -> bool:
        # constants are shared objects (see const, formula), so identity decides cheaply
        return a is (self.true if val else self.false)

    def and_(self, xs: Sequence[Any]) -> Any:
        parts = [x for x in xs if not self._is(x, True)]
        if any(self._is(x, False) for x in parts):
            return self.false
        if not parts:
            return self.true
        return parts[0] if len(parts) == 1 else self.z3.And(*parts)

    def or_(self, xs: Sequence[Any]) -> Any:
        parts = [x for x in xs if not self._is(x, False)]
        if any(self._is(x, True) for x in parts):
            return self.true
        if not parts:
            return self.false
        return parts[0] if len(parts) == 1 else self.z3.Or(*parts)

    def not_(self, a: Any) -> Any:
        if self._is(a, True):
            return self.false
        if self._is(a, False):
            return self.true
        return self.z3.Not(a)

    def flag(self) -> Any:
        return self.z3.Bool(f"_f{next(self._n)}")

    def fresh(self, vs: Sequence[Variable]) -> tuple[Terms, Any]:
        z3 = self.z3
        terms: Terms = {}
        oks = []
        for v in vs:
            name = f"{v.name}_{next(self._n)}"
            if v.domain.is_bool:
                terms[v.name] = z3.Bool(name)
            else:
                t = z3.Int(name)
                terms[v.name] = t
                oks.append(z3.And(t >= v.domain.lo, t <= v.domain.hi))
        return terms, self.and_(oks)

    def const(self, vs: Sequence[Variable], codes: Sequence[int]) -> Terms:
        z3 = self.z3
        return {v.name: ((self.true if c else self.false) if v.domain.is_bool
                         else z3.IntVal(int(c))) for v, c in zip(vs, codes)}

    def formula(self, f: Formula, env: dict[str, Any]) -> Any:
        out = _compile(self.z3, f, env, self.vmap, None)
        if self.z3.is_true(out):
            return self.true
        if self.z3.is_false(out):
            return self.false
        return out

    def equals(self, var: Variable, term: Any, code: int) -> Any:
        if var.domain.is_bool:
            return term if code else self.not_(term)
        return term == int(code)

    def assert_under(self, guard: Any, lit: Any) -> None:
        if self._is(guard, True):
            self.solver.add(lit)
        else:
            self.solver.add(self.z3.Implies(guard, lit))

    def assert_clause(self, guard: Any, lits: Sequence[Any]) -> None:
        self.assert_under(guard, self.or_(list(lits)))

    def begin(self) -> Any:
        self.solver.push()
        return self.true

    def end(self, guard: Any) -> None:
        self.solver.pop()

    def solve(self, assumptions: Sequence[Any]) -> bool:
        res = self.solver.check(*[a for a in assumptions if not self._is(a, True)])
        if res == self.z3.unknown:
            raise McsynthError(f"Z3 gave up: {self.solver.reason_unknown()}")
        ok = bool(res == self.z3.sat)
        self._model = self.solver.model() if ok else None
        return ok

    def value(self, var: Variable, term: Any) -> int:
        v = self._model.eval(term, model_completion=True)
        if var.domain.is_bool:
            return int(self.z3.is_true(v))
        return int(v.as_long())


def _nonlinear(spec: GR1Spec) -> bool:
    from mcsynth.logic.ast import walk
    for _, c in spec.all_clauses():
        for node in walk(c.formula):
            if isinstance(node, Op) and node.op in ("*", "/", "%"):
                return True
    return False


def _enum_domain(f: Formula, vmap: Mapping[str, Variable]) -> Domain | None:
    if isinstance(f, Name):
        v = vmap.get(f.name)
        if v is not None and v.domain.is_enum:
            return v.domain
    if isinstance(f, Op) and f.op == "ite":
        return _enum_domain(f.args[1], vmap) or _enum_domain(f.args[2], vmap)
    return None


def _compile(z3: Any, f: Formula, env: Mapping[str, Any], vmap: Mapping[str, Variable],
             ctx: Domain | None) -> Any:
    if isinstance(f, Const):
        v = f.value
        if isinstance(v, bool):
            return z3.BoolVal(v)
        if isinstance(v, str):
            code = ctx.values.index(v) if ctx is not None and v in ctx.values else \
                -1 - (hash(v) & 0x7FFFFFFF)
            return z3.IntVal(code)
        return z3.IntVal(int(v))
    if isinstance(f, Name):
        return env[f.name + "'" if f.primed else f.name]
    op = f.op
    if op in ("=", "!=", "<", "<=", ">", ">="):
        dom = _enum_domain(f.args[0], vmap) or _enum_domain(f.args[1], vmap)
        a = _compile(z3, f.args[0], env, vmap, dom)
        b = _compile(z3, f.args[1], env, vmap, dom)
        return {"=": lambda: a == b, "!=": lambda: a != b, "<": lambda: a < b,
                "<=": lambda: a <= b, ">": lambda: a > b, ">=": lambda: a >= b}[op]()
    if op == "ite":
        dom = ctx or _enum_domain(f, vmap)
        c = _compile(z3, f.args[0], env, vmap, None)
        return z3.If(c, _compile(z3, f.args[1], env, vmap, dom),
                     _compile(z3, f.args[2], env, vmap, dom))
    subs = [_compile(z3, x, env, vmap, ctx if op in ("+", "-", "*", "/", "%", "neg") else None)
            for x in f.args]
    if op == "!":
        return z3.Not(subs[0])
    if op == "&":
        return z3.And(*subs)
    if op == "|":
        return z3.Or(*subs)
    if op == "->":
        return z3.Implies(subs[0], subs[1])
    if op == "<->":
        return subs[0] == subs[1]
    if op == "^":
        return z3.Xor(subs[0], subs[1])
    if op == "+":
        return subs[0] + subs[1]
    if op == "-":
        return subs[0] - subs[1]
    if op == "*":
        return subs[0] * subs[1]
    if op == "neg":
        return -subs[0]
    if op in ("/", "%"):
        a, b = subs
        # SMT-LIB div is Euclidean; Python's floor division differs for negative divisors
        q = z3.If(b > 0, a / b, (-a) / (-b))
        if op == "/":
            return z3.If(b == 0, 0, q)
        return z3.If(b == 0, 0, a - b * q)
    raise ValueError(f"cannot compile temporal operator {op!r}: classify the clause first")


# ---------------------------------------------------------------------------
# mission timing


@dataclass(frozen=True)
class TimingCheck:
    """Outcome of :func:`check_timing`.

    ``ok``: every deadline can be met.  ``arrival[t]`` / ``departure[t]``:
    the earliest schedule (ok only).  ``core``: names of a minimal set of
    constraints that cannot hold together (not ok only), e.g.
    ``deadline T3 <= 10``, ``travel R1: T1 -> T3 = 7``, ``precedence T2 before T3``.
    """

    ok: bool
    arrival: Mapping[str, int] = field(default_factory=dict)
    departure: Mapping[str, int] = field(default_factory=dict)
    core: tuple[str, ...] = ()


def check_timing(travel_times: Mapping[str, Mapping[tuple[str, str], int]],
                 order: Mapping[str, Sequence[str]], deadlines: Mapping[str, int], *,
                 precedence: Sequence[tuple[str, str]] = (), handover: int = 0,
                 start: str = "@start", minimize_core: bool = True) -> TimingCheck:
    """Can every robot visit its tasks in ``order`` and meet the ``deadlines``?

    ``travel_times[r][(u, v)]`` is robot ``r``'s travel time from ``u`` (a
    task, or ``start`` for its initial position) to task ``v``;
    ``order[r]`` the tasks of robot ``r`` in visiting order; ``precedence``
    pairs ``(a, b)``: ``b`` may only be left for after ``a`` is reached;
    ``handover`` the time between reaching a task and leaving it.  A robot
    may wait before leaving.  Each constraint is tracked by name, so an
    infeasible timing comes with a (deletion-minimal) unsatisfiable core.
    """
    z3 = _z3mod()
    tasks = [t for seq in order.values() for t in seq]
    if len(set(tasks)) != len(tasks):
        raise McsynthError("a task appears twice in the robots' orders")
    known = set(tasks)
    for t in list(deadlines) + [x for p in precedence for x in p]:
        if t not in known:
            raise McsynthError(f'timing constraint names the task "{t}", which no robot visits; '
                               f"the tasks are: {', '.join(sorted(known)) or '(none)'}")
    arr = {t: z3.Int(f"arr_{t}") for t in tasks}
    dep = {t: z3.Int(f"dep_{t}") for t in tasks}
    named: dict[str, Any] = {}
    for r, seq in order.items():
        prev = start
        for t in seq:
            c = travel_times.get(r, {}).get((prev, t))
            if c is None:
                raise McsynthError(f"no travel time for robot {r} from {prev} to {t}")
            named[f"travel {r}: {prev} -> {t} = {int(c)}"] = arr[t] == dep[t] + int(c)
            if prev == start:
                named[f"start {r} at time 0 or later"] = dep[t] >= 0
            else:
                named[f"{r} leaves {t} after reaching {prev}"
                      + (f" + {handover}" if handover else "")] = dep[t] >= arr[prev] + handover
            prev = t
    for a, b in precedence:
        named[f"precedence {a} before {b}"] = dep[b] >= arr[a]
    for t, d in deadlines.items():
        named[f"deadline {t} <= {int(d)}"] = arr[t] <= int(d)
    s = z3.Optimize()
    flags: list[Any] = []
    label: dict[str, str] = {}
    for i, (name, c) in enumerate(named.items()):
        p = z3.Bool(f"c{i}")
        flags.append(p)
        label[str(p)] = name
        s.add(z3.Implies(p, c))
    if s.check(*flags) == z3.sat:
        # the earliest schedule among the feasible ones
        s.add(*flags)
        s.minimize(z3.Sum(*arr.values(), *dep.values()) if arr else z3.IntVal(0))
        s.check()
        m = s.model()
        return TimingCheck(True, {t: m.eval(a).as_long() for t, a in arr.items()},
                           {t: m.eval(d).as_long() for t, d in dep.items()})
    plain = z3.Solver()
    for p, c in zip(flags, named.values()):
        plain.add(z3.Implies(p, c))
    plain.check(*flags)
    core = list(plain.unsat_core())
    if minimize_core:
        i = 0
        while i < len(core):
            trial = core[:i] + core[i + 1:]
            if plain.check(*trial) == z3.unsat:
                core = trial
            else:
                i += 1
    return TimingCheck(False, core=tuple(label[str(p)] for p in core))
