"""Graph helpers over CSR arrays, shared by the model checkers.

``verify`` (strategies) and the lasso search (trace sets) both walk
graphs stored as CSR arrays (``ptr``, ``to``) and look for strongly
connected components (Tarjan 1972).  Neither depends on any engine's
code, so these helpers live apart from the engines.

:func:`scc_labels` runs scipy's implementation when scipy is loaded
already or the graph is large; otherwise an iterative Tarjan in Python
over the part of the graph that can hold a cycle (nodes are trimmed while
they have no incoming or no outgoing edge, a few numpy passes), because
importing ``scipy.sparse.csgraph`` costs more than the whole search on
the graphs of small strategies.
"""

from __future__ import annotations

import sys

import numpy as np

__all__ = ["edge_index", "scc_labels", "PYTHON_SCC_EDGES"]

# above this many edges (after trimming) scipy's search is used, whatever its import costs
PYTHON_SCC_EDGES = 200_000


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


def scc_labels(n: int, src: np.ndarray, dst: np.ndarray, *, method: str = "auto") -> np.ndarray:
    """Strongly connected component label of each of ``n`` nodes, edges ``src -> dst``.

    Labels are ``0..k-1``; two nodes share one exactly when they are in the
    same component.  ``method``: ``auto`` (see the module docstring),
    ``scipy`` or ``python``.
    """
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    auto = method == "auto"
    if auto:
        loaded = "scipy.sparse.csgraph" in sys.modules
        method = "scipy" if loaded or src.shape[0] > 4 * PYTHON_SCC_EDGES else "python"
    if method == "python":
        loop = src == dst                 # self-loops change no component
        keep, s, d = _trim(n, src[~loop], dst[~loop]) if loop.any() else _trim(n, src, dst)
        if not auto or s.shape[0] <= PYTHON_SCC_EDGES:
            return _tarjan_labels(n, keep, s, d)
    elif method != "scipy":
        raise ValueError(f"scc_labels: unknown method {method!r}")
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    mat = csr_matrix((np.ones(src.shape[0], dtype=np.int8), (src, dst)), shape=(n, n))
    _, labels = connected_components(mat, directed=True, connection="strong")
    return np.asarray(labels, dtype=np.int64)


def _trim(n: int, src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nodes that may lie on a cycle (every in-/out-degree-0 node peeled, iterated) and their edges.

    A node with no incoming or no outgoing edge is its own component, and
    so, once it is gone, may be its neighbour.
    """
    alive = np.ones(n, dtype=bool)
    s, d = src, dst
    while True:
        has_out = np.zeros(n, dtype=bool)
        has_out[s] = True
        has_in = np.zeros(n, dtype=bool)
        has_in[d] = True
        nxt = alive & has_out & has_in
        if nxt.sum() == alive.sum():
            break
        alive = nxt
        e = alive[s] & alive[d]
        s, d = s[e], d[e]
    return alive, s, d


def _tarjan_labels(n: int, alive: np.ndarray, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Tarjan's algorithm (iterative) on the ``alive`` nodes; every other node its own label."""
    labels = np.full(n, -1, dtype=np.int64)
    nodes = np.nonzero(alive)[0]
    k = nodes.shape[0]
    count = 0
    if k:
        local = np.full(n, -1, dtype=np.int64)
        local[nodes] = np.arange(k, dtype=np.int64)
        ls, ld = local[src], local[dst]
        order = np.argsort(ls, kind="stable")
        to = ld[order].tolist()
        ptr = np.zeros(k + 1, dtype=np.int64)
        np.cumsum(np.bincount(ls, minlength=k), out=ptr[1:])
        comp = _tarjan(k, ptr.tolist(), to)
        count = max(comp) + 1
        labels[nodes] = comp
    rest = np.nonzero(labels < 0)[0]
    labels[rest] = count + np.arange(rest.shape[0], dtype=np.int64)
    return labels


def _tarjan(k: int, ptr: list[int], to: list[int]) -> list[int]:
    """Component of each node of a CSR graph (Tarjan 1972, with an explicit stack)."""
    index = [-1] * k
    low = [0] * k
    on_stack = [False] * k
    comp = [-1] * k
    stack: list[int] = []
    counter = 0
    c = 0
    for root in range(k):
        if index[root] >= 0:
            continue
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack[root] = True
        work = [(root, ptr[root])]
        while work:
            v, i = work[-1]
            end = ptr[v + 1]
            descended = False
            while i < end:
                w = to[i]
                i += 1
                if index[w] < 0:
                    work[-1] = (v, i)
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack[w] = True
                    work.append((w, ptr[w]))
                    descended = True
                    break
                if on_stack[w] and index[w] < low[v]:
                    low[v] = index[w]
            if descended:
                continue
            work.pop()
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack[w] = False
                    comp[w] = c
                    if w == v:
                        break
                c += 1
            if work:
                u = work[-1][0]
                if low[v] < low[u]:
                    low[u] = low[v]
    return comp
