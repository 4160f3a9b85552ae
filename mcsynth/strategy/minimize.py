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

:func:`merge_equal_labels` goes beyond language equivalence, using the
freedom a GR(1) strategy has: any two nodes of equal label may be merged
(the edges into one redirected to the other) without touching safety, and
a merge is kept when the machine still has no reachable cycle that avoids
a goal while meeting every assumption -- the liveness condition
``verify`` checks, decided here by one SCC decomposition over a copy of
the graph per goal (Emerson--Lei 1987).  This is a greedy heuristic
(finding the fewest nodes is NP-hard, as for incompletely specified
machines, Pfleeger 1973).
"""

from __future__ import annotations

import sys

import numpy as np

from mcsynth.engines.arrays import unique, unique_inverse
from mcsynth.strategy.mealy import Mealy

__all__ = ["minimize", "quotient", "equivalence_classes", "merge_equal_labels"]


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


#: machines of at most this many edges are refined in Python: numpy's cost per call
#: dominates on them (a tiny spec's extraction quotients several candidates)
PYTHON_REFINE_EDGES = 512


def equivalence_classes(m: Mealy, *, method: str = "auto") -> np.ndarray:
    """Block id of every node in the coarsest stable partition (see module docstring).

    ``method``: ``numpy`` (vectorized rounds), ``python`` (the same rounds
    over lists) or ``auto`` (``python`` up to :data:`PYTHON_REFINE_EDGES`
    edges).  Both give the same partition; the ids may differ.
    """
    n = m.n_nodes
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if method == "python" or (method == "auto" and m.n_transitions <= PYTHON_REFINE_EDGES):
        return np.asarray(_classes_python(m), dtype=np.int64)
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


def _classes_python(m: Mealy) -> list[int]:
    """:func:`equivalence_classes` over Python lists: rounds of ``(block, successor
    blocks ordered by the successor's input valuation)`` numbered until stable."""
    n, k = m.n_nodes, len(m.inputs)
    ptr = np.asarray(m.trans_ptr, dtype=np.int64).tolist()
    to = np.asarray(m.trans_to, dtype=np.int64).tolist()
    rows = [tuple(r) for r in np.asarray(m.state, dtype=np.int64).tolist()]
    succ = [sorted(to[ptr[v]:ptr[v + 1]], key=lambda w: rows[w][:k]) for v in range(n)]

    def number(keys: list[tuple[int, ...]]) -> list[int]:
        ids: dict[tuple[int, ...], int] = {}
        return [ids.setdefault(key, len(ids)) for key in keys]

    block = number(rows)
    count = max(block) + 1
    while count < n:
        new = number([(block[v], *[block[w] for w in succ[v]]) for v in range(n)])
        new_count = max(new) + 1
        if new_count == count:
            break
        block, count = new, new_count
    return block


def minimize(m: Mealy) -> Mealy:
    """The quotient of ``m`` by :func:`equivalence_classes` (see module docstring)."""
    return quotient(m)[0]


def quotient(m: Mealy) -> tuple[Mealy, np.ndarray]:
    """:func:`minimize`, and the node of ``m`` each node of the quotient stands for."""
    n = m.n_nodes
    if n == 0:
        return m, np.zeros(0, dtype=np.int64)
    block = equivalence_classes(m)
    nb = int(block.max()) + 1
    if nb == n:
        return Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, m.trans_ptr, m.trans_to,
                     m.rgrad, dict(m.meta, nodes_before=n)), np.arange(n, dtype=np.int64)
    # representative: the first node of each block, in the original node order
    first = unique_inverse(block)[2]
    rep = np.asarray(first, dtype=np.int64)
    # keep the original order of the representatives (stable ids)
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
                 initial, new_ptr, new_to, rg, dict(m.meta, nodes_before=n)), reps


