"""State codes of the game: mixed-radix codes, their matrices, and the map to state ids.

State codes are ``x * ysize + y`` while that fits in 63 bits.  Holistic
specs with one-hot cell and sensor encodings exceed it (3 robots on 16
cells: 2^40 input times 2^25 output valuations) although few input
valuations are reachable; their states are coded ``xid * ysize + y`` with
``xid`` the discovery index of the input valuation (``Game.xtable``).

A BFS layer decodes and encodes its states as one ``(variables, n)`` radix
matrix (:class:`Radix`) rather than a few numpy calls per variable;
:class:`IdMap` gives codes their ids in order of first discovery (dense
below a size, sorted above), and :class:`StateCodec` chooses between the
two codings.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from mcsynth.engines.arrays import unique_inverse
from mcsynth.errors import McsynthError
from mcsynth.logic.domains import Variable
from mcsynth.logic.evaluate import key

__all__ = ["space_size", "encode_cols", "decode_codes", "Radix", "IdMap", "CODE_LIMIT",
           "StateCodec", "canonical_order"]


def space_size(vs: Sequence[Variable]) -> int:
    """How many valuations the variables ``vs`` have together."""
    s = 1
    for v in vs:
        s *= v.domain.size
    return s


def encode_cols(variables: Sequence[Variable], cols: Mapping[str, np.ndarray],
                primed: bool = False) -> np.ndarray:
    code: np.ndarray | int = 0
    for v in variables:
        code = code * v.domain.size + (cols[key(v.name, primed)] - v.domain.lo)
    return np.asarray(code, dtype=np.int64)


def decode_codes(variables: Sequence[Variable], codes: np.ndarray,
                 primed: bool = False) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    rest = np.asarray(codes, dtype=np.int64)
    for v in reversed(variables):
        s = v.domain.size
        out[key(v.name, primed)] = rest % s + v.domain.lo
        rest = rest // s
    return out


# radix matrices up to this many cells are encoded in one vectorized pass
_RADIX_CELLS = 1 << 15


class Radix:
    """Mixed-radix codes of a variable list, encoded and decoded for all at once.

    Rows of a ``(variables, n)`` matrix, not one dict entry per variable: a
    gridworld with 42 Boolean cells would otherwise spend a few numpy calls
    per variable per BFS layer on arrays of a few dozen states.
    """

    def __init__(self, variables: Sequence[Variable]) -> None:
        self.lo = np.array([v.domain.lo for v in variables], dtype=np.int64)[:, None]
        sizes = [v.domain.size for v in variables]
        # the weights in Python integers first: a product past int64 is refused, not wrapped
        weights = [1] * len(sizes)
        for i in range(len(sizes) - 2, -1, -1):
            weights[i] = weights[i + 1] * sizes[i + 1]
        if weights and weights[0] * sizes[0] >= CODE_LIMIT:
            raise McsynthError(
                f"the explicit engine encodes states in 64 bits; these {len(sizes)} variables "
                f"have 2^{(weights[0] * sizes[0]).bit_length() - 1} valuations or more "
                f"(try --engine bdd or auto)")
        self.size = np.array(sizes, dtype=np.int64)[:, None]
        self.w = np.array(weights, dtype=np.int64)[:, None]

    def decode(self, codes: np.ndarray) -> np.ndarray:
        return np.asarray(codes // self.w % self.size + self.lo)

    def encode(self, rows: np.ndarray) -> np.ndarray:
        if rows.size <= _RADIX_CELLS:
            return np.asarray(((rows - self.lo) * self.w).sum(axis=0), dtype=np.int64)
        # many rows: Horner's rule row by row, without (variables, n) temporaries
        code = np.zeros(rows.shape[1], dtype=np.int64)
        for i in range(rows.shape[0]):
            if i:
                code *= self.size[i, 0]
            code += rows[i]
        code -= int((self.lo[:, 0] * self.w[:, 0]).sum())
        return code


# dense id tables up to this many codes are made at once; larger ones once this many
# states (or codes to look up) are known
_DENSE_SMALL = 1 << 20
_DENSE_AFTER = 1 << 14


class IdMap:
    """State code -> id: a dense array for small spaces, a sorted index otherwise."""

    def __init__(self, space: int, dense_limit: int) -> None:
        self.space = space
        # a large dense table starts sorted: a game of a few hundred states spread
        # over 2^25 codes would touch a fresh page per state; it turns dense once
        # enough states are known for the table to pay
        self.dense_later = _DENSE_SMALL < space <= dense_limit
        self.dense = space <= min(dense_limit, _DENSE_SMALL)
        self.n = 0
        self.skeys = np.zeros(0, dtype=np.int64)
        self.svals = np.zeros(0, dtype=np.int64)
        if self.dense:
            self._make_dense()

    def _make_dense(self) -> None:
        # id + 1, 0 = unseen: np.zeros maps lazily zeroed pages, so only the
        # pages the reachable codes touch cost memory
        space = self.space
        self.ids = np.zeros(space, dtype=np.int64 if space >= 1 << 31 else np.int32)
        if self.skeys.size:
            self.ids[self.skeys] = self.svals + 1
        self.skeys = self.svals = np.zeros(0, dtype=np.int64)
        self.dense = True

    def lookup_or_add(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ids of ``codes``; new codes get fresh ids.  Returns (ids, new_codes)."""
        if not self.dense and self.dense_later and self.n + codes.shape[0] >= _DENSE_AFTER:
            self._make_dense()
        if self.dense:
            table = self.ids
            raw = table[codes]
            newpos = (raw == 0).nonzero()[0]
            if newpos.size == 0:
                ids = raw.astype(np.int64)
                ids -= 1
                return ids, codes[:0]
            nc = codes[newpos]
            # deduplicate the new codes through the table itself (no sort): each code
            # keeps the least (negative) mark of its occurrences, its first one reads
            # it back; ids go to new codes in order of first occurrence, so the ids
            # do not depend on how the BFS cuts its layers into batches
            mark = np.arange(-nc.shape[0], 0, dtype=table.dtype)
            np.minimum.at(table, nc, mark)
            uniq = nc[table[nc] == mark]
            k = uniq.shape[0]
            table[uniq] = np.arange(self.n + 1, self.n + k + 1, dtype=table.dtype)
            self.n += k
            raw[newpos] = table[nc]
            ids = raw.astype(np.int64)
            ids -= 1
            return ids, uniq
        uniq, inv, first = unique_inverse(codes)
        pos = np.searchsorted(self.skeys, uniq)
        pos_c = np.minimum(pos, max(self.skeys.shape[0] - 1, 0))
        found = (self.skeys.shape[0] > 0) & (self.skeys[pos_c] == uniq) if self.skeys.size else \
            np.zeros(uniq.shape[0], dtype=bool)
        uid = np.where(found, self.svals[pos_c] if self.skeys.size else 0, -1).astype(np.int64)
        new = ~found
        k = int(new.sum())
        if k == 0:
            return uid[inv], uniq[:0]
        # ids in order of first occurrence, as in the dense table
        fresh = np.flatnonzero(new)
        fresh = fresh[np.argsort(first[fresh], kind="stable")]
        uid[fresh] = np.arange(self.n, self.n + k, dtype=np.int64)
        self.n += k
        allk = np.concatenate([self.skeys, uniq[new]])
        allv = np.concatenate([self.svals, uid[new]])
        order = np.argsort(allk, kind="stable")
        self.skeys, self.svals = allk[order], allv[order]
        return uid[inv], uniq[fresh]


