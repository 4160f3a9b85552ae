"""One-way lanes and make-way (mcsynth.robots.lanes): orientation, contracts, simulator, flow."""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import pytest

import mcsynth.flow.simulate as simulate
from mcsynth.synthesis.registry import get_engine
from mcsynth.errors import ScenarioError
from mcsynth.flow.compose import compose, world_of
from mcsynth.flow.pipeline import FlowOptions, run_flow
from mcsynth.flow.simulate import Status, run_trace
from mcsynth.logic.ast import conj
from mcsynth.logic.evaluate import compile_formula
from mcsynth.robots.contracts import environment_contract, mission_contract, robot_contract
from mcsynth.robots.grid import DIRECTIONS, Grid
from mcsynth.robots.lanes import LaneGrid, lane_edges, orient
from mcsynth.robots.scenario import load_scenario, parse_scenario

from conftest import ENCODINGS

SCEN = ENCODINGS / "scenarios"
LANES = SCEN / "flow_lanes.toml"


def _reach(g: Grid, src: int) -> set[int]:
    seen, todo = {src}, deque([src])
    while todo:
        c = todo.popleft()
        for m in g.neighbors(c):
            if m not in seen:
                seen.add(m)
                todo.append(m)
    return seen


def _map_grid(text: str) -> Grid:
    rows = [r.split() for r in text.strip().splitlines()]
    flat = [ch for r in rows for ch in r]
    return Grid(len(rows), len(rows[0]), frozenset(i for i, ch in enumerate(flat) if ch == "#"))


@pytest.mark.parametrize("name", ["large_10x10_10_30", "large_20x20_10_30"])
def test_large_maps_get_strongly_connected_one_way_lanes(name: str) -> None:
    s = load_scenario(SCEN / f"{name}.toml")
    g = s.grid
    assert isinstance(g, LaneGrid) and s.traffic == "lanes"
    free = set(g.free_cells)
    # Robbins: every cell reaches every other one along the lanes
    for c in list(free)[::7]:
        assert _reach(g, c) == free
    # one-way everywhere: of two neighbouring free cells exactly one may enter the other,
    # so two robots never want each other's cells
    assert not g.two_way
    edges = set(lane_edges(g))
    base = Grid(g.rows, g.cols, g.obstacles)
    for a in g.free_cells:
        for d in DIRECTIONS:
            if base.is_open(a, d):
                b = base.move(a, d)
                assert ((a, b) in edges) != ((b, a) in edges), (a, b)


def test_a_bridge_stays_two_way_and_the_rest_one_way() -> None:
    # the cell at the bottom right is a dead end: no one-way orientation reaches it and back
    g = orient(_map_grid("""
        . . . .
        . . . .
        # # # .
    """))
    assert g.two_way == frozenset({(7, 11)})
    assert _reach(g, 11) == set(g.free_cells) == _reach(g, 0)
    one_way = [(a, b) for a, b in lane_edges(g) if (min(a, b), max(a, b)) not in g.two_way]
    assert all((b, a) not in one_way for a, b in one_way)


def test_lane_grid_moves_sensors_and_distances_follow_the_lanes() -> None:
    g = orient(_map_grid(". . .\n. . .\n. . ."))
    base = Grid(3, 3)
    for c in g.free_cells:
        s = g.sensors(c)
        for k, d in enumerate(DIRECTIONS):
            assert s[k] == g.is_open(c, d)
            assert g.move(c, d) == (base.move(c, d) if s[k] else c)
        assert g.sensors(c, occupied=g.neighbors(c)) == (False,) * 4
    dist = g.distance_matrix()
    # directed: somewhere the way back is longer than the way there
    assert (dist != dist.T).any() and (dist >= 0).all()
    w = world_of(g)
    for c in g.free_cells:
        assert [int(x) for x in w.nbr[c] if x >= 0] == list(g.neighbors(c))