def _reach(n: int, ptr: np.ndarray, to: np.ndarray, roots: np.ndarray, *,
           method: str = "auto") -> np.ndarray:
    """Nodes reachable from ``roots`` over CSR edges ``ptr``/``to`` (one search).

    ``auto``: small graphs are searched in Python (``python``), because
    importing ``scipy.sparse.csgraph`` costs more than the whole search
    there (see :mod:`mcsynth.graphs`); large ones by scipy's breadth-first
    order (``scipy``), see :func:`_in_python`.
    """
    r = unique(roots)
    if method == "python" or (method == "auto" and _in_python(to.shape[0])):
        seen = [False] * n
        nxt = to.tolist()
        starts = ptr.tolist()
        stack = r.tolist()
        for v in stack:
            seen[v] = True
        while stack:
            v = stack.pop()
            for i in range(starts[v], starts[v + 1]):
                w = nxt[i]
                if not seen[w]:
                    seen[w] = True
                    stack.append(w)
        return np.array(seen, dtype=bool)
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import breadth_first_order
    # a virtual root n with an edge to every root: one traversal for all of them
    full_ptr = np.concatenate([ptr, [ptr[-1] + r.shape[0]]])
    mat = csr_matrix((np.ones(to.shape[0] + r.shape[0], dtype=np.int8),
                      np.concatenate([to, r]), full_ptr), shape=(n + 1, n + 1))
    mask = np.zeros(n + 1, dtype=bool)
    mask[breadth_first_order(mat, n, directed=True, return_predecessors=False)] = True
    return mask[:n]


#: edges the searches of this process may walk in Python in all, before scipy is imported
#: (about a tenth of a second of Python, what that import costs; see :func:`_in_python`)
PYTHON_EDGES = 50_000
_python_edges = 0


def _in_python(edges: int) -> bool:
    """Whether a search over ``edges`` edges runs in Python (and counts them) or in scipy.

    Python while scipy is not loaded and the searches of this process have
    walked at most :data:`PYTHON_EDGES` edges in all: a tiny strategy never
    pays for the import, a large one, or a long run of merge checks, pays it
    once (and at most about twice what the better choice would have cost).
    """
    global _python_edges
    if "scipy.sparse.csgraph" in sys.modules or _python_edges + edges > PYTHON_EDGES:
        return False
    _python_edges += edges
    return True


def _scc_sorted(n: int, src: np.ndarray, dst: np.ndarray, *, method: str = "auto") -> np.ndarray:
    """:func:`mcsynth.graphs.scc_labels` for edges already sorted by source (for scipy,
    CSR built directly, without the sparse COO conversion that dominates on small graphs);
    ``method`` as for :func:`_reach`."""
    if method == "python" or (method == "auto" and _in_python(src.shape[0])):
        from mcsynth.graphs import scc_labels
        return scc_labels(n, src, dst, method="python")
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=ptr[1:])
    mat = csr_matrix((np.ones(src.shape[0], dtype=np.int8), dst, ptr), shape=(n, n))
    return np.asarray(connected_components(mat, directed=True, connection="strong")[1],
                      dtype=np.int64)


def _fair_cycle_free(n: int, src: np.ndarray, dst: np.ndarray, reach: np.ndarray,
                     goals: np.ndarray, assumptions: np.ndarray) -> bool:
    """No cycle among the ``reach`` nodes avoids some goal while meeting every assumption.

    The GR(1) liveness condition on a machine's graph: for each goal ``j``,
    the reachable nodes outside ``J_j`` have no non-trivial strongly
    connected component meeting every ``Je_i`` (generalized Büchi emptiness
    by SCC decomposition, Emerson--Lei 1987).  Only the goals in ``goals``
    are checked (a caller may skip goals a change cannot affect).
    """
    # one SCC decomposition for all goals: copy j of the graph keeps the
    # reachable nodes outside J_j, copies are disjoint (node j * n + v)
    k = goals.shape[0]
    if k == 0:
        return True
    keep = reach[None, :] & ~goals                         # (k, n)
    e = keep[:, src] & keep[:, dst]                        # (k, edges)
    cj, ce = np.nonzero(e)
    if ce.size == 0:
        return True
    es, ed = src[ce] + cj * n, dst[ce] + cj * n
    lab = _scc_sorted(k * n, es, ed)
    nodes = np.flatnonzero(keep.reshape(-1))
    bad = np.bincount(lab[nodes], minlength=k * n) >= 2
    bad[lab[es[es == ed]]] = True
    for i in range(assumptions.shape[0]):
        meets = np.zeros(k * n, dtype=bool)
        meets[lab[nodes[assumptions[i][nodes % n]]]] = True
        bad &= meets
    return not bad.any()


