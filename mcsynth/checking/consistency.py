"""Consistency of a GR(1) contract (realizability of A -> G) within a time budget.

``check consistent C`` asks whether some strategy of the system wins the
GR(1) game of C.  The explicit engine enumerates the game; on the
decomposed contracts of Spellini et al. (CODES+ISSS 2019, section 4) the
environment and mission contracts C_E and C_M read the positions of every
robot, and their joint moves are too many to enumerate (``JoinTooLarge``).
:func:`decide_consistency` answers such contracts in two ways, in order,
sharing one time budget:

1. **An exactly equivalent smaller game** (:func:`collapse_values`).  A
   variable every clause reads only through ``v = c`` / ``v != c`` with
   constants ``c`` from a set M (and never in arithmetic, in an order
   comparison or against another variable) cannot tell apart the values
   outside M.  Those values are merged into one, and the variable gets the
   domain ``0..|M|`` (``|M|`` standing for "any other value").  Every
   state of the original game maps to one of the quotient with the same
   clause truth values, and the map is onto and respects moves: the two
   games are bisimilar, so one is realizable iff the other is (the quotient
   of a game by an equivalence that respects its transition relation and
   winning condition; Henzinger, Majumdar and Raskin, *A classification of
   symbolic transition systems*, ACM TOCL 2005).  The mission contract
   compares positions only with target and start cells, so a 25-cell
   position becomes a handful of values.
2. **A portfolio of engines**: the explicit engine when the (reduced) game
   is small enough to enumerate, then the BDD engine (symbolic fixpoint,
   ``dd``) with what is left of the budget.

The answer is UNKNOWN only when every engine ran out of budget or gave up;
its reason names what each tried.  The verdict is the engine's, on the
original spec when no reduction applied; a counterstrategy of the reduced
game is reported as such (its values are codes of the quotient).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.ast import CMP_OPS, Const, Formula, Name, Op
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["Collapse", "collapse_values", "decide_consistency", "ConsistencyResult",
           "DEFAULT_BUDGET", "EXPLICIT_JOINT_LIMIT"]

#: seconds ``check consistent`` spends on one contract when no --timeout is given
DEFAULT_BUDGET = 60.0
#: joint valuations (inputs x outputs of the reduced spec) above which the
#: explicit engine is not tried: its game join would not fit in memory
EXPLICIT_JOINT_LIMIT = 1 << 24

_SECTIONS = ("env_init", "sys_init", "env_safety", "sys_safety", "env_justice", "sys_justice")


@dataclass(frozen=True)
class Collapse:
    """The quotient spec and, per collapsed variable, its old values by new code."""

    spec: GR1Spec
    values: dict[str, tuple[int | str | None, ...]]   # None: "any other value"

    @property
    def factor(self) -> float:
        """How many times fewer joint valuations the quotient has."""
        f = 1.0
        for name, vals in self.values.items():
            f *= self.spec_sizes[name] / len(vals)
        return f

    spec_sizes: dict[str, int] = field(default_factory=dict)


def _scan(spec: GR1Spec) -> tuple[dict[str, set[int | str]], set[str]]:
    """Constants each variable is compared with, and the variables read otherwise."""
    consts: dict[str, set[int | str]] = {v.name: set() for v in spec.variables}
    other: set[str] = set()
    seen: set[int] = set()
    stack: list[Formula] = [c.formula for sec in _SECTIONS
                            for c in spec.section(sec)]  # type: ignore[arg-type]
    while stack:
        f = stack.pop()
        if isinstance(f, Name):
            other.add(f.name)
            continue
        if not isinstance(f, Op) or id(f) in seen:
            continue
        seen.add(id(f))
        if f.op in ("=", "!=") and len(f.args) == 2:
            a, b = f.args
            if isinstance(b, Name) and isinstance(a, Const):
                a, b = b, a
            if isinstance(a, Name) and isinstance(b, Const) and not isinstance(b.value, bool):
                consts[a.name].add(b.value)
                continue
        # anything else (order, arithmetic, a variable against a variable, a
        # Boolean used as a proposition) reads every value of the names below
        stack.extend(f.args)
    return consts, other


def collapse_values(spec: GR1Spec) -> Collapse | None:
    """The quotient of ``spec`` by indistinguishable values (module docstring), or None.

    Only non-Boolean variables read exclusively through ``= const`` /
    ``!= const`` are collapsed; None when no variable loses a value.
    """
    consts, other = _scan(spec)
    plan: dict[str, tuple[int | str | None, ...]] = {}
    codes: dict[str, dict[int | str, int]] = {}
    for v in spec.variables:
        d = v.domain
        if d.is_bool or v.name in other:
            continue
        used = consts[v.name]
        legal = [d.decode(c) for c in d.codes()]
        if not all(c in legal for c in used):
            continue
        kept = [c for c in legal if c in used]
        if len(kept) + 1 >= d.size:
            continue
        plan[v.name] = tuple(kept) + (None,)
        codes[v.name] = {c: i for i, c in enumerate(kept)}
    if not plan:
        return None
    memo: dict[int, tuple[Formula, Formula]] = {}

    def rw(f: Formula) -> Formula:
        if not isinstance(f, Op):
            return f
        hit = memo.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        out: Formula
        if f.op in ("=", "!=") and len(f.args) == 2 and (
                (isinstance(f.args[0], Name) and f.args[0].name in plan
                 and isinstance(f.args[1], Const))
                or (isinstance(f.args[1], Name) and f.args[1].name in plan
                    and isinstance(f.args[0], Const))):
            n, c = (f.args if isinstance(f.args[0], Name) else f.args[::-1])
            assert isinstance(n, Name) and isinstance(c, Const)
            out = Op(f.op, (n, Const(codes[n.name][c.value], c.loc)), f.loc)
        else:
            args = tuple(rw(a) for a in f.args)
            out = f if all(a is b for a, b in zip(args, f.args)) else Op(f.op, args, f.loc)
        memo[id(f)] = (f, out)
        return out

    variables = tuple(
        Variable(v.name, Domain.int_range(0, len(plan[v.name]) - 1), v.owner, v.loc)
        if v.name in plan else v for v in spec.variables)
    sections = {sec: tuple(Clause(rw(c.formula), c.loc, c.name)
                           for c in spec.section(sec))  # type: ignore[arg-type]
                for sec in _SECTIONS}
    reduced = GR1Spec(variables, name=spec.name, **sections)  # type: ignore[arg-type]
    return Collapse(reduced, plan, {v.name: v.domain.size for v in spec.variables})


@dataclass(frozen=True)
class ConsistencyResult:
    """The engines' answer: an engine :class:`~mcsynth.engines.base.Result` and what was tried."""

    result: Any
    tried: tuple[str, ...]
    reduced: Collapse | None = None
    seconds: float = 0.0


