"""Sorted-array helpers shared by the engines: distinct values and CSR ranges.

``numpy.unique`` may hash and, on first use, imports numpy's masked arrays
(about 20 ms); these sort, which is what the game build, the fixpoint,
extraction, minimization and ``verify`` need.  :func:`expand` turns CSR
ranges (starts, counts) into the flat indices they cover.
"""

from __future__ import annotations

import numpy as np

__all__ = ["unique", "unique_inverse", "expand"]


def unique(a: np.ndarray) -> np.ndarray:
    """Sorted distinct values of a 1-D array (by sorting: ``numpy.unique`` may hash, slowly)."""
    b = np.sort(np.asarray(a).reshape(-1), kind="stable")
    if b.size < 2:
        return b
    return b[np.r_[True, b[1:] != b[:-1]]]


def unique_inverse(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(values, inverse, first_index)`` of a 1-D array, as ``numpy.unique`` would give."""
    a = np.asarray(a).reshape(-1)
    order = np.argsort(a, kind="stable")
    b = a[order]
    flag = np.ones(b.shape[0], dtype=bool)
    if b.size > 1:
        flag[1:] = b[1:] != b[:-1]
    ids = np.cumsum(flag) - 1
    inv = np.empty(a.shape[0], dtype=np.int64)
    inv[order] = ids
    return b[flag], inv, order[flag]


def expand(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``concatenate([arange(s, s + c) for s, c in zip(starts, counts)])``, vectorized."""
    total = int(counts.sum())
    first = np.cumsum(counts) - counts
    return np.repeat(starts, counts) + (np.arange(total, dtype=np.int64)
                                        - np.repeat(first, counts))