def merge_equal_labels(m: Mealy, goals: np.ndarray, assumptions: np.ndarray, *,
                       max_checks: int = 256) -> Mealy:
    """Merge nodes of equal label where the GR(1) liveness condition survives.

    Redirecting every edge into a node ``v`` to a node ``u`` of the same
    label (full valuation) keeps every transition's valuations, so safety,
    completeness, determinism and the initial condition of a strategy are
    unchanged; only new cycles can appear.  ``goals`` (k, n) and
    ``assumptions`` (a, n) give the truth of the sys / env justice on each
    node's label; a merge is kept when no reachable cycle avoids a goal
    while meeting every assumption (:func:`_fair_cycle_free`).  Each label
    class is first merged whole into its first node; if that fails, its
    nodes are merged one at a time into the first compatible earlier one,
    while at most ``max_checks`` liveness checks run in all.  The result is
    quotiented by :func:`minimize` (``meta['nodes_before']`` is ``m``'s size).
    """
    n = m.n_nodes
    if n == 0:
        return m
    ptr = np.asarray(m.trans_ptr, dtype=np.int64)
    to = np.asarray(m.trans_to, dtype=np.int64)
    src = np.repeat(np.arange(n, dtype=np.int64), np.diff(ptr))
    initial = np.asarray(m.initial, dtype=np.int64)
    label = _renumber(np.asarray(m.state, dtype=np.int64))
    order = np.argsort(label, kind="stable")
    cuts = np.flatnonzero(np.diff(label[order])) + 1
    classes = [c for c in np.split(order, cuts) if c.shape[0] > 1]
    ident = np.arange(n, dtype=np.int64)
    rep = ident.copy()
    reach = _reach(n, ptr, to, initial)
    checks = 0

    def try_merge(groups: list[np.ndarray]) -> bool:
        """Redirect the edges into the later nodes of each group to its first node;
        keep that if liveness survives.

        Every node of a group is reachable, so the merged machine reaches a
        subset of what it reached before, and a new cycle passes through a
        head: checking the old reachable set (minus merged nodes), and only
        the goals false at some head, is sound, if conservative.
        """
        nonlocal rep, reach, checks
        groups = [g for g in groups if g.shape[0] > 1]
        if not groups:
            return True
        checks += 1
        trial = rep.copy()
        for g in groups:
            trial[g[1:]] = g[0]
        tto = trial[to]
        heads = np.array([int(g[0]) for g in groups], dtype=np.int64)
        need = (~goals[:, heads]).any(axis=1)
        if need.any() and not _fair_cycle_free(n, src, tto, reach & (trial == ident),
                                               goals[need], assumptions):
            return False
        rep = trial
        reach = _reach(n, ptr, tto, trial[initial])
        return True

    def members(cls: np.ndarray) -> np.ndarray:
        return cls[reach[cls]]

    # whole classes, in runs that double after a success and restart at one
    # class after a failure (few checks when most merges hold, one per class
    # when none does)
    i, run = 0, 1
    while i < len(classes) and checks < max_checks:
        chunk = classes[i:i + run]
        if try_merge([members(c) for c in chunk]):
            i += len(chunk)
            run *= 2
            continue
        if run > 1:
            run = 1
            continue
        cls = members(classes[i])
        i += 1
        # one node at a time into the first compatible earlier one
        heads = [int(cls[0])]
        for v in cls[1:].tolist() if cls.shape[0] > 2 else []:
            if checks >= max_checks:
                break
            if not any(checks < max_checks and reach[u] and try_merge([np.array([u, v])])
                       for u in heads):
                heads.append(v)
    if (rep == ident).all():
        return minimize(m)
    # keep the representatives the initial nodes reach
    keep = np.flatnonzero(reach)
    new_id = np.full(n, -1, dtype=np.int64)
    new_id[keep] = np.arange(keep.shape[0], dtype=np.int64)
    deg = np.diff(ptr)[keep]
    new_ptr = np.zeros(keep.shape[0] + 1, dtype=np.int64)
    np.cumsum(deg, out=new_ptr[1:])
    idx = np.repeat(ptr[keep], deg) + (np.arange(int(deg.sum()), dtype=np.int64)
                                        - np.repeat(new_ptr[:-1], deg))
    rg = None if m.rgrad is None else np.asarray(m.rgrad)[keep]
    merged = Mealy(m.inputs, m.outputs, np.asarray(m.state)[keep], np.asarray(m.mode)[keep],
                   unique(new_id[rep[initial]]), new_ptr, new_id[rep[to[idx]]], rg, dict(m.meta))
    out = minimize(merged)
    return Mealy(out.inputs, out.outputs, out.state, out.mode, out.initial, out.trans_ptr,
                 out.trans_to, out.rgrad, dict(out.meta, nodes_before=n))
