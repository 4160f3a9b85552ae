"""The fast writers of the design directory give the text of their plain definitions.

The strategy JSON (:func:`encode_strategy`, cells laid out in numpy) must be
the text ``json.dumps`` gives each node object, one node a line; the DOT
text (rows of byte matrices) must be that of a per-node f-string; both are
checked on random machines: nodes without successors, negative and enum
values, no rgrad, no variables, node counts across the digit table's
threshold and several digit widths.  The JSON also reads back to the same
machine.  The map picture's polygons (target stars), filled with every edge
at once, are the edge-by-edge even-odd fill.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mcsynth.formats.dot import _esc, _show, mealy_to_dot
from mcsynth.formats.strategy_json import (
    _header, dumps_strategy, encode_strategy, format_rows, loads_strategy, word_table,
)
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.robots.raster import Canvas
from mcsynth.strategy.mealy import Mealy

_DOMAINS = [BOOL, Domain.int_range(0, 3), Domain.int_range(-12, 130), Domain.int_range(5, 5),
            Domain.enum(["stay", "up", "down"]), Domain.int_range(0, 24)]


def _machine(seed: int, n: int, n_in: int, n_out: int, max_deg: int, rgrad: bool) -> Mealy:
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(_DOMAINS), size=n_in + n_out)
    ins = tuple(Variable(f"i{j}", _DOMAINS[d], "env") for j, d in enumerate(pick[:n_in]))
    outs = tuple(Variable(f"o{j}", _DOMAINS[d], "sys") for j, d in enumerate(pick[n_in:]))
    cols = [rng.integers(v.domain.lo, v.domain.hi + 1, size=n) for v in ins + outs]
    state = np.stack(cols, axis=1) if cols else np.zeros((n, 0), dtype=np.int64)
    deg = rng.integers(0, max_deg + 1, size=n)
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(deg, out=ptr[1:])
    to = rng.integers(0, max(n, 1), size=int(ptr[-1]))
    initial = np.unique(rng.integers(0, max(n, 1), size=min(n, 5))) if n else np.zeros(0)
    rg = rng.integers(-1, 3 * n + 2, size=n) if rgrad else None
    return Mealy(ins, outs, state.astype(np.int64), rng.integers(0, 12, size=n).astype(np.int64),
                 initial.astype(np.int64), ptr, to.astype(np.int64),
                 None if rg is None else rg.astype(np.int64), {"engine": "test", "k": [1, 2]})


_DATE = re.compile(rb'"date": "[^"]*"')


def _undated(text: str | bytes | bytearray) -> bytes:
    """``text`` with its ``date`` field blanked: the writer and the reference
    each read the clock, and under load they may straddle a second."""
    raw = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    return _DATE.sub(b'"date": ""', raw, count=1)


def _reference_json(m: Mealy, extra: str) -> str:
    head = json.dumps(_header(m, extra), indent=1)[:-2]
    initial = set(m.initial.tolist())
    lines = []
    for i in range(m.n_nodes):
        node = {"state": m.state[i].tolist(), "mode": int(m.mode[i]),
                "rgrad": int(m.rgrad[i]) if m.rgrad is not None else -1,
                "initial": i in initial, "trans": m.successors(i).tolist()}
        lines.append(f'  "{i}": ' + json.dumps(node))
    return head + ',\n "nodes": {\n' + ",\n".join(lines) + "\n }\n}\n"


def _reference_dot(m: Mealy, name: str, max_nodes: int | None) -> str:
    n = m.n_nodes if max_nodes is None else min(m.n_nodes, max_nodes)
    initial = sorted(set(m.initial.tolist()))
    k = len(m.inputs)
    out = [f'digraph "{_esc(name)}" {{', "  rankdir=LR;",
           '  node [shape=box, style=rounded, fontname="monospace", fontsize=10];']
    if initial:
        out.append('  __start [shape=point, label=""];')
    for i in range(n):
        words = [_esc(f"{v.name}={_show(v.domain.decode(int(c)))}")
                 for v, c in zip(m.variables, m.state[i])]
        label = f"{i}  (mode {int(m.mode[i])})"
        if k:
            label += "\\n" + " ".join(words[:k])
        if len(words) > k:
            label += "\\n" + ("/ " if k else "") + " ".join(words[k:])
        out.append(f'  n{i} [label="{label}"' + (", peripheries=2" if i in initial else "") + "];")
    out += [f"  __start -> n{i};" for i in initial if i < n]
    out += [f"  n{i} -> n{j};" for i in range(n) for j in m.successors(i).tolist() if j < n]
    if n < m.n_nodes:
        out.append(f'  __more [shape=plaintext, label="... {m.n_nodes - n} more nodes"];')
    out.append("}")
    return "\n".join(out) + "\n"


_CASES = st.tuples(st.integers(0, 2**31), st.sampled_from([0, 1, 2, 9, 37, 130]),
                   st.integers(0, 3), st.integers(0, 3), st.sampled_from([0, 1, 4, 12]),
                   st.booleans())


@settings(max_examples=60, deadline=None)
@given(_CASES)
def test_strategy_json_is_json_dumps_of_each_node(case: tuple[int, int, int, int, int, bool]) -> None:
    m = _machine(*case)
    text = dumps_strategy(m, extra="robot \u00e9 \"r1\"")
    assert _undated(text) == _undated(_reference_json(m, "robot \u00e9 \"r1\""))
    assert _undated(encode_strategy(m, "x")) == _undated(_reference_json(m, "x"))
    back = loads_strategy(text, "t.json", m.variables)
    for f in ("state", "mode", "initial", "trans_ptr", "trans_to"):
        assert np.array_equal(getattr(back, f), getattr(m, f)), f


@pytest.mark.parametrize("n,max_deg", [(4095, 3), (4096, 3), (5000, 40), (12000, 1), (1000, 0)])
def test_strategy_json_large_machines(n: int, max_deg: int) -> None:
    # past 4095 numbers the digits come from a table of 0..n-1; node ids of 1-5 digits
    m = _machine(n, n, 2, 2, max_deg, rgrad=n % 2 == 0)
    assert _undated(encode_strategy(m, "big")) == _undated(_reference_json(m, "big"))


@settings(max_examples=60, deadline=None)
@given(_CASES, st.sampled_from([None, 0, 1, 5, 2000]))
def test_dot_is_the_per_node_text(case: tuple[int, int, int, int, int, bool],
                                  max_nodes: int | None) -> None:
    m = _machine(*case)
    assert mealy_to_dot(m, 'r"1', max_nodes) == _reference_dot(m, 'r"1', max_nodes)


def test_dot_large_machine_truncated() -> None:
    m = _machine(3, 6000, 3, 2, 6, True)
    assert mealy_to_dot(m, "big", 2000) == _reference_dot(m, "big", 2000)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.integers(-10**12, 10**12), st.integers(0, 3)), min_size=0,
                max_size=60))
def test_format_rows_with_words(rows: list[tuple[int, int]]) -> None:
    words = ["", "a=true", "\u00fcber", "x\\\"y"]
    nums = np.asarray([r[0] for r in rows], dtype=np.int64)
    codes = np.asarray([r[1] for r in rows], dtype=np.int64)
    got = format_rows(["<", nums, " ", (word_table(words), codes), ">\n"])
    assert got == "".join(f"<{a} {words[c]}>\n" for a, c in rows)


def _polygon_mask_by_edges(cv: Canvas, pts: list[tuple[float, float]]) -> np.ndarray:
    """The even-odd fill of ``pts``, one edge at a time (the plain definition)."""
    px = np.asarray([p[0] for p in pts], dtype=np.float32)
    py = np.asarray([p[1] for p in pts], dtype=np.float32)
    bx = cv._box(float(px.min()), float(py.min()), float(px.max()), float(py.max()))
    xs, ys = cv._grid(bx)
    inside = np.zeros((ys.shape[0], xs.shape[1]), dtype=bool)
    for i in range(len(pts)):
        xa, ya, xb, yb = px[i - 1], py[i - 1], px[i], py[i]
        if ya == yb:
            continue
        crosses = (ys > min(ya, yb)) & (ys <= max(ya, yb))
        inside ^= crosses & (xs < xa + (ys - ya) * (xb - xa) / (yb - ya))
    full = np.ones((cv.height * cv.ss, cv.width * cv.ss, 3), dtype=np.float32)
    full[bx[1]:bx[3], bx[0]:bx[2]][inside] = 0.0
    return full


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 80), st.integers(0, 60)), min_size=3, max_size=12),
       st.sampled_from([1, 2, 3]))
def test_polygon_fill_is_the_edge_by_edge_even_odd_rule(corners: list[tuple[int, int]],
                                                        ss: int) -> None:
    pts = [(x / 2.0 + 0.25, y / 2.0) for x, y in corners]   # shared and horizontal edges too
    cv = Canvas(48, 36, ss=ss)
    cv.polygon(pts, (0.0, 0.0, 0.0))
    assert np.array_equal(cv.hi, _polygon_mask_by_edges(Canvas(48, 36, ss=ss), pts))


def test_design_writer_thread_writes_in_order_and_reports_errors(tmp_path: Path) -> None:
    from mcsynth.flow.report import _Writer

    w = _Writer()
    for i in range(20):
        w.put(tmp_path / "d" / f"f{i % 3}.txt", f"version {i}\n".encode())
    w.close()
    # the last write of each file wins, as with writes in the caller's thread
    assert [(tmp_path / "d" / f"f{k}.txt").read_text() for k in range(3)] == \
        ["version 18\n", "version 19\n", "version 17\n"]
    (tmp_path / "file").write_text("x")
    w = _Writer()
    w.put(tmp_path / "file" / "below.txt", b"y")      # a file cannot hold a file
    w.put(tmp_path / "after.txt", b"z")
    with pytest.raises(OSError):
        w.close()
    assert not (tmp_path / "after.txt").exists()       # nothing is written after an error
