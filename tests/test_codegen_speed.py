"""The shortcuts of ROS code generation give the files of the plain path.

* robots share a strategy file exactly when their tables are equal
  (:meth:`MealyTable.same_content`, which replaced a dictionary of byte
  digests, agrees with the digests);
* the decimal arrays of the C++ tables are ``",".join(map(str, values))``
  wrapped at commas;
* the flow's ``generate_ros`` with the flow's result (scenario and
  allocation from memory) writes the same tree as reading the design
  directory back, and the C++ tables in it parse back to the machines'
  tables.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcsynth.codegen.mealy_cpp import _array, _wrap
from mcsynth.codegen.ros import generate_files
from mcsynth.codegen.table import MealyTable, build_table
from mcsynth.strategy.mealy import Mealy
from ros_helpers import greedy_design

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "encodings" / "scenarios" / "paper_fig2.toml"


@settings(max_examples=80, deadline=None)
@given(st.lists(st.integers(-10**15, 10**15), max_size=300), st.sampled_from([
    "std::uint8_t", "std::int32_t"]))
def test_decimal_arrays_are_joined_and_wrapped(values: list[int], ctype: str) -> None:
    vals = values or [0]
    want = f"const {ctype} k[{len(vals)}] = {{\n" + "\n".join(_wrap(",".join(map(str, vals)))) + "};\n"
    assert _array(ctype, "k", np.asarray(values, dtype=np.int64)) == want


def _variant(m: Mealy, seed: int) -> Mealy:
    """``m`` with one transition's target or one node's command changed (seed picks which)."""
    rng = np.random.default_rng(seed)
    if seed % 2 and m.n_transitions:
        to = m.trans_to.copy()
        j = int(rng.integers(0, to.size))
        to[j] = (to[j] + 1) % m.n_nodes
        return dataclasses.replace(m, trans_to=to)
    state = m.state.copy()
    i = int(rng.integers(0, m.n_nodes))
    c = len(m.inputs)
    dom = m.outputs[0].domain
    state[i, c] = dom.lo + (state[i, c] - dom.lo + 1) % dom.size
    return dataclasses.replace(m, state=state)


def _digest(t: MealyTable) -> bytes:
    """The tables' content as bytes: the plain definition same_content must agree with."""
    parts = [repr(t.inputs).encode()]
    for a in (t.node_key, t.ptr, t.succ_key, t.succ_node, t.init_key, t.init_node, t.command,
              t.steps if t.steps is not None else np.zeros(0)):
        parts.append(np.ascontiguousarray(a, dtype=np.int64).tobytes())
        parts.append(b"|")
    return b"".join(parts)


@pytest.mark.parametrize("seed", range(6))
def test_tables_are_shared_exactly_when_equal(seed: int) -> None:
    d = greedy_design()
    base = d.robots[0].strategy
    other = _variant(base, seed)
    robots = (dataclasses.replace(d.robots[0], strategy=base),
              dataclasses.replace(d.robots[1], strategy=other))
    t0, t1 = build_table(base), build_table(other)
    equal = _digest(t0) == _digest(t1)
    assert t0.same_content(t1) == equal and t0.same_content(build_table(base))
    files = generate_files(dataclasses.replace(d, robots=robots))
    strategies = [f for f in files if f.startswith("mcsynth_control/src/strategies/")]
    assert len(strategies) == (1 if equal else 2)


def _hex_table(cpp: str, name: str) -> np.ndarray:
    body = re.search(name + r"\[\d+\] = \{\n(.*?)\};", cpp, re.S)
    assert body is not None, name
    return np.array([int(x, 16) for x in body.group(1).replace("\n", "").split(",") if x],
                    dtype=np.int64)


