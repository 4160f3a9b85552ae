"""The flow's faster writers and code generator give the general path's output.

* the printer's own list of reserved words is the parser's (the printer no
  longer imports the parser, and with it lark);
* the ROS table's sort of transitions by (node, input key) keeps the first
  of equal pairs, as the general lexicographic sort does, whether the rows
  come sorted already or not;
* run_flow moves the contracts out of the cyclic collector's sight while it
  runs (gc.freeze) and restores the collector when it returns, also when it
  fails, and leaves a caller's own freeze alone;
* the benchmark's CPU step clock runs the same command and tabulates it apart;
* a robust flow imports neither lark nor numpy's masked arrays (a plain
  np.unique loads those, ~20 ms, the first time), nor numpy.random, nor the
  SAT encoder of the one-player search it does not try (tens of ms to
  compile in a fresh process).
"""

from __future__ import annotations

import gc

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mcsynth.codegen.table import _dedupe_sorted
from mcsynth.logic import printer
from mcsynth.logic.parser import parse_text
from mcsynth.logic.tokens import RESERVED
from mcsynth.logic.ast import Name, Op
from mcsynth.logic.domains import BOOL, Variable
from mcsynth.logic.spec import Assertion, Clause, Contract


def test_printer_reserved_words_are_the_parsers() -> None:
    assert printer._RESERVED == frozenset(RESERVED)


def test_a_reserved_label_is_left_out_and_the_text_parses_back() -> None:
    x = Variable("x", BOOL, "env")
    clauses = tuple(Clause(Op("->", (Name("x"), Name("x", True))), name=w)
                    for w in sorted(RESERVED)[:5]) + (Clause(Name("x"), name="ok_label"),)
    c = Contract("C", (x,), (), Assertion(safety=clauses[:-1], justice=clauses[-1:]), Assertion())
    text = printer.format_contract(c)
    assert "ok_label: " in text
    for w in sorted(RESERVED)[:5]:
        assert f"{w}: " not in text
    back = parse_text(text).contracts[0]
    assert [cl.formula for cl in back.assumptions.safety] == [cl.formula for cl in clauses[:-1]]


def _dedupe_reference(node: np.ndarray, key: np.ndarray, target: np.ndarray) -> tuple[
        list[int], list[int], list[int], int]:
    order = np.lexsort((key, node))
    seen: set[tuple[int, int]] = set()
    out: tuple[list[int], list[int], list[int]] = ([], [], [])
    for i in order.tolist():
        k = (int(node[i]), int(key[i]))
        if k in seen:
            continue
        seen.add(k)
        out[0].append(k[0])
        out[1].append(k[1])
        out[2].append(int(target[i]))
    return out[0], out[1], out[2], int(node.size) - len(out[0])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 9), st.integers(0, 50)), max_size=40),
       st.booleans())
def test_table_dedupe_keeps_the_first_of_equal_pairs(rows: list[tuple[int, int, int]],
                                                     presort: bool) -> None:
    if presort:
        rows = sorted(rows, key=lambda r: (r[0], r[1]))
    node = np.asarray([r[0] for r in rows], dtype=np.int64)
    key = np.asarray([r[1] for r in rows], dtype=np.int64)
    tgt = np.asarray([r[2] for r in rows], dtype=np.int64)
    n, k, t, dropped = _dedupe_sorted(node, key, tgt, 10)
    assert (n.tolist(), k.tolist(), t.tolist(), dropped) == _dedupe_reference(node, key, tgt)


def _small_flow() -> tuple[object, object]:
    from conftest import ENCODINGS
    from mcsynth.flow.pipeline import FlowOptions
    from mcsynth.robots.scenario import load_scenario
    return load_scenario(ENCODINGS / "scenarios" / "table1_9_2_2.toml"), FlowOptions()


def test_run_flow_restores_the_collector() -> None:
    from mcsynth.flow import pipeline
    scen, opts = _small_flow()
    seen: list[int] = []
    real = pipeline._shared

    def spy(*args: object, **kw: object) -> object:
        seen.append(gc.get_freeze_count())      # the contracts are frozen by now
        return real(*args, **kw)                # type: ignore[arg-type]

    gc.unfreeze()           # from a collector nothing froze (another test may have)
    pipeline._shared = spy                      # type: ignore[assignment]
    try:
        res = pipeline.run_flow(scen, opts)     # type: ignore[arg-type]
    finally:
        pipeline._shared = real                 # type: ignore[assignment]
    assert res.verdict == "validated"
    assert seen and seen[0] > 0
    assert gc.get_freeze_count() == 0


def test_run_flow_unfreezes_on_errors_and_keeps_a_callers_freeze() -> None:
    from mcsynth.errors import TimeoutExpired
    from mcsynth.flow import pipeline
    scen, opts = _small_flow()
    gc.unfreeze()
    with pytest.raises(TimeoutExpired):
        pipeline.run_flow(scen, pipeline.FlowOptions(timeout=1e-9))   # type: ignore[arg-type]
    assert gc.get_freeze_count() == 0
    gc.freeze()
    try:
        held = gc.get_freeze_count()
        pipeline.run_flow(scen, opts)           # type: ignore[arg-type]
        # still frozen, and nothing more (frozen objects may have been freed meanwhile)
        assert 0 < gc.get_freeze_count() <= held
    finally:
        gc.unfreeze()


def test_bench_cpu_step_clock_runs_the_command_and_is_tabulated_apart() -> None:
    from pathlib import Path

    from conftest import ENCODINGS
    from mcsynth.bench import flow_speed
    root = Path(flow_speed.__file__).resolve().parent.parent.parent
    scen = Path(ENCODINGS) / "scenarios" / "table1_9_2_2.toml"
    row = flow_speed.run_once(root, scen, robust=False, cpu_steps=True)
    assert row["clock"] == "cpu" and row["verdict"] == "validated"
    # CPU seconds of the steps fit in the command's CPU seconds
    assert 0 < row["total_s"] <= row["cpu_s"] + 0.01
    rows = [{"code": "after", "run": 1, **row},
            {"code": "after", "run": 1, **dict(row, clock="wall", total_s=9.0)}]
    text = flow_speed.markdown(rows, scen)
    assert "### The same runs on the CPU step clock" in text
    assert "| after | 1 | 9.000 |" in text and f"| after | 1 | {row['total_s']:.3f} |" in text
    assert "Median seconds per step:" in text


def test_robust_flow_imports_no_masked_arrays_nor_lark(tmp_path: "Path") -> None:
    unwanted = ("numpy.ma", "lark", "numpy.random", "mcsynth.engines.bounded",
                "mcsynth.engines.oneplayer", "mcsynth.engines.sat_encoder", "pysat")
    import subprocess
    import sys
    from tests.conftest import ENCODINGS
    code = ("import sys; from mcsynth.robots.scenario import load_scenario; "
            "from mcsynth.flow.pipeline import FlowOptions, run_flow; "
            "r = run_flow(load_scenario(sys.argv[1]), FlowOptions(robust=True)); "
            "print(r.verdict.value if hasattr(r.verdict, 'value') else r.verdict); "
            "print(' '.join(m for m in sys.argv[2:] if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code,
                          str(ENCODINGS / "scenarios" / "paper_fig2.toml"), *unwanted],
                         capture_output=True, text=True, timeout=300, check=True)
    verdict, _, loaded = out.stdout.partition("\n")
    assert verdict == "validated" and loaded.strip() == "", out.stdout
