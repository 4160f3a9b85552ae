"""A smoke run of ``mcsynth bench`` on the smallest Table 1 rows writes complete results.

Also: Table 3 without ROS says so instead of failing (a real environment
without ROS: ``PATH`` holds no ``catkin_make``/``roscore``), and with ROS 1
installed, one row's generated packages run on a real roscore and agree
with the flow's simulation.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from mcsynth.bench.harness import Measured, machine_info, provenance_header, run_isolated
from mcsynth.cli.main import cli
from mcsynth.codegen.rosrun import ros_available


def _slow() -> int:
    import time
    time.sleep(30)
    return 1


def _fine(x: int) -> int:
    return x * 2


def _hog() -> int:
    return len(bytearray(4 * 2**30))  # 4 GiB more than the cap below allows


def _vm_gib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmSize:"):
            return int(line.split()[1]) / 2**20
    return 0.0


def test_run_isolated_times_out_and_returns() -> None:
    assert run_isolated(_slow, timeout=0.5).status == "timeout"
    m: Measured = run_isolated(_fine, 21, timeout=30)
    assert (m.status, m.value) == ("ok", 42)


def test_run_isolated_memory_cap_ends_in_an_error_not_swap() -> None:
    # the forked child starts with this process's address space: cap 1 GiB above it
    m = run_isolated(_hog, timeout=30, memory_gib=_vm_gib() + 1.0)
    assert m.status == "error" and "MemoryError" in m.error


def test_provenance_records_seed_load_and_machine() -> None:
    info = machine_info(seed=7)
    text = provenance_header(info)
    assert info["seed"] == 7 and "`--seed 7`" in text
    assert "cores" in text and "GiB" in text and "load" in text and "numpy" in text
    assert "seed" not in machine_info()


def _rows(path: Path) -> list[dict[str, str]]:
    return list(csv.DictReader(path.open()))


def test_bench_smoke_writes_tables(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # no -o: the tables go to results/smoke of the working directory; --json says the unit
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(cli, ["bench", "smoke", "--timeout", "5", "--json"])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["unit"] == "seconds" and len(data["table1"]) == 2
    tmp_path = tmp_path / "results" / "smoke"
    for name in ("table1.md", "table1.csv", "table2.md", "table2.csv", "table1.png",
                 "table3.md", "table3.csv", "scaling.md", "scaling.csv", "scaling_grid.png",
                 "scaling_robots.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = _rows(tmp_path / "table1.csv")
    assert [(r["cells"], r["robots"], r["targets"]) for r in rows] == [("9", "2", "2"), ("16", "1", "2")]
    for row in rows:
        assert row["dec_verdict"] == "validated"
        assert float(row["dec_total"]) > 0
    for name in ("table1.md", "table3.md", "scaling.md"):
        text = (tmp_path / name).read_text()
        assert "Commit" in text and "cores" in text and "--seed 0" in text, name
    # Table 3 of the smoke run: the flow's simulation only (no ROS unless --ros)
    t3 = _rows(tmp_path / "table3.csv")
    assert [r["status"] for r in t3] == ["simulated only"] * 2
    assert all(int(r["sim_steps"]) > 0 and r["messages"] == "" for r in t3)
    assert "not run (`--no-ros`)" in (tmp_path / "table3.md").read_text()


def test_table3_without_ros_says_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # an environment without ROS: nothing on PATH (catkin_make, roscore not found)
    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    assert not ros_available()
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["bench", "paper", "--rows", "16_1_2", "--timeout", "5",
                                 "--no-plots", "-o", str(out), "-q"])
    assert r.exit_code == 0, r.output
    assert "ROS 1 is not installed" in r.output
    assert "ROS 1 is not installed here" in (out / "table3.md").read_text()
    (row,) = _rows(out / "table3.csv")
    assert row["status"] == "simulated only" and int(row["sim_steps"]) > 0
    assert row["paper_steps"] == "7" and row["paper_messages"] == "39"


def test_bench_paper_validates_on_dask(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["bench", "paper", "--rows", "16_1_2", "--executor", "dask",
                                 "--timeout", "2", "--no-plots", "--no-ros", "-o", str(tmp_path),
                                 "-q"])
    assert r.exit_code == 0, r.output
    rows = _rows(tmp_path / "table1.csv")
    assert [row["dec_verdict"] for row in rows] == ["validated"]


def test_bench_paper_robust_fallback_where_plain_contracts_fail(tmp_path: Path) -> None:
    # 16/4/6: the paper's robot contracts fail validation; the robust ones validate,
    # and Table 3 takes that design
    r = CliRunner().invoke(cli, ["bench", "paper", "--rows", "16_4_6", "--timeout", "1",
                                 "--no-plots", "--no-ros", "-o", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    (row,) = _rows(tmp_path / "table1.csv")
    assert (row["dec_verdict"], row["rob_verdict"]) == ("fails", "validated")
    (t3,) = _rows(tmp_path / "table3.csv")
    assert t3["contracts"] == "robust" and int(t3["sim_steps"]) > 0


@pytest.mark.ros
@pytest.mark.slow   # one catkin build (~30-50 s on 2 shared cores)
@pytest.mark.skipif(not ros_available(), reason="ROS 1 (catkin_make, roscore) not installed")
def test_table3_row_runs_on_a_real_roscore(tmp_path: Path) -> None:
    r = CliRunner().invoke(cli, ["bench", "paper", "--rows", "16_1_2", "--timeout", "5",
                                 "--no-plots", "-o", str(tmp_path), "-q"])
    assert r.exit_code == 0, r.output
    (row,) = _rows(tmp_path / "table3.csv")
    assert row["status"] == "completed", row
    # the recorded run is the flow's simulation, round for round
    assert row["agrees"] == "yes" and row["steps"] == row["sim_steps"]
    assert row["rounds"] == row["sim_rounds"]
    # lock-step messages: per round the world state and the mission's answer, then per
    # robot one input and one answer, except in the final round (one robot here)
    k = int(row["rounds"])
    assert int(row["messages"]) == 2 * (k + 1) + 2 * 1 * k
    assert float(row["build_s"]) > 0 and float(row["launch_s"]) > 0
    # the Turtlebot3 deployment drove the same cells: at least the straight-line time of
    # its moves at the Burger's top speed (0.5 m cells, 0.22 m/s)
    assert "incomplete" not in row["status"]
    assert float(row["tb_driving_s"]) >= int(row["steps"]) * 0.5 / 0.22 * 0.99


def test_driving_seconds_counts_the_busiest_robot_per_round() -> None:
    from mcsynth.bench.codegen_bench import driving_seconds
    data = {"/environment/state": [{"t": 0.0}, {"t": 1.0}, {"t": 2.0}],
            "/r01/odom": [{"t": 0.1, "v": 0.2, "w": 0}, {"t": 0.2, "v": 0, "w": 1.0},
                          {"t": 0.3, "v": 0, "w": 0}],          # at rest: not driving
            "/r02/odom": [{"t": 0.3, "v": 0.1, "w": 0}, {"t": 1.5, "v": 0.1, "w": 0}]}
    # round 0: robot 1 two ticks, robot 2 one; round 1: robot 2 one tick
    assert driving_seconds(data, 2, 0.05) == pytest.approx(3 * 0.05)
    assert driving_seconds({}, 2, 0.05) != driving_seconds({}, 2, 0.05)   # NaN: no rounds
