"""Listing the models of BDDs in bulk: cubes expanded by numpy into packed keys.

A strategy's reachable part has millions of transitions when an input has
hundreds of values; listing them one assignment at a time (a Python dict
per model) costs minutes.  Here the BDD's *cubes* (its paths to true, two
integer operations per step) are listed instead, grouped by the bits they
fix, and each group's don't-care bits are expanded with numpy at once: a
model becomes a row of 62-bit words that pack the current bits (and, for
a transition, a second row for the next bits), in the order of
:attr:`SymbolicGame.x` + :attr:`SymbolicGame.y`.
Rows are numbered with one ``numpy.unique`` and decoded into the state
codes of :class:`~mcsynth.strategy.mealy.Mealy` only once per node.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from mcsynth.engines.bdd_game import SymbolicGame

__all__ = ["Packer", "cubes", "unique_rows"]

_W = 62          # bits per packed word (an int64 that never goes negative)


def cubes(g: SymbolicGame, u: Any, pos: dict[str, int]) -> dict[int, list[int]]:
    """The paths of ``u`` to true, grouped by which bits they fix.

    A path is two integers over the bit positions ``pos``: the mask of the
    bits it fixes and their values.  The answer maps each mask to the values
    of its paths (variables off a path are free: every value is a model).
    """
    false, true = g.bdd.false, g.bdd.true
    out: dict[int, list[int]] = {}
    stack: list[tuple[Any, int, int]] = [(u, 0, 0)]
    while stack:
        node, fixed, val = stack.pop()
        if node == false:
            continue
        if node == true:
            out.setdefault(fixed, []).append(val)
            continue
        lo, hi = node.low, node.high
        if node.negated:
            lo, hi = ~lo, ~hi
        bit = 1 << pos[node.var]
        stack.append((hi, fixed | bit, val | bit))
        stack.append((lo, fixed | bit, val))
    return out


def unique_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of an int64 matrix, sorted, and each row's index among them.

    ``numpy.unique(axis=0)`` sorts the rows as opaque bytes, some ten times
    slower than a lexicographic sort of the columns.
    """
    if rows.shape[0] == 0:
        return rows, np.zeros(0, dtype=np.int64)
    order = np.lexsort(rows.T[::-1])
    srt = rows[order]
    first = np.ones(srt.shape[0], dtype=bool)
    first[1:] = (srt[1:] != srt[:-1]).any(axis=1)
    inv = np.empty(srt.shape[0], dtype=np.int64)
    inv[order] = np.cumsum(first) - 1
    return srt[first], inv


class Packer:
    """Packed rows (``mode`` column, then words) for the models of BDDs over ``g``'s bits.

    Bit positions: the current bits first (``x`` then ``y``), then their
    next copies in the same order.
    """

    def __init__(self, g: SymbolicGame) -> None:
        self.g = g
        cur = g.x + g.y
        self.nbits = len(cur)
        self.words = max(1, -(-self.nbits // _W))
        self.pos = {n: i for i, n in enumerate(cur)}
        self.pos.update({n: self.nbits + i for i, n in enumerate(g.xp + g.yp)})

    def _rows(self, u: Any, parts: int, tick: Callable[[], None]) -> list[np.ndarray]:
        """``parts`` (1: current bits; 2: current and next) arrays of (models, words)."""
        total = self.nbits * parts
        out: list[list[np.ndarray]] = [[] for _ in range(parts)]
        mask = (1 << _W) - 1
        for fixed, vals in cubes(self.g, u, self.pos).items():
            tick()
            free = [p for p in range(total) if not (fixed >> p) & 1]
            combo = np.arange(1 << len(free), dtype=np.int64)
            for part in range(parts):
                lo = part * self.nbits
                base = np.empty((len(vals), self.words), dtype=np.int64)
                for w in range(self.words):
                    sh = lo + w * _W
                    width = min(_W, self.nbits - w * _W)
                    base[:, w] = [(v >> sh) & mask & ((1 << width) - 1) for v in vals]
                add = np.zeros((combo.size, self.words), dtype=np.int64)
                for t, p in enumerate(free):
                    if lo <= p < lo + self.nbits:
                        i = p - lo
                        add[:, i // _W] |= ((combo >> t) & 1) << (i % _W)
                rows = (base[:, None, :] | add[None, :, :]).reshape(-1, self.words)
                out[part].append(rows)
        return [np.concatenate(o) if o else np.zeros((0, self.words), dtype=np.int64)
                for o in out]

    def states(self, u: Any, mode: int, tick: Callable[[], None]) -> np.ndarray:
        """Rows ``(mode, words...)`` of the models of ``u`` (current bits only)."""
        return self._with_mode(self._rows(u, 1, tick)[0], mode)

    def moves(self, u: Any, src_mode: int, dst_mode: int, tick: Callable[[], None]
              ) -> tuple[np.ndarray, np.ndarray]:
        """Source and target rows of the models of ``u`` (current and next bits)."""
        a, b = self._rows(u, 2, tick)
        return self._with_mode(a, src_mode), self._with_mode(b, dst_mode)

    @staticmethod
    def _with_mode(body: np.ndarray, mode: int) -> np.ndarray:
        return np.concatenate([np.full((body.shape[0], 1), mode, dtype=np.int64), body], axis=1)

    def decode(self, rows: np.ndarray) -> np.ndarray:
        """State codes (inputs then outputs) of packed rows."""
        g = self.g
        out = np.zeros((rows.shape[0], len(g.inputs) + len(g.outputs)), dtype=np.int64)
        for c, v in enumerate(g.inputs + g.outputs):
            code = np.zeros(rows.shape[0], dtype=np.int64)
            for k, n in enumerate(g.bit_names[(v.name, False)]):
                i = self.pos[n]
                code |= ((rows[:, 1 + i // _W] >> (i % _W)) & 1) << k
            out[:, c] = code + v.domain.lo
        return out
