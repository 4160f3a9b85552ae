"""The generated contracts: realizability, strategies that reach every target, cores, semantics."""

from __future__ import annotations

import itertools
import random
from pathlib import Path

import numpy as np
import pytest

from mcsynth.synthesis.registry import get_engine
from mcsynth.engines.base import Status
from mcsynth.formats.gr1c import parse_gr1c
from mcsynth.formats.gr1c_writer import write_gr1c
from mcsynth.synthesis.explicit import unrealizable_core
from mcsynth.formats.slugs import parse_structuredslugs, write_structuredslugs
from mcsynth.logic.ast import conj
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.parser import parse_text
from mcsynth.logic.printer import format_contract, format_module
from mcsynth.logic.spec import Contract
from mcsynth.robots.contracts import (
    all_contracts, environment_contract, mission_contract, robot_contract, system_contract,
)
from mcsynth.robots.grid import COMMANDS, DIRECTIONS
from mcsynth.robots.scenario import Scenario, load_scenario, parse_scenario
from mcsynth.robots.system import contract_files, system_module
from mcsynth.strategy.mealy import Mealy

from conftest import ENCODINGS

ENGINE = get_engine("explicit")


def _scenario(rows: str, robots: str, targets: str, mission: str = "", head: str = "",
              strict: bool = True) -> Scenario:
    text = f'{head}\nmap = """\n{rows}\n"""\n[robots]\n{robots}\n[targets]\n{targets}\n{mission}\n'
    return parse_scenario(text, "test.toml", strict=strict)


DEMO = _scenario("A . . 1\n. # . .\n. . # 2\nB . . 3", 'r1 = "A"\nr2 = ["B", 13]',
                 'pick = "1"\ndrop = "2"\nlast = "3"')


def _drive(m: Mealy, s: Scenario, robot: str, node: int, goal: int, *,
           blocked: dict[int, int] | None = None, limit: int = 200) -> tuple[int, int, int]:
    """Run the machine from ``node`` towards ``goal`` in the free-movement world of C_R.

    The environment keeps the target until it is reached (then sets ``goal``);
    ``blocked`` maps a cell to the number of steps its sensor reports it
    occupied (robust contracts).  Returns (final node, moves, steps output).
    """
    g = s.grid
    names = [v.name for v in m.inputs]
    outs = [v.name for v in m.outputs]
    val = m.valuation(node)
    moves = 0
    waits = dict(blocked or {})
    for _ in range(limit):
        pos, tgt = val[f"position_{robot}"], val[f"target_{robot}"]
        cmd = val[f"command_{robot}"]
        if pos == goal and tgt == goal:
            return node, moves, int(val[f"steps_{robot}"])  # type: ignore[arg-type]
        assert isinstance(pos, int) and isinstance(cmd, str)
        new_pos = g.move(pos, cmd)
        if new_pos != pos:
            moves += 1
        new_tgt = goal if pos == tgt else tgt
        occupied = set()
        for cell in list(waits):
            if waits[cell] > 0:
                occupied.add(cell)
                waits[cell] -= 1
        sens = g.sensors(new_pos, occupied - {new_pos})
        inputs = {f"position_{robot}": new_pos, f"target_{robot}": new_tgt}
        inputs.update({f"sensor_{d}_{robot}": v for d, v in zip(DIRECTIONS, sens)})
        # the robust C_R's make-way request (mcsynth.robots.traffic): nobody asks here
        inputs[f"make_way_{robot}"] = False
        codes = [m.inputs[i].domain.encode(inputs[n]) for i, n in enumerate(names)]
        nxt = m.step(node, codes)
        assert nxt is not None, f"the strategy has no answer at {val} for inputs {inputs}"
        node = nxt
        val = m.valuation(node)
        assert set(outs) <= set(val)
    raise AssertionError(f"robot {robot} did not reach {goal} within {limit} steps")


def _initial_node(m: Mealy, robot: str, start: int, target: int) -> int:
    for i in m.initial:
        v = m.valuation(int(i))
        if v[f"position_{robot}"] == start and v[f"target_{robot}"] == target:
            return int(i)
    raise AssertionError(f"no initial node at {start} with target {target}")


