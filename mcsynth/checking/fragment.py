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

from dataclasses import dataclass
from typing import Any, Literal, Mapping, Sequence, Union

import numpy as np

from mcsynth.errors import SpecError
from mcsynth.logic.ast import (
    TEMPORAL_OPS, Const, Formula, Name, Op, conj, neg, prime,
)
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import compile_formula, key

__all__ = [
    "Atom", "AtomKind", "BExpr", "BAtom", "BNot", "BAnd", "BOr", "BConst",
    "normalize", "beval", "beval3", "atom_truth", "holds_on_lasso", "cone",
    "always", "eventually", "recur", "persist", "holds_many",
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


def _push_x(f: Formula, memo: dict[int, tuple[Formula, bool]]) -> Formula:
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


def _has_x(f: Formula, memo: dict[int, tuple[Formula, bool]]) -> bool:
    if not isinstance(f, Op):
        return False
    hit = memo.get(id(f))
    if hit is not None and hit[0] is f:
        return hit[1]
    v = f.op == "X" or any(_has_x(a, memo) for a in f.args)
    memo[id(f)] = (f, v)
    return v


_XMEMO: dict[int, tuple[Formula, bool]] = {}


# Interning (by object identity, keeping the objects alive): the clauses of a
# module occur in many obligations, and hashing a formula tree is linear in
# its size; an atom is hashed structurally once, then found by identity.
_ATOMS_BY_ID: dict[tuple[str, int], tuple[Formula, "Atom"]] = {}
_ATOMS: dict["Atom", "Atom"] = {}
_NEG: dict[int, tuple[Formula, Formula]] = {}
_NAMES: dict[int, tuple[Formula, frozenset[str]]] = {}


def _interned(kind: AtomKind, body: Formula) -> "Atom":
    hit = _ATOMS_BY_ID.get((kind, id(body)))
    if hit is not None and hit[0] is body:
        return hit[1]
    a = Atom(kind, body)
    a = _ATOMS.setdefault(a, a)
    if len(_ATOMS_BY_ID) > 200000:
        _ATOMS_BY_ID.clear()
    _ATOMS_BY_ID[(kind, id(body))] = (body, a)
    return a


def _negated(f: Formula) -> Formula:
    hit = _NEG.get(id(f))
    if hit is not None and hit[0] is f:
        return hit[1]
    out = neg(f)
    if len(_NEG) > 200000:
        _NEG.clear()
    _NEG[id(f)] = (f, out)
    return out


def _names_of(f: Formula) -> frozenset[str]:
    hit = _NAMES.get(id(f))
    if hit is not None and hit[0] is f:
        return hit[1]
    from mcsynth.logic.ast import names
    out = frozenset(nm for nm, _ in names(f))
    if len(_NAMES) > 200000:
        _NAMES.clear()
    _NAMES[id(f)] = (f, out)
    return out


class _Normalizer:
    """Formula -> BExpr over *global* atom serials, memoized by node identity.

    One instance lives for the process (until :func:`_reset`): the clauses of
    a module recur in every obligation built from it, so each subformula is
    normalized once.  Entries keep their formula alive, so ids stay unique.
    """

    def __init__(self) -> None:
        self.atoms: list[Atom] = []
        self.serial: dict[int, int] = {}   # id(interned atom) -> serial
        self.tmemo: dict[int, tuple[Formula, bool]] = {}
        self.pmemo: dict[int, tuple[Formula, bool]] = {}
        self.done: dict[int, tuple[Formula, BExpr]] = {}
        self.xmemo: dict[int, tuple[Formula, bool]] = {}

    def size(self) -> int:
        return len(self.done) + len(self.tmemo) + len(self.pmemo)

    def temporal(self, f: Formula) -> bool:
        if not isinstance(f, Op):
            return False
        hit = self.tmemo.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        v = f.op in TEMPORAL_OPS or any(self.temporal(a) for a in f.args)
        self.tmemo[id(f)] = (f, v)
        return v

    def primed(self, f: Formula) -> bool:
        if isinstance(f, Name):
            return f.primed
        if not isinstance(f, Op):
            return False
        hit = self.pmemo.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        v = any(self.primed(a) for a in f.args)
        self.pmemo[id(f)] = (f, v)
        return v

    def atom(self, kind: AtomKind, body: Formula) -> BExpr:
        if isinstance(body, Const) and isinstance(body.value, bool):
            return BConst(body.value)
        a = _interned(kind, body)
        i = self.serial.get(id(a))
        if i is None:
            i = self.serial[id(a)] = len(self.atoms)
            self.atoms.append(a)
        return BAtom(i)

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
        if not self.temporal(f) or self.only_x(f):
            if self.primed(f) or self.temporal(f):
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

    def only_x(self, f: Formula) -> bool:
        """Temporal only through ``X`` (a next value written as an operator)?"""
        hit = self.xmemo.get(id(f))
        if hit is not None and hit[0] is f:
            return hit[1]
        v = not isinstance(f, Op) or (f.op not in TEMPORAL_OPS or f.op == "X") and all(
            self.only_x(a) for a in f.args)
        self.xmemo[id(f)] = (f, v)
        return v

    def run_g(self, body: Formula, whole: Formula) -> BExpr:
        if not self.temporal(body):
            return self.atom("always", body)
        if self.only_x(body):
            return self.atom("always", _push_x(body, _XMEMO))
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
            return BNot(self.atom("always", _negated(body)))
        if self.only_x(body):
            return BNot(self.atom("always", _negated(_push_x(body, _XMEMO))))
        if isinstance(body, Op):
            if body.op == "|":
                return BOr(tuple(self.run_f(a, whole) for a in body.args))
            if body.op == "F":
                return self.run_f(body.args[0], whole)
            if body.op == "G" and not self.temporal(body.args[0]):
                if self.primed(body.args[0]):
                    raise SpecError("outside the checkable fragment: next inside <>[]", whole.loc)
                return BNot(self.atom("recur", _negated(body.args[0])))
            if body.op == "G" and isinstance(body.args[0], Op) and body.args[0].op == "F":
                return self.run_g(body.args[0], whole)
        raise SpecError("outside the checkable fragment: <> over a temporal formula other "
                        "than [] p", whole.loc)


_NORM = _Normalizer()


def _reset() -> None:
    """Drop every memo (bounded memory in long processes)."""
    global _NORM
    _NORM = _Normalizer()
    _CACHE.clear()
    _XMEMO.clear()
    _ATOMS_BY_ID.clear()
    _ATOMS.clear()
    _NEG.clear()
    _NAMES.clear()


def _localize(e: BExpr, serial_atoms: list[Atom]) -> tuple[BExpr, tuple[Atom, ...]]:
    """Renumber the atoms of ``e`` 0.. in order of first occurrence."""
    local: dict[int, int] = {}
    atoms: list[Atom] = []
    memo: dict[int, BExpr] = {}

    def go(x: BExpr) -> BExpr:
        hit = memo.get(id(x))
        if hit is not None:
            return hit
        out: BExpr
        if isinstance(x, BConst):
            out = x
        elif isinstance(x, BAtom):
            i = local.get(x.index)
            if i is None:
                i = local[x.index] = len(atoms)
                atoms.append(serial_atoms[x.index])
            out = BAtom(i)
        elif isinstance(x, BNot):
            out = BNot(go(x.arg))
        elif isinstance(x, BAnd):
            out = BAnd(tuple(go(a) for a in x.args))
        else:
            out = BOr(tuple(go(a) for a in x.args))
        memo[id(x)] = out
        return out

    return go(e), tuple(atoms)


def normalize(f: Formula) -> tuple[BExpr, tuple[Atom, ...]]:
    """The Boolean structure of ``f`` over its temporal atoms (numbered 0..)."""
    hit = _CACHE.get(id(f))
    if hit is not None and hit[0] is f:
        return hit[1], hit[2]
    if _NORM.size() > 2_000_000:
        _reset()
    g = _NORM.run(f)
    e, atoms = _localize(g, _NORM.atoms)
    if len(_CACHE) > 100000:
        _CACHE.clear()
    _CACHE[id(f)] = (f, e, atoms)
    return e, atoms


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
    out: set[str] = set()
    for a in atoms:
        out |= _names_of(a.body)
    return out


def _encode_trace(trace: Sequence[Mapping[str, object]],
                  variables: Sequence[Variable]) -> np.ndarray:
    codes = np.zeros((len(trace), len(variables)), dtype=np.int64)
    for t, s in enumerate(trace):
        for i, v in enumerate(variables):
            val = s.get(v.name, v.domain.decode(v.domain.lo))
            codes[t, i] = v.domain.encode(val)  # type: ignore[arg-type]
    return codes


# compiled evaluators of (interned atom, variable declarations)
_COMPILED: dict[tuple[int, int], tuple[Atom, Any]] = {}
_VKEYS: dict[tuple[tuple[str, Any], ...], int] = {}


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
        # keyed by the declarations the atom reads, not by the whole variable
        # list: obligations over different contract unions share the evaluator
        read = _names_of(a.body)
        vkey = _VKEYS.setdefault(tuple(sorted((nm, vmap[nm].domain) for nm in read)),
                                 len(_VKEYS))
        hit = _COMPILED.get((id(a), vkey))
        if hit is None or hit[0] is not a:
            hit = (a, compile_formula(a.body, {nm: vmap[nm] for nm in read}))
            if len(_COMPILED) > 100000:
                _COMPILED.clear()
            _COMPILED[(id(a), vkey)] = hit
        fn = hit[1]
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


def holds_many(fs: Sequence[Formula], variables: Sequence[Variable],
               trace: Sequence[Mapping[str, object]], loop: int) -> list[bool]:
    """:func:`holds_on_lasso` of several formulas on one lasso, sharing the atoms' work."""
    codes = _encode_trace(trace, variables)
    parts = [normalize(f) for f in fs]
    index: dict[int, int] = {}
    uniq: list[Atom] = []
    for _, atoms in parts:
        for a in atoms:
            if id(a) not in index:
                index[id(a)] = len(uniq)
                uniq.append(a)
    truth = atom_truth(uniq, variables, codes, loop)
    return [beval(e, [truth[index[id(a)]] for a in atoms]) for e, atoms in parts]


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
