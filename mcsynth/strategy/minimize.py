"""Minimization of Mealy strategies by partition refinement.

Two nodes of a :class:`~mcsynth.strategy.mealy.Mealy` machine are
equivalent when they carry the same full state (the gr1c layout labels
every node with its input and output values, so only nodes with equal
labels can ever be merged) and, for every input valuation, their
successors are equivalent.  The coarsest such partition is computed by
Moore's partition refinement (Moore 1956; Hopcroft 1971 for the faster
splitter-based variant): start from the partition by label, split every
block by the vector of successor blocks (ordered by the successor's input
valuation) until nothing changes.  Each round is exact and vectorized:
nodes of equal out-degree are grouped and their ``(block, successor
blocks...)`` rows are numbered with ``numpy.unique(axis=0)``.

The quotient machine keeps one node per block (the representative's mode
and rank annotation); its language from every initial node is unchanged,
so a verified strategy stays verified.  :func:`minimize` returns it;
``meta['nodes_before']`` records the size it started from.
"""

from __future__ import annotations

import numpy as np

from mcsynth.engines.game import unique, unique_inverse

from mcsynth.strategy.mealy import Mealy

__all__ = ["minimize", "equivalence_classes"]


def _renumber(rows: np.ndarray) -> np.ndarray:
    """Dense ids ``0..k-1`` of the distinct rows of a 2-D integer array (equal rows, equal id).

    Columns are folded in one at a time, renumbering after each, so every
    intermediate key stays below ``n * (max + 1)`` and fits an int64; this
    is much faster than ``numpy.unique(axis=0)``.
    """
    n = rows.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    key = np.zeros(n, dtype=np.int64)
    for j in range(rows.shape[1]):
        col = rows[:, j].astype(np.int64)
        col = col - col.min()
        key = key * (int(col.max()) + 1) + col
        key = unique_inverse(key)[1]
    return key


def equivalence_classes(m: Mealy) -> np.ndarray:
    """Block id of every node in the coarsest stable partition (see module docstring)."""
    n = m.n_nodes
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    k = len(m.inputs)
    ptr = np.asarray(m.trans_ptr, dtype=np.int64)
    to = np.asarray(m.trans_to, dtype=np.int64)
    deg = np.diff(ptr)
    src = np.repeat(np.arange(n, dtype=np.int64), deg)
    # order each node's successors by their input valuation so rows line up
    if k and to.size:
        inp = _renumber(m.state[to, :k])
        order = np.lexsort((inp, src))
        to = to[order]
    block = _renumber(np.asarray(m.state, dtype=np.int64))
    nblocks = int(block.max()) + 1
    if nblocks == n:
        return block
    by_deg = [(d, np.flatnonzero(deg == d)) for d in unique(deg)]
    while True:
        new = np.empty(n, dtype=np.int64)
        offset = 0
        for d, nodes in by_deg:
            if d == 0:
                rows = block[nodes].reshape(-1, 1)
            else:
                succ = to[ptr[nodes][:, None] + np.arange(d)[None, :]]
                rows = np.concatenate([block[nodes][:, None], block[succ]], axis=1)
            ids = _renumber(rows)
            new[nodes] = ids + offset
            offset += int(ids.max()) + 1 if ids.size else 0
        new = _renumber(new.reshape(-1, 1))
        count = int(new.max()) + 1
        if count == nblocks:
            return new
        block, nblocks = new, count


def minimize(m: Mealy) -> Mealy:
    """The quotient of ``m`` by :func:`equivalence_classes` (see module docstring)."""
    n = m.n_nodes
    if n == 0:
        return m
    block = equivalence_classes(m)
    nb = int(block.max()) + 1
    if nb == n:
        return Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, m.trans_ptr, m.trans_to,
                     m.rgrad, dict(m.meta, nodes_before=n))
    # representative: the first node of each block, in the original node order
    first = unique_inverse(block)[2]
    rep = np.asarray(first, dtype=np.int64)
    # keep the initial blocks first and the original order otherwise (stable ids)
    order = np.argsort(rep, kind="stable")
    new_id = np.empty(nb, dtype=np.int64)
    new_id[order] = np.arange(nb, dtype=np.int64)
    reps = rep[order]
    ptr = np.asarray(m.trans_ptr, dtype=np.int64)
    deg = np.diff(ptr)[reps]
    new_ptr = np.zeros(nb + 1, dtype=np.int64)
    np.cumsum(deg, out=new_ptr[1:])
    idx = np.repeat(ptr[reps], deg) + (np.arange(int(deg.sum()), dtype=np.int64)
                                        - np.repeat(new_ptr[:-1], deg))
    new_to = new_id[block[np.asarray(m.trans_to, dtype=np.int64)[idx]]]
    initial = unique(new_id[block[np.asarray(m.initial, dtype=np.int64)]])
    rg = None if m.rgrad is None else np.asarray(m.rgrad)[reps]
    return Mealy(m.inputs, m.outputs, np.asarray(m.state)[reps], np.asarray(m.mode)[reps],
                 initial, new_ptr, new_to, rg, dict(m.meta, nodes_before=n))
