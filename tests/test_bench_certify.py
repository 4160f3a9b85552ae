"""``mcsynth bench certify`` on a small subset: SPIN confirms the strategies, refuses broken ones.

The benchmark runs as a real process (synth, verify --with spin, flow
--certify spin, all real SPIN runs); the subset is two corpus specs -- one
where the first output change still satisfies the spec, one without
guarantees, broken by a dropped transition -- and the robot machines of
table1_9_2_2.  :func:`break_machine` is checked on its own: one transition
changed, the same one every time, refused by mcsynth's checker.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import CORPUS
from mcsynth.bench.certify_bench import COLUMNS, break_machine
from mcsynth.synthesis.explicit import synthesize
from mcsynth.formats.load import load_module, pick_contract
from mcsynth.strategy.verify import verify

pytestmark = pytest.mark.skipif(shutil.which("spin") is None or shutil.which("gcc") is None,
                                reason="SPIN (Debian package spin) and gcc are needed")

# the corpus lies beside the checkout; MCSYNTH_CORPUS names it from elsewhere
GR1C = Path(os.environ.get("MCSYNTH_CORPUS", str(CORPUS))) / "gr1c"
SPECS = ["examples_trivial.spc", "tests_specs_empty.spc"]


def _need_corpus() -> None:
    if not all((GR1C / s).is_file() for s in SPECS):
        pytest.skip("peer corpus not present")


def _spec(name: str):  # type: ignore[no-untyped-def]
    return pick_contract(load_module(str(GR1C / name)), None).to_spec()


def test_the_bench_confirms_real_strategies_and_refuses_broken_ones(tmp_path: Path) -> None:
    _need_corpus()
    out = tmp_path / "res"
    r = subprocess.run([sys.executable, "-m", "mcsynth", "bench", "certify", "--specs",
                        ",".join(SPECS), "--rows", "table1_9_2_2", "--corpus", str(GR1C.parent),
                        "--jobs", "2", "-o", str(out), "--json"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["disagree"] == [] and res["unfinished"] == [] and res["skipped"] == []
    rows = {x["name"]: x for x in res["rows"]}
    assert set(rows) == {"examples_trivial", "tests_specs_empty", "table1_9_2_2"}
    for name in ("examples_trivial", "tests_specs_empty"):
        row = rows[name]
        assert (row["spin"], row["mcsynth"]) == ("holds", "holds"), row
        assert (row["broken"], row["broken_mcsynth"]) == ("fails", "fails"), row
        assert row["spin_states"] > 0 and row["spin_seconds"] > 0
    # the first output change of examples_trivial still satisfies it: said so
    assert "1 earlier candidate(s) still satisfied" in rows["examples_trivial"]["mutation"]
    # no guarantee to break: the dropped transition is the break
    assert "dropped" in rows["tests_specs_empty"]["mutation"]
    row = rows["table1_9_2_2"]
    assert row["spin"] == "holds (2/2)" and row["mcsynth"] == "holds (2/2)"
    assert row["broken"] == "fails" and row["broken_mcsynth"] == "fails"
    robots = res["robots"]
    assert [x["robot"] for x in robots] == ["r1", "r2"]
    assert all(x["contract"].startswith("C_Rrobust_") and x["spin"] == "holds" for x in robots)
    assert all(x["spin_states"] > x["states"] for x in robots)   # SPIN explored the loop
    # the committed formats: Markdown with the columns, CSV with the same rows
    md = (out / "spin_certificates.md").read_text(encoding="utf-8")
    assert all(h in md for _, h in COLUMNS)
    assert "| table1_9_2_2 | 152 / 152 | holds (2/2) | holds (2/2) | fails |" in md
    with open(out / "spin_certificates.csv", encoding="utf-8", newline="") as f:
        table = list(csv.DictReader(f))
    assert [t["name"] for t in table] == ["examples_trivial", "tests_specs_empty", "table1_9_2_2"]
    assert {t["broken"] for t in table} == {"fails"}
    assert not list(out.glob(".*tmp*"))          # written atomically: no temp file left
    # --join: the rows of runs as one table, a name run twice counted once
    (tmp_path / "run.json").write_text(r.stdout, encoding="utf-8")
    j = subprocess.run([sys.executable, "-m", "mcsynth", "bench", "certify", "--join",
                        str(tmp_path / "run.json"), "--join", str(tmp_path / "run.json"),
                        "-o", str(tmp_path / "joined"), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert j.returncode == 0, j.stderr
    assert [x["name"] for x in json.loads(j.stdout)["rows"]] == [t["name"] for t in table]
    assert (tmp_path / "joined" / "spin_certificates.md").read_text(encoding="utf-8") \
        .split("Written by", 1)[1] == md.split("Written by", 1)[1]   # but for provenance


def test_break_machine_changes_one_transition_the_same_way_every_time() -> None:
    _need_corpus()
    spec = _spec("examples_counter.spc")
    m = synthesize(spec).strategy
    assert m is not None and verify(m, spec).ok
    a, b = break_machine(m, spec), break_machine(m, spec)
    assert a is not None and b is not None and a.what == b.what and a.passed == b.passed
    bad = a.mealy
    assert not verify(bad, spec).ok
    # one new node: a copy of one transition's target, answering other outputs
    assert bad.n_nodes == m.n_nodes + 1
    changed = [u for u in range(m.n_nodes)
               if list(m.successors(u)) != list(bad.successors(u))]
    assert len(changed) == 1
    u = changed[0]
    was, now = list(m.successors(u)), list(bad.successors(u))
    diff = [i for i in range(len(was)) if was[i] != now[i]]
    assert len(was) == len(now) and len(diff) == 1 and now[diff[0]] == m.n_nodes
    j, k = was[diff[0]], len(m.inputs)
    assert np.array_equal(bad.state[m.n_nodes, :k], m.state[j, :k])       # same inputs
    assert not np.array_equal(bad.state[m.n_nodes, k:], m.state[j, k:])   # other outputs
    assert list(bad.successors(m.n_nodes)) == list(m.successors(j))        # same successors


def test_unknown_spec_names_are_one_line_errors(tmp_path: Path) -> None:
    r = subprocess.run([sys.executable, "-m", "mcsynth", "bench", "certify", "--specs",
                        "no_such.spc", "--rows", "none", "--corpus", str(GR1C.parent),
                        "-o", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 1
    assert "no realizable corpus spec named no_such.spc" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_search_cut_short_by_memory_is_no_proof() -> None:
    """pan prints "errors: 0" when it stops at its memory bound: that must read *unknown*."""
    _need_corpus()
    from mcsynth.checking.spin import check_with_spin
    spec = _spec("examples_counter.spc")
    m = synthesize(spec).strategy
    assert m is not None
    assert check_with_spin(m, spec, timeout=300).status == "holds"
    # pan's hash table alone takes 32 MB: a 16 MB bound stops it before the first state
    v = check_with_spin(m, spec, timeout=300, memory_mb=16)
    assert v.status == "unknown" and "memory" in v.message
