"""Mealy machines as Graphviz DOT text.

One DOT node per Mealy node, labelled with its id, its memory (``mode``,
the goal being pursued) and the value of every variable (inputs first, then
outputs, user-level values: ``true``, ``3``, ``up``); initial nodes are drawn
with a double border and an arrow from a start point.  Edges carry no label:
the target node's input part is the environment move that takes it.
"""

from __future__ import annotations

from pathlib import Path

from mcsynth.strategy.mealy import Mealy

from mcsynth.formats._common import atomic_write

__all__ = ["mealy_to_dot", "write_dot"]


def _esc(s: str) -> str:
    return s.replace("\\", "\\\\").replace('"', '\\"')


def _show(x: bool | int | str) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    return str(x)


def mealy_to_dot(m: Mealy, name: str = "strategy", max_nodes: int | None = None) -> str:
    """DOT text for ``m``; ``max_nodes`` truncates huge machines (noted in the graph)."""
    n = m.n_nodes if max_nodes is None else min(m.n_nodes, max_nodes)
    initial = set(int(i) for i in m.initial)
    k = len(m.inputs)
    lines = [f'digraph "{_esc(name)}" {{',
             "  rankdir=LR;",
             '  node [shape=box, style=rounded, fontname="monospace", fontsize=10];']
    if initial:
        lines.append('  __start [shape=point, label=""];')
    for i in range(n):
        vals = m.valuation(i)
        ins = [f"{v.name}={_show(vals[v.name])}" for v in m.inputs]
        outs = [f"{v.name}={_show(vals[v.name])}" for v in m.outputs]
        label = f"{i}  (mode {int(m.mode[i])})"
        if ins:
            label += "\\n" + _esc(" ".join(ins))
        if outs:
            label += "\\n" + ("/ " if k else "") + _esc(" ".join(outs))
        extra = ", peripheries=2" if i in initial else ""
        lines.append(f'  n{i} [label="{label}"{extra}];')
    for i in sorted(x for x in initial if x < n):
        lines.append(f"  __start -> n{i};")
    for i in range(n):
        for j in m.successors(i):
            if int(j) < n:
                lines.append(f"  n{i} -> n{int(j)};")
    if n < m.n_nodes:
        lines.append(f'  __more [shape=plaintext, label="... {m.n_nodes - n} more nodes"];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def write_dot(m: Mealy, path: str | Path, name: str = "strategy") -> None:
    """Write the DOT text of ``m`` atomically."""
    atomic_write(path, mealy_to_dot(m, name))
