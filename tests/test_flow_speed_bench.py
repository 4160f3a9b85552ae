"""The flow_speed benchmark: what it measures and how it tabulates it."""

from __future__ import annotations

from pathlib import Path

from conftest import ENCODINGS
from mcsynth.bench import flow_speed


def test_one_run_reports_the_flow_steps_and_the_command_cpu() -> None:
    root = Path(flow_speed.__file__).resolve().parent.parent.parent
    row = flow_speed.run_once(root, Path(ENCODINGS) / "scenarios" / "table1_9_2_2.toml",
                              robust=False)
    assert row["verdict"] in ("validated", "fails")
    steps = [row[f"{k}_s"] for k in flow_speed.STEP_KEYS if k != "total"]
    # total is the sum of the flow's own step seconds, up to their rounding
    assert abs(sum(steps) - row["total_s"]) < 0.01 + 0.0005 * len(steps)
    # a command's CPU includes its start-up, so it exceeds no step's wall time by chance alone
    assert row["cpu_s"] > 0 and row["wall_s"] >= row["total_s"]


def test_markdown_gives_medians_and_the_ratio() -> None:
    rows = []
    for i, (b, a) in enumerate([(4.0, 1.0), (6.0, 2.0), (5.0, 3.0)], 1):
        rows.append({"code": "before", "run": i, "total_s": b, "cpu_s": 2 * b, "wall_s": b})
        rows.append({"code": "after", "run": i, "total_s": a, "cpu_s": 2 * a, "wall_s": a})
    text = flow_speed.markdown(rows, before="commit x")
    assert "| before | 3 | 5.000 | 4.000 | 10.000 | 8.000 | 5.000 |" in text
    assert "| after | 3 | 2.000 | 1.000 | 4.000 | 2.000 | 2.000 |" in text
    assert "flow total 0.40, command CPU 0.40" in text
    assert "commit x" in text


def test_bytecode_cache_is_filled_and_read(tmp_path: Path) -> None:
    # with a cache directory the command writes bytecode there even where the
    # environment forbids it, and a second run reads it (no new files)
    root = Path(flow_speed.__file__).resolve().parent.parent.parent
    scen = Path(ENCODINGS) / "scenarios" / "table1_9_2_2.toml"
    cache = tmp_path / "pyc"
    flow_speed.run_once(root, scen, robust=False, pycache=cache)
    written = sorted(p.relative_to(cache) for p in cache.rglob("*.pyc"))
    assert any(p.name.startswith("explicit.") for p in written)
    assert any(p.name.startswith("pipeline.") for p in written)
    row = flow_speed.run_once(root, scen, robust=False, pycache=cache)
    assert row["verdict"] in ("validated", "fails")
    assert sorted(p.relative_to(cache) for p in cache.rglob("*.pyc")) == written
    text = flow_speed.markdown([dict(row, code="after", run=1)], scen, bytecode=True)
    assert "warm bytecode cache" in text


def test_each_side_runs_its_own_cli(tmp_path: Path) -> None:
    # an editable install maps mcsynth.cli to the installed checkout's cli/ whatever
    # PYTHONPATH says; the launcher must take the package and cli/ of the root given
    import os
    import shutil
    import subprocess
    import sys
    src = Path(flow_speed.__file__).resolve().parent.parent.parent
    root = tmp_path / "root"
    for d in ("mcsynth", "cli"):
        shutil.copytree(src / d, root / d, ignore=shutil.ignore_patterns("__pycache__"))
    probe = flow_speed.WALL_CLOCK.replace(
        "runpy.run_module('mcsynth', run_name='__main__', alter_sys=True)",
        "import mcsynth.cli.flow; print(sys.modules['mcsynth'].__file__); "
        "print(mcsynth.cli.flow.__file__)")
    out = subprocess.run([sys.executable, "-c", probe, str(root)], capture_output=True, cwd=root,
                         text=True, env=dict(os.environ, PYTHONPATH=str(root)), check=True)
    pkg, cli = out.stdout.split()
    assert Path(pkg).is_relative_to(root) and Path(cli).is_relative_to(root), out.stdout
