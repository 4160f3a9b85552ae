"""The check benchmark times every statement and reports the verdicts it got."""

from __future__ import annotations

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
