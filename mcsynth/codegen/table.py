"""A Mealy machine as a compact, sorted transition table (shared by the C++ and Python emitters).

The paper's generator (Spellini et al., Sec. 6, Listing 1) emits one
string-compared ``if`` branch per (state, input) pair.  Here the input
valuation of a node is packed into one mixed-radix integer *key*
(``sum((code_j - lo_j) * stride_j)`` over the strategy's inputs), the
successors of each node are stored CSR-style sorted by key, and a step is a
binary search: ``O(log deg)`` per message, a few bytes per transition.
The keys of a node's successors are the successors' own input keys, so
the generated code stores one key per node and only node ids per
transition.  All of it is computed with numpy so that large strategies
stay fast.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mcsynth.codegen.design import command_codes, command_index, input_fields, output_index
from mcsynth.errors import McsynthError
from mcsynth.strategy.mealy import Mealy

__all__ = ["MealyTable", "build_table", "uint_bits"]


@dataclass(frozen=True, eq=False)
class MealyTable:
    """CSR transition table keyed by packed input valuations.

    ``inputs[j] = (EnvOutput field, lo, hi, stride)`` (one-value inputs omitted);
    ``node_key[i]`` is node ``i``'s own input key, so ``succ_key`` is
    ``node_key[succ_node]`` and generated code stores only the latter; ``succ_key[ptr[i]:ptr[i+1]]``
    are sorted, with ``succ_node`` the matching successors; ``init_key`` /
    ``init_node`` the same for the initial nodes.  ``command`` holds the
    canonical command of every node, ``steps`` its ``steps`` output (or None).
    """

    inputs: tuple[tuple[str, int, int, int], ...]
    n_nodes: int
    node_key: np.ndarray      # (n,) packed input valuation of each node
    ptr: np.ndarray
    succ_key: np.ndarray
    succ_node: np.ndarray
    init_key: np.ndarray
    init_node: np.ndarray
    command: np.ndarray
    steps: np.ndarray | None
    dropped: int   # transitions dropped because another successor had the same key

    @property
    def n_keys(self) -> int:
        n = 1
        for _, lo, hi, _ in self.inputs:
            n *= hi - lo + 1
        return n

    def same_content(self, other: "MealyTable") -> bool:
        """The tables hold the same machine: the same inputs and arrays, value for value."""
        if self is other:
            return True
        if self.inputs != other.inputs or self.n_nodes != other.n_nodes:
            return False
        empty = np.zeros(0, dtype=np.int64)
        for a, b in ((self.node_key, other.node_key), (self.ptr, other.ptr),
                     (self.succ_key, other.succ_key), (self.succ_node, other.succ_node),
                     (self.init_key, other.init_key), (self.init_node, other.init_node),
                     (self.command, other.command),
                     (self.steps if self.steps is not None else empty,
                      other.steps if other.steps is not None else empty)):
            if not np.array_equal(a, b):
                return False
        return True


def uint_bits(max_value: int) -> int:
    """The width of the smallest unsigned integer type that holds ``max_value``."""
    for bits in (8, 16, 32, 64):
        if max_value < (1 << bits):
            return bits
    raise McsynthError(f"table value {max_value} exceeds 64 bits")


def _dedupe_sorted(node_of_row: np.ndarray, key: np.ndarray, target: np.ndarray,
                   n_keys: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Sort rows by (node, key); keep the first of equal (node, key) pairs."""
    if n_keys and int(node_of_row.max(initial=0)) < (1 << 62) // max(n_keys, 1):
        # one int64 code per row: one stable sort, one comparison per neighbour pair,
        # and each column gathered once, by the rows kept
        comb = node_of_row * n_keys + key
        if comb.size < 2 or bool((comb[1:] > comb[:-1]).all()):
            return node_of_row, key, target, 0          # sorted and distinct already
        order = np.argsort(comb, kind="stable")
        cs = comb[order]
        keep = np.ones(cs.size, dtype=bool)
        keep[1:] = cs[1:] != cs[:-1]
        idx = order[keep]
        return node_of_row[idx], key[idx], target[idx], int(cs.size - idx.size)
    order = np.lexsort((key, node_of_row))
    node_s, key_s, tgt_s = node_of_row[order], key[order], target[order]
    if node_s.size:
        keep = np.ones(node_s.size, dtype=bool)
        keep[1:] = (node_s[1:] != node_s[:-1]) | (key_s[1:] != key_s[:-1])
    else:
        keep = np.zeros(0, dtype=bool)
    dropped = int(node_s.size - keep.sum())
    return node_s[keep], key_s[keep], tgt_s[keep], dropped


