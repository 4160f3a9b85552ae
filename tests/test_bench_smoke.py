"""A smoke run of ``mcsynth bench`` on the smallest Table 1 rows writes complete results."""

from __future__ import annotations

import csv
from pathlib import Path

from click.testing import CliRunner

from mcsynth.bench.harness import Measured, run_isolated
from mcsynth.cli.main import cli


def _slow() -> int:
    import time
    time.sleep(30)
    return 1


def _fine(x: int) -> int:
    return x * 2


def test_run_isolated_times_out_and_returns() -> None:
    assert run_isolated(_slow, timeout=0.5).status == "timeout"
    m: Measured = run_isolated(_fine, 21, timeout=30)
    assert (m.status, m.value) == ("ok", 42)


def test_bench_smoke_writes_tables(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["bench", "smoke", "-o", str(tmp_path), "--timeout", "5"])
    assert r.exit_code == 0, r.output
    for name in ("table1.md", "table1.csv", "table2.md", "table2.csv", "table1.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = list(csv.DictReader((tmp_path / "table1.csv").open()))
    assert [(r["cells"], r["robots"], r["targets"]) for r in rows] == [("9", "2", "2"), ("16", "1", "2")]
    for row in rows:
        assert row["dec_verdict"] == "validated"
        assert float(row["dec_total"]) > 0
    text = (tmp_path / "table1.md").read_text()
    assert "Commit" in text and "cores" in text  # provenance recorded


def test_bench_paper_validates_on_dask(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["bench", "paper", "--rows", "16_1_2", "--executor", "dask",
                                 "--timeout", "2", "--no-plots", "-o", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    rows = list(csv.DictReader((tmp_path / "table1.csv").open()))
    assert [row["dec_verdict"] for row in rows] == ["validated"]
