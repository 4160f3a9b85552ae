"""Mealy machines as Graphviz DOT text.

One DOT node per Mealy node, labelled with its id, its memory (``mode``,
the goal being pursued) and the value of every variable (inputs first, then
outputs, user-level values: ``true``, ``3``, ``up``); initial nodes are drawn
with a double border and an arrow from a start point.  Edges carry no label:
the target node's input part is the environment move that takes it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mcsynth.strategy.mealy import Mealy

from mcsynth.formats._common import atomic_write
from mcsynth.formats.strategy_json import Part, format_rows, word_table

__all__ = ["mealy_to_dot", "write_dot"]


def _esc(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"')


def _show(x: bool | int | str) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    return str(x)


def mealy_to_dot(m: Mealy, name: str = "strategy", max_nodes: int | None = None) -> str:
    """DOT text for ``m``; ``max_nodes`` truncates huge machines (noted in the graph).

    Each variable's ``name=value`` text is made once per value and picked
    by the state column, and the node and edge lines are rows of byte
    matrices (:func:`~mcsynth.formats.strategy_json.format_rows`), so no
    Python code runs per node, per variable of a node or per successor.
    """
    n = m.n_nodes if max_nodes is None else min(m.n_nodes, max_nodes)
    initial = sorted(set(int(i) for i in m.initial))
    k = len(m.inputs)
    lines = [f'digraph "{_esc(name)}" {{',
             "  rankdir=LR;",
             '  node [shape=box, style=rounded, fontname="monospace", fontsize=10];']
    if initial:
        lines.append('  __start [shape=point, label=""];')
    state = np.asarray(m.state[:n], dtype=np.int64).reshape(n, len(m.variables))
    ids = np.arange(n, dtype=np.int64)
    parts: list[Part] = ["  n", ids, ' [label="', ids, "  (mode ",
                         np.asarray(m.mode[:n], dtype=np.int64), ")"]
    for j, v in enumerate(m.variables):
        if j == 0 or j == k:
            parts.append("\\n" + ("/ " if j == k and k else ""))
        else:
            parts.append(" ")
        words = [_esc(f"{v.name}={_show(v.domain.decode(c))}") for c in v.domain.codes()]
        parts.append((word_table(words), state[:, j] - v.domain.lo))
    first = np.zeros(n, dtype=np.intp)
    init = np.asarray([i for i in initial if i < n], dtype=np.intp)
    first[init] = 1
    parts += ['"', (word_table(["", ", peripheries=2"]), first), "];\n"]
    nodes = format_rows(parts) if n else ""
    starts = "".join(f"  __start -> n{i};\n" for i in initial if i < n)
    ptr = np.asarray(m.trans_ptr, dtype=np.int64)
    to = np.asarray(m.trans_to[:int(ptr[n])], dtype=np.int64)
    src = np.repeat(ids, np.diff(ptr[:n + 1]))
    keep = to < n
    edges = format_rows(["  n", src[keep], " -> n", to[keep], ";\n"])
    tail = []
    if n < m.n_nodes:
        tail.append(f'  __more [shape=plaintext, label="... {m.n_nodes - n} more nodes"];')
    tail.append("}")
    return "\n".join(lines) + "\n" + nodes + starts + edges + "\n".join(tail) + "\n"


def write_dot(m: Mealy, path: str | Path, name: str = "strategy") -> None:
    """Write the DOT text of ``m`` atomically."""
    atomic_write(path, mealy_to_dot(m, name))