def _sorted_in_segments(keys: np.ndarray, ptr: np.ndarray) -> bool:
    """Whether ``keys`` increase strictly within every segment ``ptr[i]:ptr[i+1]``."""
    if keys.size < 2:
        return True
    step = keys[1:] > keys[:-1]
    # a pair that straddles a segment boundary may go either way
    bounds = ptr[1:-1]
    step[bounds[(bounds > 0) & (bounds < keys.size)] - 1] = True
    return bool(step.all())


def build_table(m: Mealy, robot: str = "?") -> MealyTable:
    """The compact table of ``m`` (see the module docstring)."""
    k = len(m.inputs)
    strides = []
    stride = 1
    for v in reversed(m.inputs):
        strides.append(stride)
        stride *= v.domain.size
    strides.reverse()
    if stride > (1 << 62):
        raise McsynthError(f"robot {robot!r}: {stride} input valuations do not fit a 64-bit key")
    fields = input_fields(m, robot)
    # one-value inputs contribute nothing to the key
    inputs = tuple((f, v.domain.lo, v.domain.hi, s)
                   for f, v, s in zip(fields, m.inputs, strides) if f is not None)
    n = m.n_nodes
    state = np.asarray(m.state, dtype=np.int64).reshape(n, k + len(m.outputs))
    lo = np.array([v.domain.lo for v in m.inputs], dtype=np.int64)
    st = np.array(strides, dtype=np.int64)
    node_key = ((state[:, :k] - lo) * st).sum(axis=1) if k else np.zeros(n, dtype=np.int64)

    ptr_in = np.asarray(m.trans_ptr, dtype=np.int64)
    to = np.asarray(m.trans_to, dtype=np.int64)
    keys = node_key[to]
    if _sorted_in_segments(keys, ptr_in):
        # machines come with each node's successors in input order (mealy.by_input): the
        # table is the machine's own arrays
        key_s, to_s, dropped = keys, to, 0
        ptr = ptr_in.copy()
    else:
        src = np.repeat(np.arange(n, dtype=np.int64), np.diff(ptr_in))
        src_s, key_s, to_s, dropped = _dedupe_sorted(src, keys, to, stride)
        if dropped == 0:
            ptr = ptr_in.copy()     # every transition kept: the node boundaries stay
        else:
            ptr = np.zeros(n + 1, dtype=np.int64)
            np.cumsum(np.bincount(src_s, minlength=n), out=ptr[1:])

    init = np.asarray(m.initial, dtype=np.int64)
    _, ikey, inode, idrop = _dedupe_sorted(np.zeros(init.size, dtype=np.int64),
                                           node_key[init], init, stride)

    ci = command_index(m, robot)
    cmd_var = m.outputs[ci]
    canon = np.asarray(command_codes(m, robot), dtype=np.int64)
    command = canon[state[:, k + ci] - cmd_var.domain.lo]
    steps = None
    si = output_index(m, "steps", robot)
    if si >= 0:
        sv = m.outputs[si]
        if sv.domain.is_enum:
            raise McsynthError(f"robot {robot!r}: output {sv.name!r} must be an integer, not {sv.domain}")
        steps = state[:, k + si].copy()
    return MealyTable(inputs, n, node_key, ptr, key_s, to_s, ikey, inode, command, steps,
                      dropped + idrop)
