"""Game graphs by SAT (or SMT) successor enumeration, for the explicit fixpoint.

The explicit engine builds its :class:`~mcsynth.engines.game.Game` by
tabulating clauses over their variables; when the domains are too large to
tabulate, the same graph can be enumerated by a solver instead.  The
transition relations are encoded *once*, with symbolic current-state
variables: ``rho_e(s, x')`` on one solver and ``rho_s(s, x', y')`` on
another.  The successors of a concrete state are then all solutions under
assumptions that fix ``s`` (and ``x'``), projected onto the next-state
variables of the mover: each solution is blocked by a clause over the
projected variables only, guarded by an activation literal that is retired
when the state is done (incremental AllSAT with projection; cf. Lahiri,
Bryant and Cook, *A symbolic approach to predicate abstraction*, CAV 2003,
and the blocking-clause enumeration of McMillan, CAV 2002).  Only
valuations inside the declared domains and satisfying the safety clauses
enter the graph, so the result is exactly the ``Game`` that
:func:`mcsynth.engines.game.build_game` would build, state for state, and
:func:`mcsynth.engines.explicit.solve` runs on it unchanged.

The solver is any :class:`~mcsynth.engines.encoding.Encoder`: PySAT
(bit-blasted) for the ``sat`` engine, Z3 (integers kept as integers) for
``smt``.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np

from mcsynth.engines.base import Progress
from mcsynth.engines.backends import make_encoder
from mcsynth.engines.encoding import Encoder, Terms
from mcsynth.engines.codec import CODE_LIMIT, encode_cols, space_size
from mcsynth.engines.game import Game
from mcsynth.engines.support import Deadline
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import conj
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import key
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["SuccessorEnumerator", "build_game_sat"]

Codes = tuple[int, ...]


def _env(cur: Terms, nxt: Terms) -> dict[str, Any]:
    out = dict(cur)
    out.update({key(n, True): t for n, t in nxt.items()})
    return out


class SuccessorEnumerator:
    """All env moves of a state and all sys answers of a move, by projected AllSAT."""

    # retired activation literals pile up in a SAT solver; start afresh this often
    REBUILD_EVERY = 2000

    def __init__(self, spec: GR1Spec, backend: str = "sat") -> None:
        self.spec = spec
        self.backend = backend
        self.ins, self.outs = spec.inputs, spec.outputs
        self.vars = spec.variables
        self.calls = 0
        self._queries = 0
        self._build()

    def _build(self) -> None:
        spec, backend = self.spec, self.backend
        rho_e = conj([c.formula for c in spec.env_safety])
        rho_s = conj([c.formula for c in spec.sys_safety])
        e = self.env_enc = make_encoder(spec, backend)
        self.e_cur, _ = e.fresh(self.vars)
        self.e_xp, ok = e.fresh(self.ins)
        e.assert_under(e.true, e.and_([ok, e.formula(rho_e, _env(self.e_cur, self.e_xp))]))
        s = self.sys_enc = make_encoder(spec, backend)
        self.s_cur, _ = s.fresh(self.vars)
        self.s_xp, _ = s.fresh(self.ins)
        self.s_yp, ok = s.fresh(self.outs)
        nxt = dict(self.s_xp)
        nxt.update(self.s_yp)
        s.assert_under(s.true, s.and_([ok, s.formula(rho_s, _env(self.s_cur, nxt))]))

    def _fix(self, enc: Encoder, vs: Sequence[Variable], terms: Terms, codes: Codes) -> list[Any]:
        return [enc.equals(v, terms[v.name], int(c)) for v, c in zip(vs, codes)]

    def _enumerate(self, enc: Encoder, assume: list[Any], vs: Sequence[Variable],
                   terms: Terms) -> list[Codes]:
        guard = enc.begin()
        # the fixed current state is asserted inside the scope (Z3 simplifies with it)
        for lit in assume:
            enc.assert_clause(guard, [lit])
        out: list[Codes] = []
        while True:
            self.calls += 1
            if not enc.solve([guard]):
                break
            codes = tuple(enc.value(v, terms[v.name]) for v in vs)
            out.append(codes)
            if not vs:
                break
            enc.assert_clause(guard, [enc.not_(enc.equals(v, terms[v.name], c))
                                      for v, c in zip(vs, codes)])
        enc.end(guard)
        self._queries += 1
        if self.backend != "smt" and self._queries % self.REBUILD_EVERY == 0:
            self._build()
        return out

    def env_moves(self, state: Codes) -> list[Codes]:
        e = self.env_enc
        return self._enumerate(e, self._fix(e, self.vars, self.e_cur, state), self.ins, self.e_xp)

    def sys_answers(self, state: Codes, xnext: Codes) -> list[Codes]:
        s = self.sys_enc
        assume = (self._fix(s, self.vars, self.s_cur, state)
                  + self._fix(s, self.ins, self.s_xp, xnext))
        return self._enumerate(s, assume, self.outs, self.s_yp)


def _models(spec: GR1Spec, backend: str, clauses: Sequence[Clause], vs: Sequence[Variable]
            ) -> list[Codes]:
    """Valuations of ``vs`` (in their domains) extending to a model of ``clauses``."""
    enc = make_encoder(spec, backend)
    terms, ok = enc.fresh(spec.variables)
    enc.assert_under(enc.true, enc.and_([ok, enc.formula(conj([c.formula for c in clauses]),
                                                         dict(terms))]))
    guard = enc.begin()
    out: list[Codes] = []
    while enc.solve([guard]):
        codes = tuple(enc.value(v, terms[v.name]) for v in vs)
        out.append(codes)
        if not vs:
            break
        enc.assert_clause(guard, [enc.not_(enc.equals(v, terms[v.name], c))
                                  for v, c in zip(vs, codes)])
    return out


def _codes_of(vs: Sequence[Variable], rows: list[Codes], primed: bool = False) -> np.ndarray:
    if not vs:
        return np.zeros(len(rows), dtype=np.int64)
    arr = np.asarray(rows, dtype=np.int64).reshape(len(rows), len(vs))
    return encode_cols(vs, {key(v.name, primed): arr[:, i] for i, v in enumerate(vs)}, primed)


def build_game_sat(spec: GR1Spec, *, init_roots: str = "both", backend: str = "sat",
                   deadline: Deadline | None = None, progress: Progress | None = None) -> Game:
    """The reachable :class:`~mcsynth.engines.game.Game` of ``spec``, enumerated by a solver.

    ``init_roots`` is as in :func:`mcsynth.engines.game.build_game` (``both``,
    ``env``, ``sys``, ``all``).
    """
    t0 = time.perf_counter()
    deadline = deadline or Deadline(None)
    ins, outs, vs = spec.inputs, spec.outputs, spec.variables
    if not vs:
        raise McsynthError("the spec declares no variables")
    if space_size(vs) >= CODE_LIMIT:
        # the game's state codes are x * ysize + y in one int64: beyond that
        # they would wrap and the initial-state check would read garbage
        raise McsynthError(
            f"the {backend} engine encodes a state's inputs and outputs in 64 bits; this spec "
            f"has {space_size(ins)} input and {space_size(outs)} output valuations "
            f"(try --engine bdd)")
    init_clauses: tuple[Clause, ...] = {
        "both": tuple(spec.env_init) + tuple(spec.sys_init), "env": tuple(spec.env_init),
        "sys": tuple(spec.sys_init), "all": ()}[init_roots]
    roots_rows = _models(spec, backend, init_clauses, vs)
    env_x_rows = _models(spec, backend, spec.env_init, ins)
    env_x = np.unique(_codes_of(ins, env_x_rows)) if ins else \
        np.zeros(1 if env_x_rows else 0, dtype=np.int64)
    en = SuccessorEnumerator(spec, backend)
    ids: dict[Codes, int] = {}
    states: list[Codes] = []

    def sid(s: Codes) -> int:
        i = ids.get(s)
        if i is None:
            i = ids[s] = len(states)
            states.append(s)
        return i

    # discovery order: the sorted root codes first, as build_game does
    root_codes = _codes_of(vs, roots_rows)
    for r in np.argsort(root_codes, kind="stable"):
        sid(roots_rows[int(r)])
    roots = np.arange(len(states), dtype=np.int64)
    mv_count: list[int] = []
    mv_x: list[int] = []
    ans_count: list[int] = []
    ans_to: list[int] = []
    done = 0
    while done < len(states):
        deadline.check()
        s = states[done]
        moves = en.env_moves(s)
        moves.sort(key=lambda m: tuple(m))
        mv_count.append(len(moves))
        for x in moves:
            mv_x.append(int(_codes_of(ins, [x], True)[0]) if ins else 0)
            answers = en.sys_answers(s, x)
            answers.sort()
            ans_count.append(len(answers))
            for y in answers:
                ans_to.append(sid(x + y))
        done += 1
        if progress is not None and done % 256 == 0:
            progress(done, len(states), "game states (sat)")
    n = len(states)
    mv_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.asarray(mv_count, dtype=np.int64), out=mv_ptr[1:])
    ans_ptr = np.zeros(len(mv_x) + 1, dtype=np.int64)
    np.cumsum(np.asarray(ans_count, dtype=np.int64), out=ans_ptr[1:])
    codes = _codes_of(vs, states)
    t1 = time.perf_counter()
    stats = {
        "states": n, "env_moves": len(mv_x), "edges": len(ans_to),
        "construction_seconds": t1 - t0,
        "construction_states_per_second": n / max(t1 - t0, 1e-9),
        "initial_states": int(roots.shape[0]), "solver_calls": en.calls,
        "construction": f"{backend} successor enumeration",
    }
    return Game(spec, ins, outs, codes, mv_ptr, np.asarray(mv_x, dtype=np.int64), ans_ptr,
                np.asarray(ans_to, dtype=np.int64), roots, env_x, stats)
