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

from mcsynth.synthesis.registry import get_engine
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
        # and it is the template's induced subgraph on those nodes: each kept
        # node keeps exactly its transitions to kept nodes, in the template's order
        kept = {(tuple(tmpl.state[i].tolist()), int(tmpl.mode[i])): i
                for i in range(tmpl.n_nodes)}
        assert len(kept) == tmpl.n_nodes       # a node is known by its valuation and mode
        back = [kept[(tuple(m.state[i].tolist()), int(m.mode[i]))] for i in range(m.n_nodes)]
        where = {t: i for i, t in enumerate(back)}
        for i, t in enumerate(back):
            want = [where[j] for j in tmpl.successors(t).tolist() if j in where]
            assert m.successors(i).tolist() == want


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
    a = run_flow(s, FlowOptions(robust=False, shared=True))
    b = run_flow(s, FlowOptions(robust=False, shared=False))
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


def test_a_robot_whose_instance_fails_is_synthesized_on_its_own(monkeypatch: pytest.MonkeyPatch
                                                                ) -> None:
    # fault injection: r1's instance loses a target, so its own C_R must refuse it
    from mcsynth.flow import pipeline

    real = pipeline.instantiate

    def cut(template, old, new, *, position, targets):  # type: ignore[no-untyped-def]
        return real(template, old, new, position=position,
                    targets=targets[1:] if new == "_r1" else targets)

    monkeypatch.setattr(pipeline, "instantiate", cut)
    s = load_scenario(SCEN / "flow_two_rooms.toml")
    r = run_flow(s, FlowOptions(robust=False, shared=True))
    assert not r.synthesis["r1"].get("shared") and r.synthesis["r2"].get("shared")
    assert any("fails C_R_r1" in n for n in r.notes)
    assert r.verdict == "validated"
    assert verify(r.machines["r1"], r.contracts["C_R_r1"].to_spec()).ok
