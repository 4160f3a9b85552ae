"""Grid geometry and scenario loading: closed-form checks against the map text, located errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from mcsynth.errors import ScenarioError
from mcsynth.robots.grid import COMMANDS, DIRECTIONS, Grid
from mcsynth.robots.scenario import load_scenario, parse_scenario

from conftest import ENCODINGS

SCENARIOS = sorted((ENCODINGS / "scenarios").glob("*.toml"))

BASE = '''name = "demo"
map = """
A . . 1
. # . .
. . # 2
B . . 3
"""

[robots]
r1 = "A"
r2 = ["B", 13]

[targets]
pick = "1"
drop = { at = "2", deadline = 25 }
last = { at = "3", after = ["drop"] }

[mission]
order = [["pick", "last"]]
chains = [["pick", "drop"]]
'''


def _map_rows(text: str) -> list[str]:
    """The map's rows straight from the TOML text, blanks removed (an independent reading)."""
    body = text.split('map = """', 1)[1].split('"""', 1)[0]
    return [ln.replace(" ", "") for ln in body.splitlines() if ln.strip()]


def _oracle_sensors(rows: list[str], cell: int) -> tuple[bool, ...]:
    ncols = len(rows[0])
    r, c = divmod(cell, ncols)
    out = []
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        rr, cc = r + dr, c + dc
        out.append(0 <= rr < len(rows) and 0 <= cc < ncols and rows[rr][cc] != "#")
    return tuple(out)


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_scenario_geometry_matches_map(path: Path) -> None:
    s = load_scenario(path)
    rows = _map_rows(path.read_text())
    # the map's geometry; one-way lanes on top of it are tested in test_lanes.py
    g = Grid(s.grid.rows, s.grid.cols, s.grid.obstacles)
    assert (g.rows, g.cols, g.ncells) == (len(rows), len(rows[0]), len(rows) * len(rows[0]))
    flat = "".join(rows)
    assert g.obstacles == frozenset(i for i, ch in enumerate(flat) if ch == "#")
    for cell in range(g.ncells):
        if cell in g.obstacles:
            continue
        want = _oracle_sensors(rows, cell)
        assert g.sensors(cell) == want
        nbrs = {g.move(cell, d) for d, ok in zip(DIRECTIONS, want) if ok}
        assert set(g.neighbors(cell)) == nbrs
        for d, ok in zip(DIRECTIONS, want):
            assert (g.move(cell, d) != cell) == ok
        assert g.move(cell, "stay") == cell
    # adjacency is symmetric and the edge count is the sum of degrees over two
    degree = sum(len(g.neighbors(c)) for c in g.free_cells)
    assert degree % 2 == 0
    for c in g.free_cells:
        for m in g.neighbors(c):
            assert c in g.neighbors(m)


@pytest.mark.parametrize("path", [p for p in SCENARIOS if p.stem.startswith("table1_")],
                         ids=lambda p: p.stem)
def test_table1_files_have_the_rows_dimensions(path: Path) -> None:
    blocks, robots, targets = map(int, path.stem.split("_")[1:])
    s = load_scenario(path)
    assert (s.grid.ncells, len(s.robots), len(s.targets)) == (blocks, robots, targets)


def test_table1_has_all_thirteen_rows() -> None:
    rows = {p.stem for p in SCENARIOS if p.stem.startswith("table1_")}
    want = {"9_2_2", "16_1_2", "16_2_2", "16_2_4", "16_2_6", "16_3_6", "16_4_6", "16_4_8",
            "25_2_4", "25_2_6", "25_3_9", "25_4_12", "25_5_15"}
    assert rows == {f"table1_{w}" for w in want}


def test_paper_fig2_reconstruction_facts() -> None:
    s = load_scenario(ENCODINGS / "scenarios" / "paper_fig2.toml")
    g = s.grid
    assert (g.rows, g.cols, len(s.robots), len(s.targets)) == (5, 5, 2, 6)
    # 4.1: the left sensor in cell 18 reads the occupancy of cell 17
    assert g.neighbor(18, "left") == 17 and g.is_free(17)
    # 4.2: O1 above cell 12: up sensor false, the others true
    assert g.sensors(12) == (False, True, True, True)
    assert s.robot("R1").initial == (18,)


@pytest.mark.parametrize("rows,cols", [(1, 1), (1, 5), (3, 3), (4, 7), (6, 6)])
def test_open_grid_closed_forms(rows: int, cols: int) -> None:
    g = Grid(rows, cols)
    edges = sum(len(g.neighbors(c)) for c in range(g.ncells)) // 2
    assert edges == rows * (cols - 1) + cols * (rows - 1)
    d = g.distance_matrix()
    r, c = np.divmod(np.arange(g.ncells), cols)
    manhattan = np.abs(r[:, None] - r[None, :]) + np.abs(c[:, None] - c[None, :])
    assert (d == manhattan).all()
    assert sum(sum(g.sensors(x)) for x in range(g.ncells)) == 2 * edges


def test_shortest_path_around_an_obstacle() -> None:
    g = Grid(3, 3, frozenset({4}))
    assert g.shortest_path_lengths(3)[5] == 4
    path = g.shortest_path(3, 5)
    assert path is not None and len(path) == 5 and 4 not in path
    assert all(b in g.neighbors(a) for a, b in zip(path, path[1:]))
    walled = Grid(3, 3, frozenset({5, 7}))
    assert walled.shortest_path(0, 8) is None
    assert len(walled.components()) == 2


def test_sensors_see_other_robots() -> None:
    g = Grid(3, 3)
    assert g.sensors(4) == (True, True, True, True)
    assert g.sensors(4, occupied={1, 5}) == (False, True, True, False)