# state codes above this would risk int64 overflow in ``x * ysize + y`` arithmetic
CODE_LIMIT = 1 << 62


class StateCodec:
    """State codes ``x * ysize + y``, with x replaced by a dense x id when that overflows.

    Holistic specs carry wide input encodings (one-hot ``free_i`` cells,
    four sensors per robot): 3 robots on 16 cells give 2^40 input values and
    2^25 output values, a product beyond int64, although only a few thousand
    input valuations are ever reachable.  Numbering the input valuations in
    discovery order keeps every state code exact.
    """

    def __init__(self, xsize: int, ysize: int) -> None:
        if xsize >= CODE_LIMIT or ysize >= CODE_LIMIT:
            raise McsynthError(
                f"the explicit engine encodes inputs and outputs in 64 bits; this spec has "
                f"{xsize} input and {ysize} output valuations (try --engine bdd)")
        self.ysize = ysize
        self.mapped = xsize * ysize >= CODE_LIMIT
        self.xmap = IdMap(xsize, 0) if self.mapped else None
        self.xt = np.zeros(0, dtype=np.int64)   # x codes by x id

    def encode(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.xmap is None:
            return np.asarray(x * self.ysize + y, dtype=np.int64)
        xid, new = self.xmap.lookup_or_add(np.asarray(x, dtype=np.int64))
        if new.size:
            self.xt = np.concatenate([self.xt, new])
        if self.xmap.n * self.ysize >= CODE_LIMIT:
            raise McsynthError(
                f"the explicit engine reached {self.xmap.n} input valuations of "
                f"{self.ysize} output valuations each: too many for 64-bit state codes")
        return xid * self.ysize + y

    def xtable(self) -> np.ndarray | None:
        return None if self.xmap is None else self.xt

    def decode_rows(self, xr: Radix, yr: Radix, vr: Radix, codes: np.ndarray
                    ) -> np.ndarray:
        """The ``(variables, n)`` value matrix of state codes (inputs first)."""
        if self.xmap is None:
            return vr.decode(codes)
        return np.concatenate([xr.decode(self.xt[codes // self.ysize]),
                               yr.decode(codes % self.ysize)])

    def decode(self, variables: Sequence[Variable], ninputs: int,
               codes: np.ndarray) -> dict[str, np.ndarray]:
        if self.xmap is None:
            return decode_codes(variables, codes)
        out = decode_codes(variables[:ninputs], self.xt[codes // self.ysize])
        out.update(decode_codes(variables[ninputs:], codes % self.ysize))
        return out


def canonical_order(major: np.ndarray, minor: np.ndarray) -> np.ndarray | None:
    """The order sorting distinct ``(major, minor)`` pairs of non-negative codes;
    None when they are sorted."""
    if major.shape[0] < 2:
        return None
    span = int(minor.max()) + 1
    if int(major.max()) < (1 << 62) // span:
        # one int64 key: np.lexsort costs 20x a stable argsort of it on 2M rows
        k = major * span
        k += minor
        if not bool((k[1:] < k[:-1]).any()):
            return None
        return np.argsort(k, kind="stable")
    if not bool(np.any((major[1:] < major[:-1])
                       | ((major[1:] == major[:-1]) & (minor[1:] < minor[:-1])))):
        return None
    return np.lexsort((minor, major))
