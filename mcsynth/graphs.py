"""Graph helpers over CSR arrays, shared by the model checkers.

``verify`` (strategies) and the lasso search (trace sets) both walk
graphs stored as CSR arrays (``ptr``, ``to``) and look for strongly
connected components (Tarjan 1972, through scipy).  Neither depends on
any engine's code, so these helpers live apart from the engines.
"""

from __future__ import annotations

import numpy as np

__all__ = ["edge_index", "scc_labels"]


def edge_index(ptr: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The edge ids leaving ``nodes`` and, for each, the node it leaves."""
    starts = ptr[nodes]
    counts = ptr[nodes + 1] - starts
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    offs = np.cumsum(counts) - counts
    eidx = np.arange(total, dtype=np.int64) - np.repeat(offs, counts) + np.repeat(starts, counts)
    return eidx, np.repeat(nodes, counts)


def scc_labels(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Strongly connected component label of each of ``n`` nodes, edges ``src -> dst``."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    mat = csr_matrix((np.ones(src.shape[0], dtype=np.int8), (src, dst)), shape=(n, n))
    _, labels = connected_components(mat, directed=True, connection="strong")
    return np.asarray(labels, dtype=np.int64)
