"""The sizes that bound the memory of an explicit game build (:class:`GameLimits`).

Kept on their own so the clause join, the move tables, the game build and
``verify`` (which runs the same join) read one definition.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GameLimits"]


@dataclass(frozen=True)
class GameLimits:
    """Sizes that bound memory: tables, join rows per batch, dense id maps."""

    table_cells: int = 1 << 22      # largest truth table built for one clause group
    batch_rows: int = 1 << 21       # target number of answer rows per BFS batch
    dense_codes: int = 1 << 28      # state spaces up to this size use a dense id map
    max_rows: int = 1 << 24         # a join step needing more rows than this splits its batch
    full_space: int = 0             # state spaces up to this size are enumerated whole
