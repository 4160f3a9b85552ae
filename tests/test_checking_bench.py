"""The check benchmark times every statement and reports the verdicts it got."""

from __future__ import annotations

from pathlib import Path

from conftest import ENCODINGS
from mcsynth.bench.check_bench import time_checks


def test_time_checks_covers_every_statement() -> None:
    rows, total = time_checks(ENCODINGS / "systems" / "pipeline_env_fails.mcs")
    assert [r.kind for r in rows] == ["refines"]
    (row,) = rows
    assert dict(row.verdicts) == {"impl": "FAILS", "env:Ctrl": "OK", "env:Plant": "FAILS"}
    assert row.queries >= 1 and 0 < row.seconds <= total
    assert row.row()["check"] == "Sys <= Ctrl || Plant"


def test_consistency_can_be_left_out() -> None:
    rows, _ = time_checks(ENCODINGS / "systems" / "pipeline.mcs", consistency=False)
    assert rows and all(r.kind != "consistent" for r in rows)
    assert all(v == "OK" for r in rows for _, v in r.verdicts)


def test_bench_files_hold_the_papers_obligations_and_the_generated_checks(tmp_path: Path) -> None:
    from mcsynth.bench.check_bench import bench_files, measure
    files = bench_files(ENCODINGS / "scenarios" / "table1_9_2_2.toml", tmp_path)
    paper = measure(files["paper"], "checks")
    # 5 compatibilities, C_S <= each of 4 parts (2 halves), the composition (impl + 4 parts)
    assert paper["obligations"] == 5 + 4 * 2 + 5
    # C_E assumes nothing (C_R's first command is free), so C_E's environment obligation
    # holds: 6 OK, the other 12 fail as the paper's decomposition does
    assert paper["verdicts"] == {"OK": 6, "FAILS": 12}
    system = measure(files["system"], "checks")
    assert set(system["verdicts"]) == {"OK"}
    cons = measure(files["system"], "consistency", budget=120)
    assert [r["verdict"] for r in cons["rows"]] == ["OK"] * 3
    # the world contract has no system goals: a controlled invariant decides it
    assert [r["engine"] for r in cons["rows"]] == ["explicit", "explicit", "invariant"]
