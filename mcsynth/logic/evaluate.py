"""Vectorized evaluation of formulas on numpy arrays of encoded values.

:func:`compile_formula` turns a resolved formula into a function from an
assignment -- a mapping from ``"x"`` (current) and ``"x'"`` (next) to
integer arrays of encoded values (see :mod:`mcsynth.logic.domains`) -- to
an array of results.  Engines evaluate whole batches of states at once
this way, never one state at a time in Python.  Scalars (Python ints)
are accepted as values too, so the same code evaluates a single state.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import Domain, Variable

__all__ = ["compile_formula", "evaluate", "Assignment", "key"]

Assignment = Mapping[str, Any]
Evaluator = Callable[[Assignment], Any]


def key(name: str, primed: bool = False) -> str:
    """The assignment key of a variable: ``x`` or ``x'``."""
    return name + "'" if primed else name


def evaluate(f: Formula, values: Assignment, variables: Mapping[str, Variable]) -> Any:
    """Evaluate ``f`` once (see :func:`compile_formula`)."""
    return compile_formula(f, variables)(values)


def compile_formula(f: Formula, variables: Mapping[str, Variable]) -> Evaluator:
    """Compile a type-checked formula into a vectorized evaluator.

    Boolean results are numpy bool arrays (or Python bools for scalar
    input); integer results are int64 arrays.
    """
    return _compile(f, variables)


def _constant(c: Any) -> Evaluator:
    return lambda a: c


def _lookup(k: str) -> Evaluator:
    return lambda a: a[k]


def _apply2(fn: Any, l: Evaluator, r: Evaluator) -> Evaluator:
    return lambda a: fn(l(a), r(a))


def _name_and_constant(x: Formula, y: Formula, variables: Mapping[str, Variable],
                       dom: Domain | None) -> tuple[str, Any, bool] | None:
    """``(key, constant, name first)`` when one side is a variable and the other a
    constant, the constant encoded exactly as :func:`_compile` would."""
    if isinstance(x, Name) and isinstance(y, Const):
        return key(x.name, x.primed), _compile(y, variables, dom)({}), True
    if isinstance(y, Name) and isinstance(x, Const):
        return key(y.name, y.primed), _compile(x, variables, dom)({}), False
    return None


def _enum_domain(f: Formula, variables: Mapping[str, Variable]) -> Domain | None:
    if isinstance(f, Name):
        v = variables.get(f.name)
        if v is not None and v.domain.is_enum:
            return v.domain
    if isinstance(f, Op) and f.op == "ite":
        return _enum_domain(f.args[1], variables) or _enum_domain(f.args[2], variables)
    return None


def _compile(f: Formula, variables: Mapping[str, Variable],
             enum_ctx: Domain | None = None) -> Evaluator:
    if isinstance(f, Const):
        v = f.value
        if isinstance(v, str):
            if enum_ctx is None:
                # literal compared with a literal: any consistent code works
                code = hash(v) & 0x7FFFFFFF
            else:
                code = enum_ctx.values.index(v)
            return _constant(code)
        return _constant(bool(v) if isinstance(v, bool) else int(v))
    if isinstance(f, Name):
        return _lookup(key(f.name, f.primed))
    op = f.op
    if op in ("=", "!="):
        dom = _enum_domain(f.args[0], variables) or _enum_domain(f.args[1], variables)
        cmp = np.equal if op == "=" else np.not_equal
        leaf = _name_and_constant(f.args[0], f.args[1], variables, dom)
        if leaf is not None:
            # ``x = c``, the commonest node: one call instead of three
            k, c, name_first = leaf
            if name_first:
                return lambda a: cmp(a[k], c)
            return lambda a: cmp(c, a[k])
        l = _compile(f.args[0], variables, dom)
        r = _compile(f.args[1], variables, dom)
        return lambda a: cmp(l(a), r(a))
    if op == "ite":
        dom = enum_ctx or _enum_domain(f, variables)
        cond, then, other = (_compile(x, variables, dom) for x in f.args)
        return lambda a: np.where(cond(a), then(a), other(a))
    if op == "!" and isinstance(f.args[0], Name):
        k = key(f.args[0].name, f.args[0].primed)
        return lambda a: np.logical_not(a[k])
    subs = [_compile(x, variables, enum_ctx) for x in f.args]
    if op == "!":
        (s,) = subs
        return lambda a: np.logical_not(s(a))
    if op == "&":
        def _and(a: Assignment) -> Any:
            out = subs[0](a)
            for s in subs[1:]:
                out = np.logical_and(out, s(a))
            return out
        return _and
    if op == "|":
        def _or(a: Assignment) -> Any:
            out = subs[0](a)
            for s in subs[1:]:
                out = np.logical_or(out, s(a))
            return out
        return _or
    if op == "->":
        l, r = subs
        return lambda a: np.logical_or(np.logical_not(l(a)), r(a))
    if op == "<->":
        l, r = subs
        return lambda a: np.equal(np.asarray(l(a), dtype=bool), np.asarray(r(a), dtype=bool))
    if op == "^":
        l, r = subs
        return lambda a: np.not_equal(np.asarray(l(a), dtype=bool), np.asarray(r(a), dtype=bool))
    binary = {
        "<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal,
        "+": np.add, "-": np.subtract, "*": np.multiply,
        "/": np.floor_divide, "%": np.mod,
    }
    if op in binary:
        fn = binary[op]
        l, r = subs
        if op in ("/", "%"):
            def _safe(a: Assignment, fn: Any = fn) -> Any:
                num, den = np.asarray(l(a), dtype=np.int64), np.asarray(r(a), dtype=np.int64)
                safe = np.where(den == 0, 1, den)
                return np.where(den == 0, 0, fn(num, safe))
            return _safe
        return _apply2(fn, l, r)
    if op == "neg":
        (s,) = subs
        return lambda a: np.negative(s(a))
    raise ValueError(f"cannot evaluate temporal operator {op!r}: classify the clause first")