@pytest.mark.parametrize("path", ["paper_fig2.toml", "table1_16_2_4.toml", "table1_9_2_2.toml"])
def test_robot_contract_strategy_reaches_every_target(path: str) -> None:
    s = load_scenario(ENCODINGS / "scenarios" / path)
    g = s.grid
    for robot in s.robots:
        c = robot_contract(s, robot.name)
        res = ENGINE.synthesize(c.to_spec(), timeout=600)
        assert res.status is Status.REALIZABLE, res.reason
        m = res.strategy
        assert m is not None
        allowed = s.allowed_targets(robot.name)
        for start in robot.initial:
            for a, b in itertools.product(allowed, repeat=2):
                node = _initial_node(m, robot.name, start, a)
                node, moves, steps = _drive(m, s, robot.name, node, a)
                dist = g.shortest_path_lengths(start)[a]
                assert moves == dist and steps == min(dist, s.steps_bound())
                if a == b:
                    continue
                node, moves, steps = _drive(m, s, robot.name, node, b)
                # the leg's counter restarts at the target: at arrival it is the leg's moves
                assert moves == g.shortest_path_lengths(a)[b]
                assert steps == min(moves, s.steps_bound())


def test_robust_robot_waits_for_a_blocked_cell() -> None:
    s = _scenario("A . 1", 'r1 = "A"', 'T1 = "1"')
    c = robot_contract(s, "r1", robust=True)
    assert [cl.name for cl in c.assumptions.justice] == [
        f"free_again_{d}_r1" for d in DIRECTIONS]
    res = ENGINE.synthesize(c.to_spec(), timeout=600)
    assert res.status is Status.REALIZABLE and res.strategy is not None
    m = res.strategy
    node = _initial_node(m, "r1", 0, 2)
    # cell 1 is reported occupied for 5 steps: the robot must wait, then go
    _node, moves, _steps = _drive(m, s, "r1", node, 2, blocked={1: 5})
    assert moves == 2
    # the plain contract is not robust: it meets inputs it never expected
    plain = ENGINE.synthesize(robot_contract(s, "r1").to_spec(), timeout=600).strategy
    assert plain is not None
    with pytest.raises(AssertionError, match="no answer"):
        _drive(plain, s, "r1", _initial_node(plain, "r1", 0, 2), 2, blocked={1: 5})


WALLED = ("A . #\n. . #\n# # 1", 'r1 = "A"', 'T1 = "1"')


def test_walled_off_target_is_unrealizable_and_the_core_names_its_goal() -> None:
    s = _scenario(*WALLED, strict=False)
    c = robot_contract(s, "r1", per_target_goals=True)
    assert [cl.name for cl in c.guarantees.justice] == ["reach_home_r1_0", "reach_T1"]
    spec = c.to_spec()
    res = ENGINE.synthesize(spec, strategy=False, timeout=600)
    assert res.status is Status.UNREALIZABLE
    core = unrealizable_core(spec, timeout=600)
    assert [cl.name for cl in core] == ["reach_T1"]
    # ... and points at the target's line of the scenario file
    where = core[0].loc
    assert where is not None and where.file == "test.toml"
    assert where.source_line is not None and where.source_line.startswith("T1 =")
    # with the paper's single goal the core is that goal
    single = robot_contract(s, "r1").to_spec()
    assert ENGINE.synthesize(single, strategy=False, timeout=600).status is Status.UNREALIZABLE
    assert [cl.name for cl in unrealizable_core(single, timeout=600)] == ["reach_target_r1"]
    # the same map without the wall is realizable
    open_map = _scenario("A . .\n. . #\n# . 1", 'r1 = "A"', 'T1 = "1"')
    res = ENGINE.synthesize(robot_contract(open_map, "r1", per_target_goals=True).to_spec(),
                            timeout=600)
    assert res.status is Status.REALIZABLE


