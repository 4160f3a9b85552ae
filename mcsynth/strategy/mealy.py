"""The Mealy machine IR shared by every engine, ``verify``, the simulator and codegen.

A strategy is stored in the gr1c automaton layout (see FORMATS.md): a set
of *nodes*, each a full state -- values of every input then every output,
encoded as in :mod:`mcsynth.logic.domains` -- plus the goal index being
pursued (``mode``, the strategy's memory).  A transition from node ``i``
goes to the node whose input part is the environment's move and whose
output part is the system's answer (Mealy: the system sees the new inputs).
A deterministic strategy has at most one successor per input valuation.

Transitions are stored as CSR arrays (``trans_ptr``, ``trans_to``): the
successors of node ``i`` are ``trans_to[trans_ptr[i]:trans_ptr[i+1]]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from mcsynth.logic.domains import Variable

__all__ = ["Mealy"]


@dataclass(frozen=True, eq=False)
class Mealy:
    """A Mealy machine over the inputs and outputs of a spec (see module docstring)."""

    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    state: np.ndarray       # (n, len(inputs) + len(outputs)) int64 codes, inputs first
    mode: np.ndarray        # (n,) int64 goal index pursued at the node
    initial: np.ndarray     # (k,) int64 node ids that may start a run
    trans_ptr: np.ndarray   # (n + 1,) int64
    trans_to: np.ndarray    # (m,) int64
    rgrad: np.ndarray | None = None   # (n,) reach annotation, -1 where none
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return int(self.state.shape[0])

    @property
    def n_transitions(self) -> int:
        return int(self.trans_to.shape[0])

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.inputs + self.outputs

    def successors(self, node: int) -> np.ndarray:
        return self.trans_to[self.trans_ptr[node]:self.trans_ptr[node + 1]]

    def input_part(self, node: int) -> np.ndarray:
        return self.state[node, :len(self.inputs)]

    def output_part(self, node: int) -> np.ndarray:
        return self.state[node, len(self.inputs):]

    def valuation(self, node: int) -> dict[str, bool | int | str]:
        """The user-level values of node ``node``, by variable name."""
        return {v.name: v.domain.decode(c) for v, c in zip(self.variables, self.state[node])}

    def edges(self) -> Iterator[tuple[int, int]]:
        for i in range(self.n_nodes):
            for j in self.successors(i):
                yield i, int(j)

    def step(self, node: int, inputs: np.ndarray | tuple[int, ...]) -> int | None:
        """The successor of ``node`` for the input codes ``inputs`` (None if none)."""
        k = len(self.inputs)
        want = np.asarray(inputs, dtype=np.int64)
        succ = self.successors(node)
        if succ.size == 0:
            return None
        hit = np.nonzero((self.state[succ, :k] == want).all(axis=1))[0]
        return int(succ[hit[0]]) if hit.size else None

    @staticmethod
    def from_lists(inputs: tuple[Variable, ...], outputs: tuple[Variable, ...],
                   states: list[list[int]], modes: list[int], initial: list[int],
                   succ: list[list[int]], rgrad: list[int] | None = None,
                   meta: dict[str, Any] | None = None) -> "Mealy":
        """Build from plain lists (node-indexed), e.g. when reading JSON."""
        n = len(states)
        width = len(inputs) + len(outputs)
        ptr = np.zeros(n + 1, dtype=np.int64)
        for i, s in enumerate(succ):
            ptr[i + 1] = ptr[i] + len(s)
        to = np.fromiter((j for s in succ for j in s), dtype=np.int64, count=int(ptr[-1]))
        return Mealy(
            inputs, outputs,
            np.asarray(states, dtype=np.int64).reshape(n, width),
            np.asarray(modes, dtype=np.int64),
            np.asarray(initial, dtype=np.int64),
            ptr, to,
            None if rgrad is None else np.asarray(rgrad, dtype=np.int64),
            dict(meta or {}),
        )