def _joint(spec: GR1Spec) -> int:
    n = 1
    for v in spec.variables:
        n *= v.domain.size
    return n


def _run(engine_name: str, spec: GR1Spec, timeout: float | None) -> Any:
    from mcsynth.engines import get_engine
    from mcsynth.engines.base import Result, Status
    engine = get_engine(engine_name)
    try:
        return engine.synthesize(spec, strategy=False, timeout=timeout)
    except TimeoutExpired as e:
        return Result(Status.UNKNOWN, engine.name, reason=e.message)
    except McsynthError:
        raise
    except Exception as e:  # noqa: BLE001 - an engine's limit must not hide the others
        return Result(Status.UNKNOWN, engine.name,
                      reason=f"{engine.name} gave up: {type(e).__name__}: {e}")


def decide_consistency(spec: GR1Spec, *, engine: str | None = None,
                       budget: float | None = None,
                       progress: Callable[[str], None] | None = None) -> ConsistencyResult:
    """Realizability of ``spec`` within ``budget`` seconds (see module docstring).

    ``engine``: use that engine alone (on the reduced game when there is
    one).  Otherwise explicit (when the game is small enough), then bdd.
    """
    from mcsynth.engines import available_engines
    from mcsynth.engines.base import Result, Status
    t0 = time.monotonic()
    total = DEFAULT_BUDGET if budget is None else budget
    red = collapse_values(spec)
    game = red.spec if red is not None else spec
    have = available_engines()
    if engine is not None:
        order = [engine]
    else:
        order = [e for e in ("explicit", "bdd") if e in have]
        if "explicit" in order and _joint(game) > EXPLICIT_JOINT_LIMIT:
            order.remove("explicit")
        if not order:
            order = list(have[:1])
    tried: list[str] = []
    res: Any = None
    for name in order:
        left = total - (time.monotonic() - t0)
        if left <= 0:
            break
        if progress is not None:
            progress(name)
        res = _run(name, game, left)
        why = f": {res.reason}" if res.reason else ""
        tried.append(f"{name}{' on the reduced game' if red is not None else ''}"
                     f" -> {res.status.value}{why}")
        if res.status != Status.UNKNOWN:
            break
    if res is None:
        res = Result(Status.UNKNOWN, order[0] if order else "none",
                     reason=f"no engine could start within {total:g} s")
    elif res.status == Status.UNKNOWN:
        skipped = [e for e in ("explicit",) if e in have and e not in order]
        note = (f" (explicit not tried: {_joint(game):.3g} joint valuations)"
                if skipped else "")
        res = Result(Status.UNKNOWN, res.engine,
                     reason=f"no verdict within the budget of {total:g} s: "
                     + "; ".join(tried) + note, stats=dict(res.stats))
    return ConsistencyResult(res, tuple(tried), red, time.monotonic() - t0)