def test_loader_reads_every_field() -> None:
    s = parse_scenario(BASE, "demo.toml")
    assert s.robot("r2").initial == (12, 13)
    assert [(t.name, t.cell, t.deadline) for t in s.targets] == [
        ("pick", 3, None), ("drop", 11, 25), ("last", 15, None)]
    assert set(s.order) == {("drop", "last"), ("pick", "last")}
    assert s.chains == (("pick", "drop"),)
    assert set(s.precedence) == {("drop", "last"), ("pick", "last"), ("pick", "drop")}
    assert s.deadlines == {"drop": 25}
    assert s.allowed_targets("r1") == (0, 3, 11, 15)
    # the longest shortest path between cells a robot is sent between
    g = s.grid
    ends = {0, 12, 13, 3, 11, 15}
    assert s.steps_bound() == max(int(g.shortest_path_lengths(a)[b]) for a in ends for b in ends
                                  if a in (0, 3, 11, 15) or b in (3, 11, 15))
    assert COMMANDS == ("stay", "up", "down", "left", "right")


# (replacement, message fragment, line, column) -- lines count from 1 in BASE
BAD = [
    ('r2 = ["B", 13]', 'r2 = ["B", 5]', "robot r2 starts on an obstacle", 4, 3),
    ('pick = "1"', 'pick = 10\nx = "1"', "target pick is on an obstacle", 5, 5),
    (". # . .", ". # . . .", "ragged map: row 2 has 5 cells", 4, 9),
    (". # . .", ". # .", "ragged map: row 2 has 3 cells", 4, 6),
    ('order = [["pick", "last"]]', 'order = [["last", "drop"]]', "cyclic order", 16, 29),
    ('order = [["pick", "last"]]', 'order = [["pick", "lst"]]', 'unknown target "lst"', 19, 19),
    ('chains = [["pick", "drop"]]', 'chains = [["pick", "dorp"]]', 'unknown target "dorp"', 20, 20),
    (". # . .", ". * . .", 'unexpected character "*"', 4, 3),
    (". # . .", ". # x .", 'map marker "x" is not used', 4, 5),
    (". # . .", ". # A .", 'marker "A" is used twice', 4, 5),
    ('r1 = "A"', 'r1 = "Z"', 'unknown map marker "Z"', 10, 6),
    ('r1 = "A"', 'r1 = 99', "cell 99 is outside the map", 10, 1),
]


@pytest.mark.parametrize("old,new,message,line,col", BAD, ids=[b[2] for b in BAD])
def test_bad_scenarios_point_at_the_spot(old: str, new: str, message: str, line: int,
                                         col: int) -> None:
    text = BASE.replace(old, new)
    assert text != BASE
    with pytest.raises(ScenarioError) as ei:
        parse_scenario(text, "bad.toml")
    e = ei.value
    assert message in e.message
    assert e.loc is not None and (e.loc.file, e.loc.line, e.loc.col) == ("bad.toml", line, col)
    caret = e.caret()
    assert caret is not None and caret.splitlines()[1] == " " * (col - 1) + "^"


def test_unreachable_target_points_into_the_map() -> None:
    text = BASE.replace(". # . .", ". # . #").replace("B . . 3", "B . # 3")
    with pytest.raises(ScenarioError) as ei:
        parse_scenario(text, "bad.toml")
    e = ei.value
    assert "target drop (cell 11) cannot be reached" in e.message
    assert e.loc is not None and (e.loc.line, e.loc.col) == (5, 7)
    # not strict: the same map loads (to build an unrealizable contract from it)
    s = parse_scenario(text, "bad.toml", strict=False)
    assert s.grid.shortest_path(0, 11) is None


def test_map_columns_follow_indentation_and_spacing() -> None:
    text = BASE.replace("A . . 1\n. # . .", "A..1\n    .#.*")
    with pytest.raises(ScenarioError) as ei:
        parse_scenario(text, "bad.toml")
    assert ei.value.loc is not None and (ei.value.loc.line, ei.value.loc.col) == (4, 8)


def test_other_bad_inputs() -> None:
    for text, msg in [
        (BASE + "\n[extra]\n", 'unknown key "extra"'),
        (BASE.replace("[robots]", "[robots]\nr9 = [\"A\", 13]\nr8 = 12"),
         "cannot start in a cell of its own"),
        (re.sub(r'map = """.*?"""', 'map = """\n\n"""', BASE, flags=re.S), "the map is empty"),
        (BASE.replace("deadline = 25", "deadline = 0"), "a deadline is a positive number"),
        (BASE + "foo = \n", "invalid TOML"),
        (BASE.replace('name = "demo"', 'name = "demo"\nmax_steps = 10'),
         "the deadline 25 of target drop is after max_steps = 10"),
    ]:
        with pytest.raises(ScenarioError, match=re.escape(msg)):
            parse_scenario(text, "bad.toml")


def test_unknown_table_is_located() -> None:
    with pytest.raises(ScenarioError) as ei:
        parse_scenario(BASE + "\n[extra]\nx = 1\n", "bad.toml")
    assert ei.value.loc is not None and ei.value.loc.line == 22


def test_missing_file_is_a_scenario_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read scenario"):
        load_scenario(tmp_path / "nope.toml")


def test_the_documented_format_example_loads() -> None:
    import textwrap

    import mcsynth.robots.scenario as mod
    doc = mod.__doc__ or ""
    example = doc.split("format (read with the standard library's ``tomllib``)::", 1)[1]
    example = example.split("\nErrors are", 1)[0]
    s = parse_scenario(textwrap.dedent(example), "doc.toml")
    assert (s.grid.rows, s.grid.cols) == (4, 4) and s.robot("r2").initial == (12, 13)
    assert s.deadlines == {"drop": 25, "last": 40} and s.max_steps == 40
    assert s.chains == (("pick", "drop"),)
