"""The engines-against-peers benchmark times the same span on our side as the peers' scripts.

mcsynth's cell reads and parses the spec file and decides realizability
(``timed_synthesis``); generated specs are written to a ``.mcs`` file first so
that parsing is part of the span for them too.  The verdict must be the
engine's own on the same spec, the parse time a part of the total.  The peers
themselves need their virtual environments and are left to the benchmark.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mcsynth.bench.peers_bench import _ours, load_bench_spec, spec_file, timed_synthesis
from mcsynth.synthesis.explicit import synthesize
from mcsynth.formats.load import load_module
from tests.conftest import CORPUS

GRID = CORPUS / "gr1c" / "examples_gridworld_env.spc"


def test_generated_spec_is_written_as_native_text_and_reads_back(tmp_path: Path) -> None:
    path = spec_file("robot:3", tmp_path)
    assert path.suffix == ".mcs" and path.parent == tmp_path
    again = load_module(path).contracts[0].to_spec()
    want = load_bench_spec("robot:3")
    assert [(v.name, v.domain.size) for v in again.variables] == \
        [(v.name, v.domain.size) for v in want.variables]
    assert synthesize(again, strategy=False).status == synthesize(want, strategy=False).status


def test_timed_span_includes_parsing_and_gives_the_engines_verdict(tmp_path: Path) -> None:
    path = spec_file("robot:3", tmp_path)
    got = timed_synthesis(path, "explicit", warm=None)
    assert got["verdict"] == synthesize(load_bench_spec("robot:3"), strategy=False).status.value
    assert 0.0 <= got["parse_seconds"] <= got["seconds"]


@pytest.mark.skipif(not GRID.is_file(), reason="the peers' corpus is not beside the checkout")
def test_corpus_cell_warms_up_in_the_files_format_and_agrees() -> None:
    got = _ours(f"file:{GRID}", "explicit")
    want = synthesize(load_module(GRID).contracts[0].to_spec(), strategy=False)
    assert got["verdict"] == want.status.value
    assert 0.0 <= got["parse_seconds"] <= got["seconds"]


def test_family_summary_over_the_specs_both_decided() -> None:
    from mcsynth.bench.peers_bench import family_summary
    rows = [
        {"family": "grid", "spec": "a", "explicit_s": 1.0, "omega_s": 2.0,
         "explicit_synth_s": 0.5, "omega_synth_s": 1.5},
        {"family": "grid", "spec": "b", "explicit_s": 0.5, "omega_s": 4.0},
        {"family": "grid", "spec": "c", "explicit_s": "timeout", "omega_s": 3.0},
        {"family": "lift", "spec": "d", "explicit_s": 2.0, "omega_s": "timeout"},
    ]
    (grid,) = family_summary(rows, "omega")        # lift: nothing both decided
    assert (grid["family"], grid["specs"], grid["of"]) == ("grid", 2, 3)
    assert grid["min"] == 2.0
    assert abs(grid["geomean"] - 4.0) < 1e-12      # sqrt(2 * 8)
    assert abs(grid["total"] - 6.0 / 1.5) < 1e-12
    assert grid["min_synth"] == 3.0 and abs(grid["geomean_synth"] - 3.0) < 1e-12


def test_the_timed_span_imports_nothing(tmp_path: Path) -> None:
    # in a fresh interpreter, as in the benchmark: a module imported on first use
    # inside the span (numpy's masked arrays, on the reduce lift's first np.unique)
    # would be timed as synthesis
    import json
    import subprocess
    import sys
    code = ("import json, sys; from mcsynth.bench.peers_bench import _ours; "
            "print(json.dumps(_ours(sys.argv[1], 'explicit')))")
    for loader in ("robot:3", f"file:{GRID}"):
        if loader.startswith("file:") and not GRID.is_file():
            continue
        out = subprocess.run([sys.executable, "-c", code, loader], capture_output=True,
                             text=True, check=True, timeout=120)
        got = json.loads(out.stdout.strip().splitlines()[-1])
        assert got["imported"] == [], (loader, got["imported"])
