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
Their order within a node carries no meaning, but :func:`by_input` puts
them in increasing input code (:func:`input_codes`), the order the model
checker, the simulator's lookup table and code generation group them in:
each of those checks whether the order holds (one pass) and sorts only
when it does not, so a machine sorted once, where it is small, is not
sorted again by every consumer of each robot's copy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from mcsynth.logic.domains import Variable

__all__ = ["Mealy", "input_codes", "transition_keys", "by_input"]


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


def input_codes(m: Mealy) -> np.ndarray | None:
    """Each node's mixed-radix code of its input part (first input most significant).

    None when ``n_nodes`` times the number of input valuations does not fit
    in 62 bits, so that :func:`transition_keys` cannot overflow.
    """
    width = 1
    for v in m.inputs:
        width *= v.domain.size
    if width * max(m.n_nodes, 1) >= 1 << 62:
        return None
    code = np.zeros(m.n_nodes, dtype=np.int64)
    for i, v in enumerate(m.inputs):
        code = code * v.domain.size + (m.state[:, i] - v.domain.lo)
    return code


def transition_keys(m: Mealy, codes: np.ndarray) -> np.ndarray:
    """``source * valuations + input code of the target`` for every transition, in CSR order."""
    width = 1
    for v in m.inputs:
        width *= v.domain.size
    ptr = np.asarray(m.trans_ptr, dtype=np.int64)
    src = np.repeat(np.arange(m.n_nodes, dtype=np.int64), np.diff(ptr))
    return src * width + codes[np.asarray(m.trans_to, dtype=np.int64)]


def by_input(m: Mealy) -> Mealy:
    """``m`` with each node's transitions in increasing input code (stable; same machine).

    Returned unchanged when already so ordered or when the codes would not
    fit in 64 bits.
    """
    codes = input_codes(m)
    if codes is None or m.n_transitions < 2:
        return m
    keys = transition_keys(m, codes)
    if not bool((keys[1:] < keys[:-1]).any()):
        return m
    # the source is the key's high part: the sort never moves an edge to another node
    order = np.argsort(keys, kind="stable")
    return Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, m.trans_ptr,
                 np.asarray(m.trans_to, dtype=np.int64)[order], m.rgrad, m.meta)
