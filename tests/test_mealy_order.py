"""Transition order of Mealy machines (``mealy.by_input``) and the consumers that rely on it.

The explicit engine hands out machines whose nodes list their transitions
in increasing input code; verify, the simulator's lookup table and code
generation skip their sort when the order holds and sort when it does not.
Both branches must give the same answers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mcsynth.synthesis import explicit
from mcsynth.flow.simulate import MachineTable
from mcsynth.formats.load import load_module
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy, by_input, input_codes, transition_keys
from mcsynth.strategy.verify import verify

from conftest import CORPUS

SPECS = ["examples_gridworld_env.spc", "examples_patching_dgridworld_2x10.spc",
         "tests_specs_patching_gridworld_2x20_1obs.spc", "examples_jit_1troll.spc"]


def _machine(name: str) -> tuple[Mealy, GR1Spec]:
    spec = load_module(CORPUS / "gr1c" / name).contracts[0].to_spec()
    res = explicit.synthesize(spec)
    assert res.realizable and res.strategy is not None
    return res.strategy, spec


def _shuffled(m: Mealy, seed: int) -> Mealy:
    """The same machine with each node's transitions in a random order."""
    rng = np.random.default_rng(seed)
    ptr = np.asarray(m.trans_ptr)
    to = np.asarray(m.trans_to).copy()
    for i in range(m.n_nodes):
        seg = to[ptr[i]:ptr[i + 1]]
        rng.shuffle(seg)
    return Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, m.trans_ptr, to, m.rgrad,
                 m.meta)


def _edge_sets(m: Mealy) -> list[list[int]]:
    return [sorted(m.successors(i).tolist()) for i in range(m.n_nodes)]


@pytest.mark.parametrize("name", SPECS)
def test_explicit_machines_come_in_input_order(name: str) -> None:
    m, _ = _machine(name)
    codes = input_codes(m)
    assert codes is not None
    keys = transition_keys(m, codes)
    assert bool((keys[1:] >= keys[:-1]).all())


@pytest.mark.parametrize("name", SPECS)
def test_by_input_keeps_the_machine_and_sorts(name: str) -> None:
    m, spec = _machine(name)
    s = _shuffled(m, 7)
    codes = input_codes(s)
    assert codes is not None
    if m.n_transitions > m.n_nodes:  # a node with two transitions: the shuffle can unsort
        assert bool((transition_keys(s, codes)[1:] < transition_keys(s, codes)[:-1]).any())
    b = by_input(s)
    keys = transition_keys(b, codes)
    assert bool((keys[1:] >= keys[:-1]).all())
    assert _edge_sets(b) == _edge_sets(m)
    assert np.array_equal(np.asarray(b.trans_ptr), np.asarray(m.trans_ptr))
    assert by_input(b) is b


@pytest.mark.parametrize("name", SPECS)
def test_consumers_agree_on_sorted_and_unsorted_machines(name: str) -> None:
    m, spec = _machine(name)
    s = _shuffled(m, 3)
    a, b = verify(m, spec), verify(s, spec)
    assert a.ok and b.ok and a.stats["env_moves"] == b.stats["env_moves"]
    ta, tb = MachineTable.from_mealy(m), MachineTable.from_mealy(s)
    assert np.array_equal(ta.keys, tb.keys) and np.array_equal(ta.vals, tb.vals)


def test_nondeterminism_found_in_both_orders() -> None:
    m, spec = _machine("examples_gridworld_env.spc")
    # send one node's first transition to a node of the same input part but another
    # successor list: two targets for one input, wherever the order puts them
    ptr = np.asarray(m.trans_ptr)
    k = len(m.inputs)
    for u in range(m.n_nodes):
        succ = m.successors(u)
        if succ.size == 0:
            continue
        v = int(succ[0])
        same = np.nonzero((m.state[:, :k] == m.state[v, :k]).all(axis=1)
                          & (np.arange(m.n_nodes) != v))[0]
        if same.size:
            break
    else:
        pytest.skip("no two nodes share an input part")
    to = np.insert(np.asarray(m.trans_to), ptr[u], int(same[0]))
    new_ptr = np.asarray(ptr).copy()
    new_ptr[u + 1:] += 1
    bad = Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, new_ptr, to, m.rgrad, m.meta)
    for mm in (bad, by_input(bad), _shuffled(bad, 1)):
        r = verify(mm, spec, deterministic=True)
        assert not r.ok and r.kind == "nondeterminism"
