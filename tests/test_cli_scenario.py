"""``mcsynth scenario show`` and ``mcsynth scenario contracts``."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from mcsynth.cli.main import cli
from mcsynth.formats.gr1c import read_gr1c
from mcsynth.formats.slugs import read_structuredslugs
from mcsynth.logic.parser import parse_file
from mcsynth.robots.contracts import all_contracts
from mcsynth.robots.scenario import load_scenario

from conftest import ENCODINGS

FIG2 = ENCODINGS / "scenarios" / "paper_fig2.toml"
SMALL = ENCODINGS / "scenarios" / "table1_9_2_2.toml"


def test_show_draws_the_map() -> None:
    res = CliRunner().invoke(cli, ["scenario", "show", str(FIG2)])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    grid = [ln for ln in lines if ln.startswith("|")]
    assert len(grid) == 5
    # row 3 of Fig. 2: an obstacle in column 1 and R1 in column 3 (cell 18)
    cells = grid[3].strip("| ").split()
    assert cells[1] == "##" and cells[3] == "R1"
    assert "*T1" in grid[0] and "target T6: cell 24" in res.output


def test_show_json_and_png(tmp_path: Path) -> None:
    png = tmp_path / "map.png"
    res = CliRunner().invoke(cli, ["scenario", "show", str(FIG2), "--json", "--png", str(png)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert (data["rows"], data["cols"], data["ncells"]) == (5, 5, 25)
    assert data["obstacles"] == [7, 16]
    assert data["robots"]["R1"]["initial"] == [18]
    assert data["adjacency"]["12"] == [17, 11, 13]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*.tmp"))


def test_contracts_writes_every_file(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["scenario", "contracts", str(SMALL), "-o", str(out), "--robust"])
    assert res.exit_code == 0, res.output
    names = ["C_S", "C_R_r1", "C_R_r2", "C_Rrobust_r1", "C_Rrobust_r2", "C_E", "C_M"]
    want = {f"{n}{ext}" for n in names for ext in (".mcs", ".spc", ".structuredslugs")}
    assert {p.name for p in out.iterdir()} == want | {"system.mcs"}
    expected = all_contracts(load_scenario(SMALL), robust=True)
    for n in names:
        assert parse_file(out / f"{n}.mcs").contracts[0] == expected[n]
        spc = read_gr1c(out / f"{n}.spc").contracts[0]
        assert [v.name for v in spc.variables] == [v.name for v in expected[n].variables]
        sl = read_structuredslugs(out / f"{n}.structuredslugs").contracts[0]
        assert [v.domain for v in sl.variables] == [v.domain for v in expected[n].variables]
    system = parse_file(out / "system.mcs")
    assert set(system.names) == set(names)
    # the relations that hold are checked; the paper's refinements are kept as
    # documented comments (mcsynth/robots/system.py says why they fail)
    assert {c.kind for c in system.checks} >= {"compatible", "consistent"}
    assert not any(c.kind == "refines" for c in system.checks)
    assert "# check C_S <= C_E;" in (out / "system.mcs").read_text(encoding="utf-8")


def test_contracts_native_only(tmp_path: Path) -> None:
    res = CliRunner().invoke(cli, ["scenario", "contracts", str(FIG2), "-o", str(tmp_path),
                                   "--no-export", "--json"])
    assert res.exit_code == 0, res.output
    files = json.loads(res.output)["files"]
    assert files == sorted(["C_S.mcs", "C_R_R1.mcs", "C_R_R2.mcs", "C_E.mcs", "C_M.mcs",
                            "system.mcs"])


def test_contracts_with_travel_times(tmp_path: Path) -> None:
    legs = tmp_path / "legs.json"
    legs.write_text(json.dumps([
        {"robot": "R1", "from": "start", "from_cell": 18, "to": "T1", "to_cell": 2, "steps": 5},
        {"robot": "R2", "from": "start", "from_cell": 0, "to": "T1", "to_cell": 2, "steps": None},
    ]))
    res = CliRunner().invoke(cli, ["scenario", "contracts", str(FIG2), "-o", str(tmp_path),
                                   "--no-export", "--travel-times", str(legs)])
    assert res.exit_code == 0, res.output
    text = (tmp_path / "C_M.mcs").read_text()
    assert "travel_R1_18_2:" in text and "travel_R2" not in text


def test_bad_map_is_one_line_with_a_caret(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('map = """\n. . .\n. # A\n. . . .\n"""\n[robots]\nr1 = "A"\n[targets]\nT = 0\n')
    res = CliRunner().invoke(cli, ["scenario", "show", str(bad)])
    assert res.exit_code == 1
    first, src, caret = res.output.splitlines()[:3]
    assert first == f"{bad}:4:7: ragged map: row 3 has 4 cells, row 1 has 3"
    assert src == ". . . ." and caret == "      ^"
    res = CliRunner().invoke(cli, ["scenario", "contracts", str(bad), "-o", str(tmp_path / "o")])
    assert res.exit_code == 1 and not (tmp_path / "o").exists()


def test_contracts_steps_bound_and_any_cell(tmp_path: Path) -> None:
    res = CliRunner().invoke(cli, ["scenario", "contracts", str(SMALL), "-o", str(tmp_path),
                                   "--no-export", "--steps-bound", "0", "--any-cell"])
    assert res.exit_code == 0, res.output
    c = parse_file(tmp_path / "C_R_r1.mcs").contracts[0]
    assert str(c.outputs[1].domain) == "0..0"
    assert "target_r1' = 8" in (tmp_path / "C_R_r1.mcs").read_text().split("target_range_r1:")[1] \
        .splitlines()[0]
    res = CliRunner().invoke(cli, ["scenario", "contracts", str(SMALL), "-o", str(tmp_path),
                                   "--steps-bound", "-1"])
    assert res.exit_code == 2
