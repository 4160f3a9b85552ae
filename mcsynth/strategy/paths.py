"""Paths and cycles in a machine's transition graph, for counterexamples.

The graph is in CSR arrays (``ptr``, ``to``) with a mask of the edges that
count.  :func:`bfs` is a level-synchronous breadth-first search in numpy
(shortest traces to a violation), :func:`cycle_edges` narrows the fair-cycle
search by the machine's rank annotation, and :func:`segment` and
:func:`path_to` turn parents into the nodes of a trace or a lasso.
"""

from __future__ import annotations

import numpy as np

from mcsynth.engines.arrays import unique
from mcsynth.graphs import edge_index

__all__ = ["bfs", "cycle_edges", "path_to", "segment"]


def bfs(ptr: np.ndarray, to: np.ndarray, edge_ok: np.ndarray, sources: np.ndarray,
        node_ok: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Distances and BFS parents from ``sources`` along edges with ``edge_ok``."""
    n = ptr.shape[0] - 1
    dist = np.full(n, -1, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    frontier = unique(np.asarray(sources, dtype=np.int64))
    if node_ok is not None:
        frontier = frontier[node_ok[frontier]]
    dist[frontier] = 0
    parent[frontier] = frontier
    d = 0
    while frontier.size:
        eidx, own = edge_index(ptr, frontier)
        keep = edge_ok[eidx]
        tgt, own = to[eidx][keep], own[keep]
        if node_ok is not None:
            m = node_ok[tgt]
            tgt, own = tgt[m], own[m]
        new = dist[tgt] < 0
        tgt, own = tgt[new], own[new]
        # one parent per new node (any node of the previous level keeps paths
        # shortest): scatter instead of a sort; the frontier comes out sorted
        d += 1
        parent[tgt] = own
        dist[tgt] = d
        seen = np.zeros(n, dtype=bool)
        seen[tgt] = True
        frontier = np.nonzero(seen)[0] if tgt.shape[0] * 8 > n else unique(tgt)
    return dist, parent


def cycle_edges(src: np.ndarray, dst: np.ndarray, rank: np.ndarray | None,
                n: int) -> tuple[np.ndarray, np.ndarray]:
    """The edges among ``src -> dst`` that may lie on a cycle, by a node labelling ``rank``.

    When no edge raises ``rank`` (checked here: the labelling is only a
    hint, e.g. the reach annotation a synthesizer left in the machine), the
    label is constant around every cycle, so every edge of a cycle joins two
    nodes of equal label: the strongly connected components of those edges
    alone are the components of the whole graph.  The extracted GR(1)
    strategies never let the rank rise while a goal is pursued (Bloem et
    al. 2012, Sec. 5), and about half of their edges lower it.  Otherwise
    (no hint, or a rise somewhere) all edges are returned.
    """
    if rank is None or rank.shape != (n,) or not src.shape[0]:
        return src, dst
    rs, rt = rank[src], rank[dst]
    if bool((rt > rs).any()):
        return src, dst
    same = rt == rs
    return src[same], dst[same]


def path_to(parent: np.ndarray, node: int) -> list[int]:
    """The nodes from a BFS source to ``node``, following ``parent``."""
    out = [node]
    while parent[out[-1]] != out[-1]:
        out.append(int(parent[out[-1]]))
    return out[::-1]


def segment(ptr: np.ndarray, to: np.ndarray, edge_ok: np.ndarray, node_ok: np.ndarray,
            src: int, dst: int, at_least_one: bool) -> list[int]:
    """Nodes strictly after ``src`` up to ``dst`` inside ``node_ok`` (``[]`` if src == dst)."""
    if src == dst and not at_least_one:
        return []
    eidx, _ = edge_index(ptr, np.asarray([src], dtype=np.int64))
    starts = to[eidx][edge_ok[eidx]]
    starts = starts[node_ok[starts]]
    if dst in set(starts.tolist()):
        return [dst]
    _, parent = bfs(ptr, to, edge_ok, starts, node_ok)
    if parent[dst] < 0:
        raise AssertionError("verify: SCC member not reachable inside its SCC")
    return path_to(parent, dst)
