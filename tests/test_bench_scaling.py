"""The scaling sweep (``mcsynth bench scaling``): instances, the ladder rule, the results.

* the generated instances: deterministic in the seed, connected free cells,
  the committed seed-0 files equal to the generator;
* the ladder rule: after a method's first failure, every instance at least
  as large is not run (a time-out too short for anything stops the ladder at
  its first rung);
* a tiny sweep: holistic engines agree with each other, the decomposed flow
  validates, the results files and plots are written;
* :func:`mcsynth.bench.codegen_bench.sync_tree` rewrites only changed files.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest
from click.testing import CliRunner

from mcsynth.bench.codegen_bench import sync_tree
from mcsynth.bench.scaling import (LADDER, SCENARIOS, Instance, ScalingOptions, bench_scaling,
                                   committed_path, scenario_text)
from mcsynth.cli.main import cli
from mcsynth.errors import McsynthError
from mcsynth.robots.scenario import load_scenario, parse_scenario


def test_committed_instances_are_the_generators_seed_0() -> None:
    names = {i.name for i in LADDER}
    assert {p.stem for p in SCENARIOS.glob("scaling_*.toml")} == names
    for inst in LADDER:
        assert committed_path(inst).read_text() == scenario_text(inst, 0), inst.name


@pytest.mark.parametrize("inst", [Instance("t", 10, 10, 10, 30), Instance("t", 20, 20, 5, 15),
                                  Instance("t", 3, 3, 4, 2)], ids=lambda i: i.label)
def test_generated_instance_is_a_valid_scenario(inst: Instance) -> None:
    s = parse_scenario(scenario_text(inst, 3))
    g = s.grid
    assert (g.cols, g.rows, len(s.robots), len(s.targets)) == (
        inst.width, inst.height, inst.robots, inst.targets)
    assert len(g.components()) == 1            # every free cell reachable
    cells = [r.initial[0] for r in s.robots] + [t.cell for t in s.targets]
    assert len(set(cells)) == len(cells) and not set(cells) & g.obstacles
    assert len(g.obstacles) == (inst.cells // 10 if inst.cells > 25 else 0)


def test_instances_depend_on_the_seed_only() -> None:
    inst = Instance("t", 10, 10, 4, 12)
    assert scenario_text(inst, 1) == scenario_text(inst, 1)
    assert scenario_text(inst, 1) != scenario_text(inst, 2)
    # the family name does not enter the draw: a rung shared by two ladders is one instance
    assert scenario_text(Instance("a", 10, 10, 4, 12), 5) == scenario_text(
        Instance("b", 10, 10, 4, 12), 5)


def test_covers_is_the_product_order() -> None:
    a, b = Instance("x", 4, 4, 2, 2), Instance("y", 5, 4, 2, 3)
    assert b.covers(a) and not a.covers(b) and a.covers(a)
    assert not Instance("z", 10, 10, 1, 1).covers(a)


def test_ladder_stops_at_the_first_failure(tmp_path: Path) -> None:
    # a time-out nothing meets: the first rung times out, every larger one is not run,
    # a rung not covering it still runs
    ladder = (Instance("grid", 2, 2, 1, 1), Instance("grid", 3, 2, 1, 2),
              Instance("grid", 20, 20, 1, 2), Instance("one", 2, 1, 1, 1))
    res = bench_scaling(ScalingOptions(ladder=ladder, engines=("explicit",), timeout=0.01,
                                       decomposed=False, plots=False, out=tmp_path))
    runs = [r["explicit_run"] for r in res["rows"]]
    assert runs[0] == "timeout" and runs[1:3] == ["skipped", "skipped"]
    assert res["rows"][1]["explicit_verdict"] == "not run (≥ 2x2/1/1)"
    assert runs[3] == "timeout"      # 2x1 has fewer cells than 2x2: tried on its own
    assert res["largest"] == {"explicit": None}


def test_tiny_sweep_engines_agree_and_flow_validates(tmp_path: Path) -> None:
    ladder = (Instance("grid", 2, 2, 1, 1), Instance("grid", 3, 2, 1, 2))
    res = bench_scaling(ScalingOptions(ladder=ladder, engines=("explicit", "bdd"), timeout=60,
                                       flow_timeout=60, out=tmp_path, seed=0))
    assert res["disagreements"] == []
    for r in res["rows"]:
        assert r["explicit_verdict"] == r["bdd_verdict"] == "realizable", r
        assert r["dec_verdict"] == "validated" and r["dec_contracts"] == "plain"
        assert r["explicit_s"] > 0 and r["dec_s"] > 0
    assert res["largest"] == {"explicit": "3x2/1/2", "bdd": "3x2/1/2"}
    rows = list(csv.DictReader((tmp_path / "scaling.csv").open()))
    assert [r["instance"] for r in rows] == ["2x2/1/1", "3x2/1/2"]
    text = (tmp_path / "scaling.md").read_text()
    assert "Commit" in text and "--seed 0" in text and "No two engines" in text
    for png in ("scaling_grid.png", "scaling_robots.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_scaling_cli_checks_its_arguments(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["bench", "scaling", "--ladder", "nope", "-o", str(tmp_path)])
    assert r.exit_code == 2 and "unknown ladder" in r.output
    r = CliRunner().invoke(cli, ["bench", "scaling", "--engines", "nope", "-o", str(tmp_path)])
    assert r.exit_code == 2 and "unknown engine" in r.output


def test_sync_tree_rewrites_only_what_changed(tmp_path: Path) -> None:
    src = tmp_path / "src"
    assert sync_tree({"a/x.h": "1", "a/y.cpp": "2", "b/z": "3"}, src) == 3
    old = {p: p.stat().st_mtime_ns for p in src.rglob("*") if p.is_file()}
    for p in old:
        os.utime(p, ns=(1, 1))    # an old mtime: a rewrite would show
    assert sync_tree({"a/x.h": "1", "a/y.cpp": "22"}, src) == 1
    assert (src / "a" / "x.h").stat().st_mtime_ns == 1
    assert (src / "a" / "y.cpp").read_text() == "22"
    assert not (src / "b").exists()          # stale files and emptied folders removed
    with pytest.raises(McsynthError):
        sync_tree({"../evil": "x"}, src)


def test_committed_small_instances_load() -> None:
    for inst in LADDER:
        if inst.cells <= 25:
            s = load_scenario(committed_path(inst))
            assert s.name == inst.name
