"""Clauses split into guarded pieces, and the keys a formula reads.

A clause ``G -> H`` whose guard ``G`` reads only values already known (the
current state, or every value when whole edges are checked) constrains
nothing where ``G`` is false.  Families such as ``pos = p & cmd = c ->
pos' = q`` have thousands of members of which one or two hold at any state,
so the model check splits each clause into conjunctive *pieces* (guard,
body) and evaluates a body only on the rows where its guard holds
(:mod:`mcsynth.strategy.guarded`).  This module owns the split: what a piece
is, which keys a formula reads, and when a guard is a conjunction of
``variable = constant`` (so that rows can be matched by a sorted join).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

from mcsynth.logic.ast import Const, Formula, Name, Op, conj
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import key
from mcsynth.logic.spec import Clause

__all__ = ["Piece", "formula_keys", "forget_keys", "equalities", "clause_pieces"]


@dataclass(frozen=True)
class Piece:
    """A conjunctive piece of a clause: its guard (where it applies) and its body."""

    guard: Formula | None                          # None: holds everywhere
    eqs: tuple[tuple[str, int], ...] | None        # guard as ``key = code`` conjunction
    body: Formula
    reads: frozenset[str]                          # assignment keys the body reads
    guard_reads: frozenset[str]                    # assignment keys the guard reads
    # with ``eqs``: the guard's other conjuncts (None: ``eqs`` is the whole guard),
    # evaluated only on the rows the equalities select
    rest: Formula | None = None


# keys read by a formula, remembered during one verify() call (its clauses are split
# more than once); each entry holds its formula, so the id stays that formula's
_KEYS_SEEN: dict[int, tuple[Formula, frozenset[str]]] = {}


def formula_keys(f: Formula) -> frozenset[str]:
    """The keys (``x``, ``x'``) that ``f`` reads; remembered until :func:`forget_keys`."""
    hit = _KEYS_SEEN.get(id(f))
    if hit is not None and hit[0] is f:
        return hit[1]
    out = frozenset(_walk_keys(f))
    if len(_KEYS_SEEN) < 1 << 16:
        _KEYS_SEEN[id(f)] = (f, out)
    return out


def forget_keys() -> None:
    """Drop the remembered keys: called when a check ends, so no formula outlives it here."""
    _KEYS_SEEN.clear()


def _walk_keys(f: Formula) -> set[str]:
    # plain recursion: thousands of small clauses make a generator walk the hot spot
    if isinstance(f, Name):
        return {key(f.name, f.primed)}
    if isinstance(f, Op):
        out: set[str] = set()
        for x in f.args:
            out |= _walk_keys(x)
        return out
    return set()


def equalities(f: Formula, vmap: Mapping[str, Variable]) -> tuple[tuple[str, int], ...] | None:
    """``f`` as a conjunction of ``variable = constant`` (codes), else None."""
    parts = f.args if isinstance(f, Op) and f.op == "&" else (f,)
    out: dict[str, int] = {}
    for p in parts:
        nm: Name | None = None
        val: Any = None
        if isinstance(p, Name):
            nm, val = p, True
        elif isinstance(p, Op) and p.op == "!" and isinstance(p.args[0], Name):
            nm, val = p.args[0], False
        elif isinstance(p, Op) and p.op == "=":
            a, b = p.args
            if isinstance(a, Name) and isinstance(b, Const):
                nm, val = a, b.value
            elif isinstance(b, Name) and isinstance(a, Const):
                nm, val = b, a.value
        if nm is None or nm.name not in vmap:
            return None
        dom = vmap[nm.name].domain
        try:
            code = dom.encode(val)
        except Exception:  # noqa: BLE001 - a constant of another type: not this fast path
            return None
        k = key(nm.name, nm.primed)
        if out.get(k, code) != code:
            return None
        out[k] = code
    return tuple(sorted(out.items()))


_Split = tuple[list[Formula], frozenset[str], Formula, frozenset[str]]


def _split(f: Formula, known: Callable[[str], bool]) -> list[_Split]:
    """Conjunctive pieces ``(guards, their keys, body, its keys)`` of ``f``.

    Each guard reads known keys only.
    """
    if isinstance(f, Op) and f.op == "&":
        return [p for a in f.args for p in _split(a, known)]
    if isinstance(f, Op) and f.op == "->":
        lhs, rhs = f.args
        parts = lhs.args if isinstance(lhs, Op) and lhs.op == "&" else (lhs,)
        pkeys = [formula_keys(p) for p in parts]
        mine = [all(known(k) for k in ks) for ks in pkeys]
        if any(mine):
            fixed = [p for p, m in zip(parts, mine) if m]
            fkeys = frozenset().union(*(ks for ks, m in zip(pkeys, mine) if m))
            rest = [p for p, m in zip(parts, mine) if not m]
            body = rhs if not rest else Op("->", (conj(rest), rhs))
            return [(fixed + g, fkeys | gk, b, bk) for g, gk, b, bk in _split(body, known)]
    return [([], frozenset(), f, frozenset(formula_keys(f)))]


def clause_pieces(clauses: Sequence[Clause], vmap: Mapping[str, Variable],
                  known: Callable[[str], bool]) -> list[Piece]:
    """The guarded pieces of ``clauses``, guards reading ``known`` keys only."""
    out = []
    for c in clauses:
        for guards, greads, body, reads in _split(c.formula, known):
            g = conj(guards) if guards else None
            eqs = equalities(g, vmap) if g is not None else None
            rest: Formula | None = None
            if eqs is None and g is not None and isinstance(g, Op) and g.op == "&":
                # ``x = c & y = d & <other>``: join on the equalities, then test the rest
                eq_parts = [q for q in g.args if equalities(q, vmap) is not None]
                others = [q for q in g.args if equalities(q, vmap) is None]
                if eq_parts:
                    eqs = equalities(conj(eq_parts), vmap)
                    rest = conj(others) if eqs is not None else None
            out.append(Piece(g, eqs, body, reads, greads, rest))
    return out
