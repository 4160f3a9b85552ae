"""The map pictures (mcsynth.robots.draw): sizes, colours, legend, lanes, failure marks.

Pictures are decoded (matplotlib's PNG reader) and their SVG text is read:
the checks are on what a person sees -- the size, the names in the legend
and on the map, the steps at the targets, the blocked robot named.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np

from mcsynth.robots.draw import (MIN_LONG_PX, blame_marks, draw, failure_marks, robot_color,
                                  robot_style)
from mcsynth.robots.render import render_text
from mcsynth.robots.scenario import load_scenario
from tests.conftest import ENCODINGS

SCEN = ENCODINGS / "scenarios"


def _size(png: bytes) -> tuple[int, int]:
    from matplotlib.image import imread
    h, w = np.asarray(imread(io.BytesIO(png), format="png")).shape[:2]
    return w, h


def test_sixty_robots_get_sixty_styles_and_r1_is_not_r11() -> None:
    styles = [robot_style(i) for i in range(60)]
    assert len(set(styles)) == 60 and len({c for c, _ in styles}) == 60
    assert robot_color(0) != robot_color(10)


def _flow(name: str) -> tuple[Any, Any]:
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    r = run_flow(load_scenario(SCEN / f"{name}.toml"), FlowOptions(executor="inprocess"))
    v = r.validation
    assert v is not None
    return r, (v.failure.trace if v.failure is not None else v.example)


def test_paths_picture_of_the_validated_fig2() -> None:
    r, tr = _flow("paper_fig2")
    s = r.scenario   
    png, svg = draw(s, tr.cells, title="paper_fig2: validated", trace=tr)
    assert max(_size(png)) >= MIN_LONG_PX
    text = svg.decode() if svg else ""
    # the legend names every robot; every target shows when it was reached; T6's deadline
    for name in s.robot_names:
        assert text.count(f"<!-- {name} -->") >= 2, name      # on the map and in the legend
    for k, step in tr.reached.items():
        assert f"{s.target_names[int(k)]}" in text and f"@{int(step)}" in text
    assert "\u226450" in text and "order: A -&gt; B" in text and "chain: one robot does both" in text
    assert failure_marks(s.grid, tr) == []


def test_the_counterexample_names_the_blocked_robot_and_what_blocks_it() -> None:
    r, tr = _flow("flow_corridor_swap")
    s = r.scenario
    f = r.validation.failure
    # the run's own reading: r2 made way up to the corridor's end and rests there (waiting
    # for a release), r1 is blocked by it (priority make-way, mcsynth.robots.traffic)
    both = failure_marks(s.grid, tr)
    assert sorted((m.robot, m.blocker_robot) for m in both) == [(0, 1)]
    # the picture marks the validator's blame: one robot, the one in its way, the cell it wants
    marks = blame_marks(s, tr, f)
    assert len(marks) == 1
    m = marks[0]
    step = tr.fail_step
    assert s.robot_names[m.robot] == f.blame.robot and s.robot_names[m.blocker_robot] == f.blame.other
    assert m.step == step and m.cell == int(tr.cells[step, m.robot])
    assert m.blocker_cell == f.blame.cell == int(tr.cells[step, m.blocker_robot])
    _, svg = draw(s, tr.cells, title="swap", trace=tr, marks=marks)
    assert svg is not None and m.describe(s.robot_names) in svg.decode()
    assert f"blocked @{step}" in svg.decode()
    # without the blame, the picture falls back to the run's reading
    _, svg = draw(s, tr.cells, title="swap", trace=tr)
    assert svg is not None and all(b.describe(s.robot_names) in svg.decode() for b in both)


def test_a_64x64_map_is_large_enough_to_read() -> None:
    s = load_scenario(SCEN / "warehouse_64.toml")
    png, svg = draw(s, None, svg=False)
    w, h = _size(png)
    # at least 22 pixels a cell
    assert svg is None and w >= 64 * 22 and h >= 64 * 22


def test_lanes_in_the_picture_and_in_the_text(tmp_path: Path) -> None:
    s = load_scenario(SCEN / "flow_lanes.toml")
    _, svg = draw(s, None)
    assert svg is not None and "one-way lane" in svg.decode()
    text = render_text(s)
    assert "lanes: > < v ^" in text
    grid_rows = [line for line in text.splitlines() if line.startswith("| ")]
    assert any(">" in row or "<" in row for row in grid_rows)
    plain = render_text(load_scenario(SCEN / "paper_fig2.toml"))
    assert "lanes:" not in plain
