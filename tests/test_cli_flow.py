"""``mcsynth flow`` end to end through click's CliRunner."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from click.testing import CliRunner

from mcsynth.cli.main import cli
from mcsynth.formats.strategy_json import read_strategy
from mcsynth.robots import load_scenario

SCEN = Path(__file__).resolve().parent.parent / "encodings" / "scenarios"


def test_flow_on_the_paper_example_writes_every_file(tmp_path: Path) -> None:
    out = tmp_path / "design"
    res = CliRunner().invoke(cli, ["flow", str(SCEN / "paper_fig2.toml"), "-o", str(out),
                                   "--json", "-q", "--no-ros"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["verdict"] == "validated"
    s = load_scenario(SCEN / "paper_fig2.toml")
    want = ["scenario.toml", "travel_times.csv", "travel_times.json", "allocation.json",
            "validation.md", "validation.json", "paths.png", "flow.json",
            "contracts/C_S.mcs", "contracts/C_S.spc", "contracts/C_E.mcs", "contracts/C_M.mcs",
            "contracts/system.mcs"]
    for r in s.robot_names:
        # the robust robot contracts are the default
        want += [f"strategies/{r}.json", f"strategies/{r}.dot", f"contracts/C_Rrobust_{r}.mcs",
                 f"contracts/C_Rrobust_{r}.spc"]
    for f in want:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    assert (out / "scenario.toml").read_text() == (SCEN / "paper_fig2.toml").read_text()
    assert (out / "paths.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    alloc = json.loads((out / "allocation.json").read_text())
    assert set(alloc) >= {"method", "robots", "cost", "makespan"}
    assert sorted(t for seq in alloc["robots"].values() for t in seq) == sorted(s.target_names)
    summary = json.loads((out / "flow.json").read_text())
    assert summary["initial_conditions_validated"] == summary["initial_conditions_expected"] >= 1
    assert set(summary["seconds"]) >= {"contracts", "synthesis", "travel", "allocate", "validate"}
    for r in s.robot_names:
        m = read_strategy(out / "strategies" / f"{r}.json")
        assert m.n_nodes > 0 and m.initial.size > 0
    rows = list(csv.DictReader((out / "travel_times.csv").open()))
    assert rows and all(row["steps"] for row in rows)
    # C_M carries the simulated (I, D, T) triples
    cm = (out / "contracts" / "C_M.mcs").read_text()
    assert "travel_" in cm


def test_flow_exit_codes(tmp_path: Path) -> None:
    runner = CliRunner()
    bad = runner.invoke(cli, ["flow", str(SCEN / "flow_corridor_swap.toml"), "-o",
                              str(tmp_path / "c"), "-q", "--max-allocations", "1"])
    assert bad.exit_code == 3, bad.output
    report = json.loads((tmp_path / "c" / "validation.json").read_text())
    assert report["failure"]["kind"] == "deadlock"
    assert report["failure"]["blame"]["contract"].startswith("C_Rrobust_")   # the default contracts
    assert report["failure"]["violated_where"].startswith("contracts/C_S.mcs:")
    broken = tmp_path / "broken.toml"
    broken.write_text('map = """\nA # .\n"""\n[robots]\nr1 = "A"\n[targets]\nt = 1\n')
    err = runner.invoke(cli, ["flow", str(broken), "-o", str(tmp_path / "b"), "-q"])
    assert err.exit_code == 1
    assert "Traceback" not in err.output and "broken.toml:" in err.output
    slow = runner.invoke(cli, ["flow", str(SCEN / "paper_fig2.toml"), "-o", str(tmp_path / "t"),
                               "-q", "--timeout", "0.001"])
    assert slow.exit_code == 4, slow.output


def test_paper_selects_the_papers_robot_contracts_and_robust_is_the_default(tmp_path: Path) -> None:
    scen = tmp_path / "line.toml"
    scen.write_text('name = "line"\nmap = """\nA . . 1\n"""\n[robots]\nr1 = "A"\n'
                    '[targets]\nt = { at = "1", deadline = 3 }\n')
    runner = CliRunner()
    seen = {}
    for flags in ([], ["--robust"], ["--paper"]):
        out = tmp_path / ("o" + "".join(flags))
        res = runner.invoke(cli, ["flow", str(scen), "-o", str(out), "-q", "--no-ros", *flags])
        assert res.exit_code == 0, res.output
        data = json.loads((out / "flow.json").read_text())
        seen[tuple(flags)] = (data["robust"], sorted(p.name for p in (out / "contracts").glob("C_R*.mcs")))
    assert seen[()] == seen[("--robust",)] == (True, ["C_Rrobust_r1.mcs"])
    assert seen[("--paper",)] == (False, ["C_R_r1.mcs"])
    both = runner.invoke(cli, ["flow", str(scen), "-o", str(tmp_path / "x"), "--paper", "--robust"])
    assert both.exit_code == 2 and "exclude each other" in both.output
