"""A robot's machine as an instance of a machine shared by several robots.

The flow synthesizes one robot contract for every robot
(:func:`mcsynth.robots.contracts.shared_robot_contract`) and gives each
robot the part of that *template* its own contract can reach
(:func:`instantiate`).  The design folder writes the template once and,
per robot, only what :func:`instantiate` needs (the renaming, the start
cells and the targets: :func:`instance_record`), and
:mod:`mcsynth.formats.strategy_json` rebuilds the machine from them.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Sequence

import numpy as np

from mcsynth.logic.domains import Variable
from mcsynth.strategy.mealy import Mealy

__all__ = ["instantiate", "instance_record", "from_record", "shared_view"]


def instance_record(template: str, old: str, new: str, *, position: Sequence[int],
                    targets: Sequence[int]) -> dict[str, Any]:
    """What :func:`from_record` needs besides the template (file ``template``), as JSON data."""
    return {"template": template, "rename": [old, new], "position": [int(c) for c in position],
            "targets": [int(c) for c in targets]}


def from_record(template: Mealy, record: dict[str, Any]) -> Mealy:
    """The machine :func:`instance_record` describes, from its template."""
    old, new = record["rename"]
    return instantiate(template, str(old), str(new), position=[int(c) for c in record["position"]],
                       targets=[int(c) for c in record["targets"]])


def shared_view(template: Mealy, record: dict[str, Any]) -> Mealy:
    """The template under the robot's variable names, its arrays shared, not cut.

    For code generation: from the robot's start inputs it behaves as the
    instance does (its initial nodes for those inputs are the instance's, and
    on targets the robot's contract allows it visits the instance's nodes
    only), and every robot's view holds the same arrays, so the generated
    controllers share one table.
    """
    old, new = (str(x) for x in record["rename"])
    return replace(template, inputs=tuple(_renamed(v, old, new) for v in template.inputs),
                   outputs=tuple(_renamed(v, old, new) for v in template.outputs),
                   meta=dict(template.meta, instance=dict(record)))


def instantiate(template: Mealy, old: str, new: str, *, position: Sequence[int],
                targets: Sequence[int]) -> Mealy:
    """Robot ``new``'s machine from a shared robot machine (``mcsynth.flow.pipeline._shared``).

    Variables ending in ``old`` are renamed to end in ``new``.  Kept: the
    initial nodes whose ``position`` is one of the robot's start cells and
    whose ``target`` one of its targets, the nodes whose ``target`` is one
    of its targets (any other target value breaks the robot's assumption
    ``target_range``, so its contract never sees it), and of those the
    part reachable from the kept initial nodes (a breadth-first search on
    the CSR arrays, one numpy step per level).
    """
    names = [v.name for v in template.inputs]
    ip, it = names.index("position" + old), names.index("target" + old)
    width = int(max(template.state[:, ip].max(initial=0), template.state[:, it].max(initial=0),
                    max(position, default=0), max(targets, default=0))) + 1
    in_targets = np.zeros(width, dtype=bool)
    in_targets[list(targets)] = True
    in_start = np.zeros(width, dtype=bool)
    in_start[list(position)] = True
    n = template.n_nodes
    ok = in_targets[template.state[:, it]]
    init = template.initial[ok[template.initial] & in_start[template.state[template.initial, ip]]]
    ptr, dst = np.asarray(template.trans_ptr, dtype=np.int64), template.trans_to
    # the search enters kept nodes only, so every node it reaches is kept and an
    # edge is kept exactly when both of its ends are reached
    reach = _reachable(ptr, dst, ok, init, n)
    inputs = tuple(_renamed(v, old, new) for v in template.inputs)
    outputs = tuple(_renamed(v, old, new) for v in template.outputs)
    edge = np.repeat(reach, np.diff(ptr)) & reach[dst]
    if reach.all() and edge.all():
        # nothing to cut: the robot's machine shares the template's arrays
        return replace(template, inputs=inputs, outputs=outputs, initial=np.sort(init),
                       meta=dict(template.meta))
    keep = np.nonzero(reach)[0]
    renum = np.full(n, -1, dtype=np.int64)
    renum[keep] = np.arange(keep.size, dtype=np.int64)
    # CSR order is by source, and the kept sources keep their order: the kept edges
    # stay sorted, and as only kept nodes have kept edges, the kept edges before a
    # kept node's first edge are exactly those of the kept nodes before it
    eids = np.flatnonzero(edge)
    to = renum[dst[eids]]
    new_ptr = np.empty(keep.size + 1, dtype=np.int64)
    new_ptr[:-1] = np.searchsorted(eids, ptr[keep])
    new_ptr[-1] = eids.shape[0]
    return Mealy(inputs, outputs, template.state[keep], template.mode[keep],
                 np.sort(renum[init]), new_ptr, to,
                 None if template.rgrad is None else template.rgrad[keep], dict(template.meta))


def _reachable(ptr: np.ndarray, dst: np.ndarray, node_ok: np.ndarray, sources: np.ndarray,
               n: int) -> np.ndarray:
    """Nodes reachable from ``sources`` through nodes where ``node_ok`` holds (CSR, BFS by levels)."""
    # game's unique: a plain np.unique makes numpy import its masked arrays (~20 ms);
    # imported here, as the synthesis that runs before this imports it anyway
    from mcsynth.engines.arrays import unique
    seen = np.zeros(n, dtype=bool)
    seen[sources] = True
    front = unique(sources)
    while front.size:
        lo, hi = ptr[front], ptr[front + 1]
        cnt = hi - lo
        # the edge indices of every frontier node, concatenated
        idx = np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))
        nxt = dst[idx]
        nxt = nxt[node_ok[nxt] & ~seen[nxt]]
        seen[nxt] = True
        # the new level, without duplicates: a sort only for a small one
        front = unique(nxt) if nxt.shape[0] * 8 <= n else np.nonzero(_mark(n, nxt))[0]
    return seen


def _mark(n: int, nodes: np.ndarray) -> np.ndarray:
    out = np.zeros(n, dtype=bool)
    out[nodes] = True
    return out


def _renamed(v: Variable, old: str, new: str) -> Variable:
    return replace(v, name=v.name[:-len(old)] + new) if v.name.endswith(old) else v
