"""Strongly connected components: the Python Tarjan agrees with scipy's.

:func:`mcsynth.graphs.scc_labels` answers small graphs with an iterative
Tarjan (after trimming nodes that cannot lie on a cycle) so that verifying
a small strategy does not import scipy; both must give the same partition.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from mcsynth.graphs import scc_labels


def _partition(labels: np.ndarray) -> set[frozenset[int]]:
    out: dict[int, set[int]] = {}
    for node, lab in enumerate(labels.tolist()):
        out.setdefault(lab, set()).add(node)
    return {frozenset(v) for v in out.values()}


@st.composite
def graphs(draw: st.DrawFn) -> tuple[int, np.ndarray, np.ndarray]:
    n = draw(st.integers(1, 30))
    edges = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=80))
    src = np.asarray([a for a, _ in edges], dtype=np.int64)
    dst = np.asarray([b for _, b in edges], dtype=np.int64)
    return n, src, dst


@settings(max_examples=150, deadline=None)
@given(graphs())
def test_python_and_scipy_give_the_same_components(g: tuple[int, np.ndarray, np.ndarray]) -> None:
    n, src, dst = g
    mine = scc_labels(n, src, dst, method="python")
    ref = scc_labels(n, src, dst, method="scipy")
    assert _partition(mine) == _partition(ref)
    # dense labels 0..k-1
    assert sorted(set(mine.tolist())) == list(range(len(set(mine.tolist()))))


def test_components_of_a_known_graph() -> None:
    # 0 -> 1 -> 2 -> 0 (a cycle), 2 -> 3, 3 -> 3 (a self-loop), 4 alone, 5 -> 6 -> 5
    src = np.array([0, 1, 2, 2, 3, 5, 6])
    dst = np.array([1, 2, 0, 3, 3, 6, 5])
    for method in ("python", "scipy", "auto"):
        got = _partition(scc_labels(7, src, dst, method=method))
        assert got == {frozenset({0, 1, 2}), frozenset({3}), frozenset({4}), frozenset({5, 6})}


def test_a_long_chain_needs_no_recursion() -> None:
    n = 50_000                       # deeper than Python's recursion limit
    src = np.arange(n, dtype=np.int64)
    dst = (src + 1) % n              # one cycle through every node
    labels = scc_labels(n, src, dst, method="python")
    assert len(set(labels.tolist())) == 1
    labels = scc_labels(n, src[:-1], dst[:-1], method="python")   # a path: all singletons
    assert len(set(labels.tolist())) == n