def test_traffic_key_is_checked() -> None:
    text = 'name = "t"\ntraffic = "roundabout"\nmap = """\nA . 1\n"""\n[robots]\nr1 = "A"\n' \
           '[targets]\nt1 = "1"\n'
    with pytest.raises(ScenarioError, match="traffic must be one of") as e:
        parse_scenario(text)
    assert e.value.loc is not None and e.value.loc.line == 2
    s = parse_scenario(text.replace("roundabout", "free"))
    assert type(s.grid) is Grid and s.traffic == "free"


def test_contracts_on_lanes_carry_make_way() -> None:
    s = load_scenario(LANES)
    rob = robot_contract(s, "r1", robust=True)
    v = {x.name: x for x in rob.variables}
    assert v["make_way_r1"].owner == "env"
    labels = {c.name for c in rob.to_spec().sys_safety}
    assert {"give_way_r1", "stay_at_target_r1"} <= labels
    plain = robot_contract(s, "r1", robust=False)
    assert "make_way_r1" not in {x.name for x in plain.variables}
    cm = mission_contract(s)
    assert {x.name for x in cm.variables if x.owner == "sys"} >= {"make_way_r1", "make_way_r2"}
    # C_E: a lane-closed sensor is false like a wall
    ce = environment_contract(s)
    byname = {x.name: x for x in ce.variables}
    # r1's next-state sensor definitions (one per direction, read at r1's cell 0 below)
    sensors = {f"sensor_{d}_r1" for d in DIRECTIONS}
    f = compile_formula(conj([c.formula for c in ce.to_spec().sys_safety if c.name in sensors]),
                        byname)
    closed = [d for d in DIRECTIONS if not s.grid.is_open(0, d)]
    assert closed
    vals: dict[str, np.ndarray] = {}
    for x in ce.variables:
        for p in ("", "'"):
            vals[x.name + p] = np.zeros(1, dtype=np.int64)
    vals["position_r2'"][:] = 5
    for k in range(4 * 4 + 1):
        pass
    for d in DIRECTIONS:
        vals[f"sensor_{d}_r1'"][:] = 1
        vals[f"free_{s.grid.neighbor(0, d)}'" if s.grid.neighbor(0, d) is not None else "free_0'"][:] = 1
    # r1 at 0 with every neighbour free: the sensors may not all read free
    assert not bool(np.asarray(f(vals))[0])


def test_flow_on_lanes_validates_with_verified_machines() -> None:
    res = run_flow(load_scenario(LANES), FlowOptions(robust=True))
    assert res.verdict == "validated"
    assert res.validation is not None
    assert res.validation.initial_conditions == res.expected_initial_conditions == 1
    for r in res.scenario.robot_names:
        assert res.synthesis[r]["verified"] is True
        assert res.contracts[f"C_Rrobust_{r}"].name == f"C_Rrobust_{r}"


def test_without_make_way_the_lanes_scenario_deadlocks() -> None:
    s = load_scenario(LANES)
    eng = get_engine("explicit")
    machines = {}
    for r in s.robot_names:
        res = eng.synthesize(robot_contract(s, r, robust=True, yielding=False).to_spec(),
                             timeout=60)
        assert res.realizable and res.strategy is not None
        machines[r] = res.strategy
    out = run_flow(s, FlowOptions(robust=True, max_allocations=1), machines=machines)
    assert out.verdict == "fails"
    assert out.validation is not None and out.validation.failure is not None
    assert out.validation.failure.kind == "deadlock"


def _check_make_way(s: object, tr: simulate.Trace) -> int:
    """make_way in a trace is C_M's definition: on its target, another robot behind it."""
    g = s.grid  # type: ignore[attr-defined]
    assert tr.make_way is not None
    into = {c: {a for a in g.free_cells if c in g.neighbors(a)} for c in g.free_cells}
    R = tr.cells.shape[1]
    for k in range(tr.cells.shape[0]):
        for r in range(R):
            c = int(tr.cells[k, r])
            behind = any(int(tr.cells[k, q]) in into[c] for q in range(R) if q != r)
            assert bool(tr.make_way[k, r]) == (behind and int(tr.targets[k, r]) == c), (k, r)
    return int(tr.make_way.sum())


