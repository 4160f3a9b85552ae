"""One synthesis shared by every robot of a scenario (issue 6, the flow's speed).

The shared robot contract's machine, instantiated per robot by
:func:`mcsynth.flow.pipeline.instantiate`, must implement each robot's own
C_R (checked here again with the independent model checker), stay inside
that robot's start cells and target range, and give the flow the same
verdict and travel times as one synthesis per robot.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from mcsynth.engines import get_engine
from mcsynth.flow.pipeline import FlowOptions, instantiate, run_flow
from mcsynth.logic.printer import format_formula
from mcsynth.robots import load_scenario
from mcsynth.robots.contracts import robot_contract, shared_robot_contract, shared_robot_name
from mcsynth.robots.scenario import Robot
from mcsynth.strategy.verify import verify

SCEN = Path(__file__).resolve().parent.parent / "encodings" / "scenarios"


def _column(m: object, name: str) -> np.ndarray:
    names = [v.name for v in m.inputs]            # type: ignore[attr-defined]
    return m.state[:, names.index(name)]          # type: ignore[attr-defined]


@pytest.mark.parametrize("scenario, robust", [("flow_two_rooms.toml", False),
                                              ("paper_fig2.toml", True)])
def test_every_instance_implements_its_own_robot_contract(scenario: str, robust: bool) -> None:
    s = load_scenario(SCEN / scenario)
    tmpl_c = shared_robot_contract(s, robust=robust)
    tname = shared_robot_name(s)
    res = get_engine("explicit").synthesize(tmpl_c.to_spec())
    assert res.realizable and res.strategy is not None
    tmpl = res.strategy
    for r in s.robot_names:
        m = instantiate(tmpl, f"_{tname}", f"_{r}", position=s.robot(r).initial,
                        targets=s.allowed_targets(r))
        own = robot_contract(s, r, robust=robust)
        assert [v.name for v in m.variables] == [v.name for v in own.to_spec().variables]
        chk = verify(m, own.to_spec())
        assert chk.ok, chk.message
        # nothing outside the robot's own runs is kept
        assert set(_column(m, f"target_{r}").tolist()) <= set(s.allowed_targets(r))
        assert set(_column(m, f"position_{r}")[m.initial].tolist()) <= set(s.robot(r).initial)
        assert m.n_nodes <= tmpl.n_nodes
        # and every kept node is reachable from a kept initial node
        seen = np.zeros(m.n_nodes, dtype=bool)
        stack = list(m.initial)
        seen[m.initial] = True
        while stack:
            i = stack.pop()
            for j in m.successors(int(i)):
                if not seen[j]:
                    seen[j] = True
                    stack.append(int(j))
        assert seen.all()


def test_an_instance_missing_a_target_fails_verification() -> None:
    # the check is real: cut the robot's machine to fewer targets than its contract
    # allows and the model checker must refuse it
    s = load_scenario(SCEN / "flow_two_rooms.toml")
    tname = shared_robot_name(s)
    res = get_engine("explicit").synthesize(shared_robot_contract(s).to_spec())
    assert res.strategy is not None
    r = s.robot_names[0]
    allowed = s.allowed_targets(r)
    m = instantiate(res.strategy, f"_{tname}", f"_{r}", position=s.robot(r).initial,
                    targets=allowed[1:])
    assert not verify(m, robot_contract(s, r).to_spec()).ok


def test_shared_and_per_robot_synthesis_agree() -> None:
    s = load_scenario(SCEN / "flow_two_rooms.toml")
    a = run_flow(s, FlowOptions(shared=True))
    b = run_flow(s, FlowOptions(shared=False))
    assert all(a.synthesis[r].get("shared") == "C_R_rshared" for r in s.robot_names)
    assert not any(b.synthesis[r].get("shared") for r in s.robot_names)
    assert a.verdict == b.verdict == "validated"
    # both machines move robots along shortest paths: the measured legs agree
    assert sorted(a.travel.triples()) == sorted(b.travel.triples())
    assert a.validation is not None and b.validation is not None
    assert a.validation.initial_conditions == b.validation.initial_conditions == 8
    for r in s.robot_names:
        assert verify(a.machines[r], a.contracts[f"C_R_{r}"].to_spec()).ok


def test_template_name_avoids_a_robot_called_rshared() -> None:
    s = load_scenario(SCEN / "flow_two_rooms.toml")
    s2 = replace(s, robots=(Robot("rshared", s.robots[0].initial), s.robots[1]))
    assert shared_robot_name(s2) == "rshared2"
    c = shared_robot_contract(s2)
    assert {v.name for v in c.variables} >= {"position_rshared2", "target_rshared2"}
    # the template may start in, and be sent to, every robot's cells
    init = next(cl for cl in c.assumptions.init if cl.name == "init_position_rshared2")
    atoms = set(format_formula(init.formula).split(" || "))
    assert atoms == {f"position_rshared2 = {x}"
                     for x in set(s.robots[0].initial) | set(s.robots[1].initial)}


def test_verification_on_a_process_pool_gives_the_same_answers(monkeypatch: pytest.MonkeyPatch
                                                                ) -> None:
    from mcsynth.flow import pipeline

    s = load_scenario(SCEN / "flow_two_rooms.toml")
    contracts = {r: robot_contract(s, r) for r in s.robot_names}
    res = get_engine("explicit").synthesize(shared_robot_contract(s).to_spec())
    assert res.strategy is not None
    old = f"_{shared_robot_name(s)}"
    jobs = [(instantiate(res.strategy, old, f"_{r}", position=s.robot(r).initial,
                         targets=s.allowed_targets(r)), contracts[r].to_spec())
            for r in s.robot_names]
    # a wrong instance must fail wherever it runs: r1's start cells under r2's names
    r1, r2 = s.robot_names
    wrong = instantiate(res.strategy, old, f"_{r2}", position=s.robot(r1).initial,
                        targets=s.allowed_targets(r1))
    jobs.append((wrong, contracts[r2].to_spec()))
    clock = pipeline._Clock(None)
    serial = pipeline._verify_each(jobs, FlowOptions(executor="inprocess"), clock)
    monkeypatch.setattr(pipeline, "PARALLEL_VERIFY", 0)
    pooled = pipeline._verify_each(jobs, FlowOptions(executor="local", workers=2), clock)
    assert [c[:3] for c in serial] == [c[:3] for c in pooled]
    assert [c[0] for c in serial] == [True, True, False]