@pytest.mark.skipif(not PAPER.is_file(), reason="paper_fig2 scenario not in this checkout")
def test_flow_codegen_from_memory_is_codegen_from_the_directory(tmp_path: Path) -> None:
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.flow.report import generate_ros, write_design
    from mcsynth.robots.scenario import load_scenario

    result = run_flow(load_scenario(PAPER), FlowOptions())
    assert result.verdict == "validated"
    trees = []
    for name, arg in (("disk", None), ("memory", result)):
        d = tmp_path / name
        write_design(result, d, PAPER.read_text())
        got = generate_ros(d, result.machines, arg)
        assert got["status"] == "generated", got
        root = d / "ros" / "src"
        trees.append({str(p.relative_to(root)): p.read_bytes()
                      for p in sorted(root.rglob("*")) if p.is_file()})
    assert trees[0] == trees[1]
    tree = trees[1]
    cpp = [tree[f].decode() for f in sorted(tree) if f.startswith("mcsynth_control/src/strategies/")]
    from mcsynth.flow.report import _code_machines
    # robots whose machines are instances of one shared template run that template's
    # table, renamed (mcsynth.strategy.instance.shared_view): one file serves them all
    for r, m in _code_machines(result.machines, result.templates).items():
        t = build_table(m, r)
        # each robot's code machine is one of the strategy files, table for table
        assert any(np.array_equal(_hex_table(c, "kNext"), t.succ_node)
                   and np.array_equal(_hex_table(c, "kPtr"), t.ptr)
                   and np.array_equal(_hex_table(c, "kNodeKey"), t.node_key)
                   and np.array_equal(_hex_table(c, "kInitNode"), t.init_node) for c in cpp), r


@settings(max_examples=80, deadline=None)
@given(st.sampled_from([8, 16, 32, 64]), st.integers(0, 40), st.sampled_from([1, 5, 12]),
       st.integers(0, 2**31))
def test_hex_initializer_is_the_plain_format(bits: int, n: int, per_line: int, seed: int) -> None:
    from mcsynth.codegen.textfmt import hex_initializer

    rng = np.random.default_rng(seed)
    top = (1 << bits) - 1 if bits < 64 else (1 << 63) - 1
    vals = rng.integers(0, top, size=n, dtype=np.int64, endpoint=True)
    if n:
        vals[0] = top
    cells = [f"0x{int(x):0{bits // 4}x}," for x in vals]
    want = "".join("".join(cells[i:i + per_line]) + "\n" for i in range(0, n, per_line)) or "0\n"
    assert hex_initializer(vals, bits, per_line) == want
    if n:
        with pytest.raises(ValueError):
            hex_initializer(-vals - 1, bits, per_line)


@pytest.mark.parametrize("seed", range(4))
def test_table_of_a_shuffled_machine_is_the_table_of_the_sorted_one(seed: int) -> None:
    """Successors in any order (and duplicated keys) give the sorted, deduplicated table."""
    from mcsynth.strategy.mealy import by_input

    m = greedy_design().robots[0].strategy
    rng = np.random.default_rng(seed)
    to = m.trans_to.copy()
    for i in range(m.n_nodes):        # shuffle each node's successors
        a, b = int(m.trans_ptr[i]), int(m.trans_ptr[i + 1])
        to[a:b] = rng.permutation(to[a:b])
    shuffled = dataclasses.replace(m, trans_to=to)
    t_sorted, t_shuffled = build_table(by_input(shuffled)), build_table(shuffled)
    assert t_sorted.same_content(t_shuffled) and t_sorted.dropped == t_shuffled.dropped == 0
    # a repeated successor (same key twice) is dropped either way
    ptr = m.trans_ptr.copy()
    i = int(np.argmax(np.diff(ptr) > 0))
    to2 = np.insert(m.trans_to, int(ptr[i]), m.trans_to[int(ptr[i])])
    ptr[i + 1:] += 1
    dup = dataclasses.replace(m, trans_ptr=ptr, trans_to=to2)
    t_dup = build_table(dup)
    assert t_dup.dropped == 1 and t_dup.same_content(build_table(m))