def _allowed_sensor_values(c: Contract, robot: str, cell: int) -> set[tuple[bool, ...]]:
    """Sensor valuations the robot contract's safety assumptions allow on entering ``cell``."""
    vars_ = {v.name: v for v in c.variables}
    # per cell (plain C_R) or one clause listing the allowed points (robust C_R)
    clauses = [cl.formula for cl in c.assumptions.safety
               if cl.name and (cl.name.startswith(f"sensors_{robot}_")
                               or cl.name == f"sensors_{robot}")]
    f = compile_formula(conj(clauses), vars_)
    combos = list(itertools.product((0, 1), repeat=4))
    arr = np.array(combos, dtype=np.int64)
    env = {f"position_{robot}'": np.full(len(combos), cell, dtype=np.int64)}
    for i, d in enumerate(DIRECTIONS):
        env[f"sensor_{d}_{robot}'"] = arr[:, i]
    ok = np.asarray(f(env), dtype=bool)
    return {tuple(bool(x) for x in combo) for combo, good in zip(combos, ok) if good}


@pytest.mark.parametrize("robust", [False, True])
def test_robot_sensor_assumptions_match_the_map(robust: bool) -> None:
    s = load_scenario(ENCODINGS / "scenarios" / "paper_fig2.toml")
    c = robot_contract(s, "R1", robust=robust)
    for cell in s.grid.free_cells:
        static = s.grid.sensors(cell)
        allowed = _allowed_sensor_values(c, "R1", cell)
        if robust:
            # any valuation below the static one: a free cell may be shown occupied
            want = {v for v in itertools.product((False, True), repeat=4)
                    if all(x <= y for x, y in zip(v, static))}
        else:
            want = {static}
        assert allowed == want, cell


def _world_step(s: Scenario, pos: list[int], cmd: list[str]) -> list[int]:
    """Reference world: a robot enters a free, unoccupied cell unless an earlier robot took it."""
    occupied = set(pos)
    out: list[int] = []
    for p, c in zip(pos, cmd):
        m = s.grid.move(p, c)
        if m != p and (m in occupied or m in out):
            m = p
        out.append(m)
    return out


def test_environment_contract_moves_robots_like_the_reference_world() -> None:
    s = _scenario("A . .\n. # .\nB . C", 'r1 = "A"\nr2 = "B"\nr3 = "C"', 'T1 = 1')
    c = environment_contract(s)
    vars_ = {v.name: v for v in c.variables}
    moves = [cl.formula for cl in c.guarantees.safety
             if cl.name and cl.name.startswith(("move_", "refuse_"))]
    f = compile_formula(conj(moves), vars_)
    rng = random.Random(5)
    free = list(s.grid.free_cells)
    names = s.robot_names
    rows: list[tuple[list[int], list[str], list[int], bool]] = []
    for _ in range(300):
        pos = rng.sample(free, len(names))
        cmd = [rng.choice(COMMANDS) for _ in names]
        want = _world_step(s, pos, cmd)
        assert len(set(want)) == len(want)
        rows.append((pos, cmd, want, True))
        for _ in range(5):
            other = [rng.choice(free) for _ in names]
            rows.append((pos, cmd, other, other == want))
    env: dict[str, np.ndarray] = {}
    for p in range(s.grid.ncells):
        env[f"free_{p}"] = np.array([int(p not in s.grid.obstacles and p not in pos)
                                     for pos, _c, _n, _w in rows])
    for i, r in enumerate(names):
        env[f"position_{r}"] = np.array([pos[i] for pos, _c, _n, _w in rows])
        env[f"command_{r}"] = np.array([COMMANDS.index(c[i]) for _p, c, _n, _w in rows])
        env[f"position_{r}'"] = np.array([n[i] for _p, _c, n, _w in rows])
    got = np.asarray(f(env), dtype=bool)
    assert (got == np.array([w for _p, _c, _n, w in rows])).all()


def test_environment_contract_is_realizable() -> None:
    s = _scenario("A . 1\n. . .", 'r1 = "A"\nr2 = 5', 'T1 = "1"')
    res = ENGINE.synthesize(environment_contract(s).to_spec(), timeout=600)
    assert res.status is Status.REALIZABLE


