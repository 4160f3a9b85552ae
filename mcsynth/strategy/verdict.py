"""The verdict of the independent model check, and its counterexample's values.

:class:`VerifyResult` is what :func:`mcsynth.strategy.verify.verify` returns
and :func:`mcsynth.strategy.replay.replay` re-checks: kept apart from both so
that a caller can hold, print or test a verdict without importing the checker.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal, Sequence

import numpy as np

from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Clause

__all__ = ["VerifyResult", "FailureKind", "Value", "decode"]


FailureKind = Literal["init", "safety", "deadlock", "liveness", "nondeterminism"]
Value = bool | int | str

# cells of one vectorized evaluation block (rows x grid), to bound memory
_BLOCK = 1 << 21
# a clause group whose own valuations exceed this is never enumerated densely
_GRID_LIMIT = 1 << 24
# a group whose valuations times distinct contexts exceed this is joined, not gridded
_DENSE_CELLS = float(1 << 22)
# rows one batch of the sparse clause join may hold
_JOIN_ROWS = 1 << 23


@dataclass(frozen=True)
class VerifyResult:
    """The verdict of :func:`verify`.

    ``trace`` lists valuations (variable name -> user-level value), step by
    step; ``nodes`` the Mealy node of each step (-1 for a state the machine
    lacks, e.g. an uncovered initial input).  For ``liveness``, ``loop`` is
    the index where the repeating part starts: the step after the last one
    is ``trace[loop]``.  For ``deadlock`` the last valuation holds only the
    inputs of the environment move that has no answer.
    """

    ok: bool
    kind: FailureKind | None = None
    clause: Clause | None = None
    trace: tuple[dict[str, Value], ...] = ()
    loop: int | None = None
    nodes: tuple[int, ...] = ()
    message: str = ""
    stats: dict[str, Any] = field(default_factory=dict, compare=False)

    def __bool__(self) -> bool:
        return self.ok


def decode(variables: Sequence[Variable], codes: Sequence[int] | np.ndarray) -> dict[str, Value]:
    """The user-level values of one row of codes, by variable name (a trace step)."""
    return {v.name: v.domain.decode(int(c)) for v, c in zip(variables, codes)}
