"""The LTL fragment the contract checks decide, and its semantics on lassos.

Contracts built from GR(1) parts by the algebra of
:mod:`mcsynth.contracts` are Boolean combinations of three kinds of
temporal *atoms* over finite-domain variables:

* ``init p``  -- ``p`` holds in the first state (``p`` propositional);
* ``G s``     -- ``s`` holds on every step (``s`` may read next values);
* ``GF p``    -- ``p`` holds infinitely often;

and, through negation, ``F !s`` and ``FG !p``.  :func:`normalize` maps a
formula of the AST (temporal operators ``G``, ``F``, ``X``; primes) onto a
:class:`BExpr` over :class:`Atom` s, rejecting what lies outside with a
:class:`~mcsynth.errors.SpecError`.  Both model checkers
(:mod:`~mcsynth.checking.lasso`, :mod:`~mcsynth.checking.bmc`) search for a
lasso -- a finite prefix and a loop repeated forever -- that satisfies a
BExpr; :func:`holds_on_lasso` evaluates a formula on a lasso directly from
the valuations, so that every witness and counterexample can be replayed
without trusting the checker that produced it (the ultimately periodic
words of Sistla and Clarke, J. ACM 1985, suffice for this fragment).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal, Mapping, Sequence, Union

import numpy as np

from mcsynth.errors import SpecError
from mcsynth.logic.ast import (
    FALSE, TEMPORAL_OPS, TRUE, Const, Formula, Name, Op, conj, neg, prime,
)
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key

__all__ = [
    "Atom", "AtomKind", "BExpr", "BAtom", "BNot", "BAnd", "BOr", "BConst",
    "normalize", "beval", "beval3", "atom_truth", "holds_on_lasso", "cone",
    "always", "eventually", "recur", "persist",
]

AtomKind = Literal["init", "always", "recur"]


@dataclass(frozen=True)
class Atom:
    """``init p``, ``G s`` or ``GF p`` (see module docstring)."""

    kind: AtomKind
    body: Formula


@dataclass(frozen=True)
class BConst:
    value: bool


@dataclass(frozen=True)
class BAtom:
    index: int


@dataclass(frozen=True)
class BNot:
    arg: "BExpr"


@dataclass(frozen=True)
class BAnd:
    args: tuple["BExpr", ...]


@dataclass(frozen=True)
class BOr:
    args: tuple["BExpr", ...]


BExpr = Union[BConst, BAtom, BNot, BAnd, BOr]


def always(f: Formula) -> Formula:
    return Op("G", (f,))


def eventually(f: Formula) -> Formula:
    return Op("F", (f,))


def recur(f: Formula) -> Formula:
    return Op("G", (Op("F", (f,)),))


def persist(f: Formula) -> Formula:
    return Op("F", (Op("G", (f,)),))


def _has_prime(f: Formula, memo: dict[int, bool] | None = None) -> bool:
    if isinstance(f, Name):
        return f.primed
    if not isinstance(f, Op):
        return False
    if memo is None:
        return any(_has_prime(a) for a in f.args)
    k = id(f)
    v = memo.get(k)
    if v is None:
        v = any(_has_prime(a, memo) for a in f.args)
        memo[k] = v
    return v


def has_temporal(f: Formula, memo: dict[int, bool] | None = None) -> bool:
    """Is there a temporal operator in ``f``?  ``memo`` (by node id) keeps it linear."""
    if not isinstance(f, Op):
        return False
    if memo is None:
        return f.op in TEMPORAL_OPS or any(has_temporal(a) for a in f.args)
    k = id(f)
    v = memo.get(k)
    if v is None:
        v = f.op in TEMPORAL_OPS or any(has_temporal(a, memo) for a in f.args)
        memo[k] = v
    return v


def _push_x(f: Formula, memo: dict[int, bool]) -> Formula:
    """``X`` applied to temporal-free subformulas becomes primes."""
    if isinstance(f, (Const, Name)):
        return f
    if not _has_x(f, memo):
        return f
    if f.op == "X" and not has_temporal(f.args[0]):
        try:
            return prime(f.args[0])
        except ValueError as e:
            raise SpecError(f"outside the checkable fragment: {e}", f.loc) from None
    return Op(f.op, tuple(_push_x(a, memo) for a in f.args), f.loc)


def _has_x(f: Formula, memo: dict[int, bool]) -> bool:
    if not isinstance(f, Op):
        return False
    k = id(f)
    v = memo.get(k)
    if v is None:
        v = f.op == "X" or any(_has_x(a, memo) for a in f.args)
        memo[k] = v
    return v


class _Normalizer:
    def __init__(self) -> None:
        self.atoms: list[Atom] = []
        self.index: dict[Atom, int] = {}
        self.tmemo: dict[int, bool] = {}
        self.pmemo: dict[int, bool] = {}
        # formulas are shared between the parts of an obligation: one result per node
        self.done: dict[int, tuple[Formula, BExpr]] = {}

    def temporal(self, f: Formula) -> bool:
        return has_temporal(f, self.tmemo)

    def primed(self, f: Formula) -> bool:
        return _has_prime(f, self.pmemo)

    def atom(self, kind: AtomKind, body: Formula) -> BExpr:
        if body == TRUE:
            return BConst(True)
        if body == FALSE and kind != "recur":
            return BConst(False)
        if body == FALSE:
            return BConst(False)
        a = Atom(kind, body)
        if a not in self.index:
            self.index[a] = len(self.atoms)
            self.atoms.append(a)
        return BAtom(self.index[a])

    def run(self, f: Formula) -> BExpr:
        hit = self.done.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        out = self._run(f)
        self.done[id(f)] = (f, out)
        return out

    def _run(self, f: Formula) -> BExpr:
        if isinstance(f, Const):
            if isinstance(f.value, bool):
                return BConst(f.value)
            raise SpecError("expected a Boolean formula", f.loc)
        if not self.temporal(f):
            if self.primed(f):
                raise SpecError("outside the checkable fragment: a next value outside []",
                                f.loc)
            return self.atom("init", f)
        assert isinstance(f, Op)
        op, args = f.op, f.args
        if op == "!":
            return BNot(self.run(args[0]))
        if op == "&":
            return BAnd(tuple(self.run(a) for a in args))
        if op == "|":
            return BOr(tuple(self.run(a) for a in args))
        if op == "->":
            return BOr((BNot(self.run(args[0])), self.run(args[1])))
        if op in ("<->", "^"):
            a, b = self.run(args[0]), self.run(args[1])
            same = BOr((BAnd((a, b)), BAnd((BNot(a), BNot(b)))))
            return same if op == "<->" else BNot(same)
        if op == "G":
            return self.run_g(args[0], f)
        if op == "F":
            return self.run_f(args[0], f)
        raise SpecError(
            f"outside the checkable fragment: {op} (contracts combine init, [] and []<> parts)",
            f.loc)

    def run_g(self, body: Formula, whole: Formula) -> BExpr:
        if not self.temporal(body):
            return self.atom("always", body)
        if isinstance(body, Op):
            if body.op == "&":
                return BAnd(tuple(self.run_g(a, whole) for a in body.args))
            if body.op == "G":
                return self.run_g(body.args[0], whole)
            if body.op == "F" and not self.temporal(body.args[0]):
                if self.primed(body.args[0]):
                    raise SpecError("outside the checkable fragment: next inside []<>", whole.loc)
                return self.atom("recur", body.args[0])
            if body.op == "F" and isinstance(body.args[0], Op) and body.args[0].op == "G":
                return self.run_g(Op("F", (body.args[0].args[0],)), whole)
        raise SpecError("outside the checkable fragment: [] over a temporal formula other "
                        "than <> p", whole.loc)

    def run_f(self, body: Formula, whole: Formula) -> BExpr:
        # F s == !G !s ; F G p == !GF !p ; F(a | b) == F a | F b
        if not self.temporal(body):
            return BNot(self.atom("always", neg(body)))
        if isinstance(body, Op):
            if body.op == "|":
                return BOr(tuple(self.run_f(a, whole) for a in body.args))
            if body.op == "F":
                return self.run_f(body.args[0], whole)
            if body.op == "G" and not self.temporal(body.args[0]):
                if self.primed(body.args[0]):
                    raise SpecError("outside the checkable fragment: next inside <>[]", whole.loc)
                return BNot(self.atom("recur", neg(body.args[0])))
            if body.op == "G" and isinstance(body.args[0], Op) and body.args[0].op == "F":
                return self.run_g(body.args[0], whole)
        raise SpecError("outside the checkable fragment: <> over a temporal formula other "
                        "than [] p", whole.loc)


def normalize(f: Formula) -> tuple[BExpr, tuple[Atom, ...]]:
    """The Boolean structure of ``f`` over its temporal atoms."""
    hit = _CACHE.get(id(f))
    if hit is not None and hit[0] is f:
        return hit[1], hit[2]
    n = _Normalizer()
    e = n.run(_push_x(f, {}))
    out = (e, tuple(n.atoms))
    if len(_CACHE) > 256:
        _CACHE.clear()
    _CACHE[id(f)] = (f, out[0], out[1])
    return out


# normalize(f) by object identity: one obligation asks it of the same
# formula from several checkers (the entry keeps ``f`` alive, so ids are not reused)
_CACHE: dict[int, tuple[Formula, BExpr, tuple[Atom, ...]]] = {}


def beval(e: BExpr, truth: Sequence[bool]) -> bool:
    """Value of ``e`` when atom ``i`` has value ``truth[i]``."""
    if isinstance(e, BConst):
        return e.value
    if isinstance(e, BAtom):
        return bool(truth[e.index])
    if isinstance(e, BNot):
        return not beval(e.arg, truth)
    if isinstance(e, BAnd):
        return all(beval(a, truth) for a in e.args)
    return any(beval(a, truth) for a in e.args)


def beval3(e: BExpr, truth: Mapping[int, bool]) -> bool | None:
    """Kleene value of ``e`` under a partial assignment (``None``: undetermined)."""
    if isinstance(e, BConst):
        return e.value
    if isinstance(e, BAtom):
        return truth.get(e.index)
    if isinstance(e, BNot):
        v = beval3(e.arg, truth)
        return None if v is None else not v
    vals = [beval3(a, truth) for a in e.args]
    if isinstance(e, BAnd):
        if any(v is False for v in vals):
            return False
        return True if all(v is True for v in vals) else None
    if any(v is True for v in vals):
        return True
    return False if all(v is False for v in vals) else None


def cone(atoms: Sequence[Atom]) -> set[str]:
    """Names of the variables the atoms read."""
    from mcsynth.logic.ast import names
    out: set[str] = set()
    for a in atoms:
        out |= {nm for nm, _ in names(a.body)}
    return out


def _encode_trace(trace: Sequence[Mapping[str, object]], variables: Sequence[Variable]) -> np.ndarray:
    codes = np.zeros((len(trace), len(variables)), dtype=np.int64)
    for t, s in enumerate(trace):
        for i, v in enumerate(variables):
            val = s.get(v.name, v.domain.decode(v.domain.lo))
            codes[t, i] = v.domain.encode(val)  # type: ignore[arg-type]
    return codes


def atom_truth(atoms: Sequence[Atom], variables: Sequence[Variable], codes: np.ndarray,
               loop: int) -> list[bool]:
    """Truth of each atom on the lasso ``codes[:loop] (codes[loop:])^omega``."""
    k = codes.shape[0]
    if k == 0 or not 0 <= loop < k:
        raise ValueError("a lasso needs at least one state and a loop start inside it")
    vmap = {v.name: v for v in variables}
    nxt = np.concatenate([np.arange(1, k), [loop]])
    cur_a = {v.name: codes[:, i] for i, v in enumerate(variables)}
    step_a = dict(cur_a)
    step_a.update({key(v.name, True): codes[nxt, i] for i, v in enumerate(variables)})
    out: list[bool] = []
    for a in atoms:
        fn = compile_formula(a.body, vmap)
        if a.kind == "init":
            val = np.broadcast_to(np.asarray(fn(cur_a), dtype=bool), (k,))
            out.append(bool(val[0]))
        elif a.kind == "always":
            val = np.broadcast_to(np.asarray(fn(step_a), dtype=bool), (k,))
            out.append(bool(val.all()))
        else:
            val = np.broadcast_to(np.asarray(fn(cur_a), dtype=bool), (k,))
            out.append(bool(val[loop:].any()))
    return out


def holds_on_lasso(f: Formula, variables: Sequence[Variable],
                   trace: Sequence[Mapping[str, object]], loop: int) -> bool:
    """Does the infinite word ``trace[:loop] trace[loop:]^omega`` satisfy ``f``?

    ``trace`` holds user-level values by variable name (missing names take
    their domain's first value).
    """
    e, atoms = normalize(f)
    codes = _encode_trace(trace, variables)
    return beval(e, atom_truth(atoms, variables, codes, loop))


def conj_formulas(parts: Sequence[Formula]) -> Formula:
    return conj(list(parts))