def test_mission_contract_consistency_follows_the_travel_times() -> None:
    s = _scenario(". A . . 1", 'r1 = "A"', 'T1 = { at = "1", deadline = 4 }',
                  head="max_steps = 6")
    c_free = mission_contract(s)
    # without travel times the robots may take arbitrarily long: the deadline cannot be promised
    assert ENGINE.synthesize(c_free.to_spec(), strategy=False, timeout=600).status \
        is Status.UNREALIZABLE
    fast = {("r1", 1, 4): 3, ("r1", 4, 1): 3, ("r1", 1, 1): 0, ("r1", 4, 4): 0}
    c_fast = mission_contract(s, fast)
    assert any(cl.name == "travel_r1_1_4" for cl in c_fast.assumptions.safety)
    assert ENGINE.synthesize(c_fast.to_spec(), timeout=600).status is Status.REALIZABLE
    slow = dict(fast)
    slow[("r1", 1, 4)] = 5
    assert ENGINE.synthesize(mission_contract(s, slow).to_spec(), strategy=False,
                             timeout=600).status is Status.UNREALIZABLE
    # the flow's triples are accepted as well
    rows = [(r, a, d, t) for (r, a, d), t in fast.items()]
    assert mission_contract(s, rows) == c_fast


def test_mission_contract_orders_and_chains() -> None:
    s = _scenario("A . 1 . 2", 'r1 = "A"\nr2 = 1', 'T1 = "1"\nT2 = "2"',
                  mission='[mission]\nchains = [["T1", "T2"]]')
    c = mission_contract(s)
    names = {v.name for v in c.variables}
    assert {"done_T1", "done_T2", "by_T1", "target_r1", "position_r2"} <= names
    res = ENGINE.synthesize(c.to_spec(), timeout=600)
    assert res.status is Status.REALIZABLE


def test_system_contract_of_a_small_scenario_is_realizable() -> None:
    s = _scenario("A . 1", 'r1 = "A"', 'T1 = "1"', head="max_steps = 4")
    c = system_contract(s)
    assert {"free_0", "free_1", "free_2", "timer", "steps_r1", "done_T1"} <= {
        v.name for v in c.variables}
    res = ENGINE.synthesize(c.to_spec(), timeout=600)
    assert res.status is Status.REALIZABLE
    tight = _scenario("A . 1", 'r1 = "A"', 'T1 = "1"', head="max_steps = 1")
    assert ENGINE.synthesize(system_contract(tight).to_spec(), strategy=False,
                             timeout=600).status is Status.UNREALIZABLE


def test_every_contract_round_trips_through_the_printer_and_the_exports() -> None:
    cons = all_contracts(DEMO, robust=True, travel_times={("r1", 0, 3): 3})
    assert list(cons) == ["C_S", "C_R_r1", "C_R_r2", "C_Rrobust_r1", "C_Rrobust_r2", "C_E",
                          "C_M"]
    for name, c in cons.items():
        back = parse_text(format_contract(c), f"{name}.mcs").contracts[0]
        assert back == c
        for text, reader in ((write_gr1c(c), parse_gr1c), (write_structuredslugs(c),
                                                          parse_structuredslugs)):
            again = reader(text).contracts[0]
            assert [(v.name, v.domain, v.owner) for v in again.variables] == [
                (v.name, v.domain, v.owner) for v in c.variables]


def test_system_file_states_the_papers_relations() -> None:
    mod = system_module(DEMO)
    files = contract_files(DEMO)
    text = format_module(mod)
    back = parse_text(text, "system.mcs")
    assert back.names == ("C_S", "C_R_r1", "C_R_r2", "C_E", "C_M")
    lines = [ln for ln in text.splitlines() if ln.startswith("check ")]
    assert "check consistent C_R_r1;" in lines and "check consistent C_R_r2;" in lines
    assert "check compatible C_R_r1 || C_R_r2 || C_E || C_M;" in lines
    assert "check consistent C_E;" in lines
    # the paper's relations stay in the file as comments (robots/system.py, issue 4)
    assert "# check C_R_r1 || C_R_r2 || C_E || C_M <= C_S;" in files["system.mcs"]
    assert len(back.checks) == len(lines)
    assert {"C_S.mcs", "C_S.spc", "C_R_r1.structuredslugs", "C_M.spc", "system.mcs"} <= set(files)


