"""Extraction's choice of one answer per environment move (``extract._best_per_move``).

The packed segmented minimum must pick the rows the lexicographic sort
picks: the first row, per run of equal moves, least in the keys (last key
first), with ties to the earlier row.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

from mcsynth.synthesis.extract import _best_per_move, _first_per_group


@settings(max_examples=300, deadline=None, database=None)
@given(seed=st.integers(0, 2**31), moves=st.integers(1, 30), rows=st.integers(1, 90),
       wide=st.integers(1, 70), floats=st.booleans(), unsorted=st.booleans())
def test_packed_choice_is_the_lexicographic_one(seed: int, moves: int, rows: int, wide: int,
                                                floats: bool, unsorted: bool) -> None:
    rng = np.random.default_rng(seed)
    erow = np.sort(rng.integers(0, moves, size=rows))
    if unsorted:
        rng.shuffle(erow)
    cols: list[np.ndarray] = [rng.integers(0, 1 << min(wide, 62), size=rows, dtype=np.int64) if wide < 63
            else rng.integers(0, 50, size=rows),
            rng.integers(0, 4, size=rows), rng.random(rows) < 0.5, rng.random(rows) < 0.3]
    if floats:          # a key that cannot be packed: the sort decides
        cols.insert(1, -rng.random(rows))
    want = _first_per_group(erow, np.lexsort(tuple(cols) + (erow,)))
    assert np.array_equal(_best_per_move(erow, cols), want)