def test_make_way_is_the_schedulers_definition_on_both_simulator_paths(
        monkeypatch: pytest.MonkeyPatch) -> None:
    s = load_scenario(LANES)
    res = run_flow(s, FlowOptions(robust=True))
    assert res.allocation is not None
    system = compose(s, res.machines, res.allocation.robots)
    small = run_trace(system, [10, 5], horizon=200)
    assert small.status == Status.OK
    assert _check_make_way(s, small) >= 1
    # the occupancy-grid path (fleets over SMALL_FLEET robots) computes the same run
    monkeypatch.setattr(simulate, "SMALL_FLEET", 0)
    big = run_trace(system, [10, 5], horizon=200)
    assert big.status == Status.OK
    assert big.make_way is not None and small.make_way is not None
    assert np.array_equal(big.cells, small.cells) and np.array_equal(big.make_way, small.make_way)
    # and C_M's make_way clauses hold on the run
    cm = mission_contract(s)
    byname = {x.name: x for x in cm.variables}
    clauses = [c for c in cm.to_spec().sys_safety if (c.name or "").startswith("make_way_")]
    mw = small.make_way
    assert clauses
    vals: dict[str, np.ndarray] = {}
    for i, r in enumerate(s.robot_names):
        for p, sl in (("", slice(0, -1)), ("'", slice(1, None))):
            vals[f"position_{r}{p}"] = small.cells[sl, i].astype(np.int64)
            vals[f"target_{r}{p}"] = small.targets[sl, i].astype(np.int64)
            vals[f"make_way_{r}{p}"] = mw[sl, i].astype(np.int64)
    for c in clauses:
        assert np.asarray(compile_formula(c.formula, byname)(vals)).all(), c.name


@pytest.mark.slow
def test_large_10x10_flow_validates_every_initial_condition() -> None:
    res = run_flow(load_scenario(SCEN / "large_10x10_10_30.toml"), FlowOptions(robust=True))
    assert res.verdict == "validated"
    assert res.validation is not None
    assert res.validation.initial_conditions == res.expected_initial_conditions == 2 ** 10
    assert res.validation.counts == {"ok": 2 ** 10}
    assert all(res.synthesis[r]["verified"] is True for r in res.scenario.robot_names)


def test_robust_robot_on_lanes_assumes_readings_below_the_lanes() -> None:
    import itertools
    s = load_scenario(LANES)
    c = robot_contract(s, "r1", robust=True)
    byname = {x.name: x for x in c.variables}
    (clause,) = [cl for cl in c.assumptions.safety if cl.name == "sensors_r1"]
    f = compile_formula(clause.formula, byname)
    combos = np.array(list(itertools.product((0, 1), repeat=4)), dtype=np.int64)
    for cell in s.grid.free_cells:
        env = {"position_r1'": np.full(len(combos), cell, dtype=np.int64)}
        for i, d in enumerate(DIRECTIONS):
            env[f"sensor_{d}_r1'"] = combos[:, i]
        ok = np.asarray(f(env), dtype=bool)
        lane = s.grid.sensors(cell)
        want = [all(x <= y for x, y in zip(v, lane)) for v in combos.tolist()]
        assert ok.tolist() == want, cell


def test_distances_to_a_cell_follow_the_lanes_backwards() -> None:
    from mcsynth.robots.grid import Grid
    from mcsynth.robots.lanes import orient
    g = orient(Grid(4, 4, frozenset()))
    for dest in range(g.ncells):
        to = g.distances_to(dest)
        for src in range(g.ncells):
            assert to[src] == g.shortest_path_lengths(src)[dest]
        path = g.shortest_path(0, dest)
        assert path is not None and len(path) == to[0] + 1
        assert all(b in g.neighbors(a) for a, b in zip(path, path[1:]))