@pytest.mark.parametrize("engine", ["bdd"])
def test_other_engines_agree_on_the_robot_and_world_contracts(engine: str) -> None:
    small = _scenario("A . 1\n. # .", 'r1 = "A"\nr2 = 3', 'T1 = "1"')
    walled = _scenario(*WALLED, strict=False)
    other = get_engine(engine)
    for c in (robot_contract(small, "r1"), robot_contract(small, "r2", robust=True),
              robot_contract(walled, "r1"), environment_contract(small), mission_contract(small)):
        spec = c.to_spec()
        want = ENGINE.synthesize(spec, strategy=False, timeout=600).status
        assert want is not Status.UNKNOWN
        assert other.synthesize(spec, strategy=False, timeout=600).status is want, c.name


def test_dropping_the_step_counter_keeps_shortest_paths() -> None:
    s = load_scenario(ENCODINGS / "scenarios" / "table1_16_2_4.toml")
    g = s.grid
    c = robot_contract(s, "r1", steps_bound=0)
    assert c.outputs[1].domain.size == 1
    res = ENGINE.synthesize(c.to_spec(), timeout=600)
    assert res.status is Status.REALIZABLE and res.strategy is not None
    m = res.strategy
    assert m.n_nodes < ENGINE.synthesize(robot_contract(s, "r1").to_spec(),
                                         timeout=600).stats["strategy_states"]
    start = s.robot("r1").initial[0]
    for a, b in itertools.permutations(s.allowed_targets("r1"), 2):
        node = _initial_node(m, "r1", start, a)
        node, _moves, _steps = _drive(m, s, "r1", node, a)
        _node, moves, steps = _drive(m, s, "r1", node, b)
        assert moves == g.shortest_path_lengths(a)[b] and steps == 0


# the large maps' robot contracts take minutes each (the flow synthesizes them once, shared)
SCENARIO_FILES = sorted(p for p in (ENCODINGS / "scenarios").glob("*.toml")
                        if not p.stem.startswith(("large_", "warehouse_", "open_")))


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=[p.stem for p in SCENARIO_FILES])
def test_every_robot_of_every_scenario_file_is_realizable(path: Path) -> None:
    s = load_scenario(path)
    for r in s.robot_names:
        res = ENGINE.synthesize(robot_contract(s, r).to_spec(), strategy=False, timeout=600)
        assert res.status is Status.REALIZABLE, (r, res.reason)


def test_system_file_refers_only_to_the_contracts_it_holds() -> None:
    from mcsynth.logic.spec import ContractOp, ContractRef

    def refs(e: object) -> list[str]:
        if isinstance(e, ContractRef):
            return [e.name]
        assert isinstance(e, ContractOp)
        return [n for a in e.args for n in refs(a)]

    robust_only = {c.name: c for c in [system_contract(DEMO), environment_contract(DEMO),
                                       mission_contract(DEMO)]
                   + [robot_contract(DEMO, r, robust=True) for r in DEMO.robot_names]}
    for mod in (system_module(DEMO, robust_only, robust=True), system_module(DEMO, robust=True)):
        held = set(mod.names)
        used = {n for chk in mod.checks for a in chk.args for n in refs(a)}
        assert used <= held and used == held


def test_any_cell_robot_contract_does_not_depend_on_the_mission() -> None:
    two = load_scenario(ENCODINGS / "scenarios" / "table1_16_2_2.toml")
    six = load_scenario(ENCODINGS / "scenarios" / "table1_16_2_6.toml")
    a = robot_contract(two, "r1", any_cell=True)
    assert a == robot_contract(six, "r1", any_cell=True)
    assert a != robot_contract(two, "r1")
    small = load_scenario(ENCODINGS / "scenarios" / "table1_9_2_2.toml")
    res = ENGINE.synthesize(robot_contract(small, "r1", any_cell=True).to_spec(), timeout=600)
    assert res.status is Status.REALIZABLE and res.strategy is not None
    m, g = res.strategy, small.grid
    start = small.robot("r1").initial[0]
    for a_cell, b_cell in itertools.permutations(g.free_cells, 2):
        node = _initial_node(m, "r1", start, a_cell)
        node, _moves, _steps = _drive(m, small, "r1", node, a_cell)
        _node, moves, steps = _drive(m, small, "r1", node, b_cell)
        assert moves == steps == g.shortest_path_lengths(a_cell)[b_cell]
