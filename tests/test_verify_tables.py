"""verify()'s table look-ups change no verdict.

:func:`mcsynth.strategy.verify.verify` evaluates small Boolean sub-formulas by truth
table, whole buckets of clauses over few variables by one table per bucket,
and families of equality-guarded clauses by one table over their guards.
These tests run the same checks with every fast path forced on (even on tiny
machines, where the size rules would skip them) and with every one switched
off, against the brute-force definition of ``test_verify``: same verdicts,
same failure kinds and clauses, and counterexamples that replay.
"""

from __future__ import annotations

from typing import Any, Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import mcsynth.strategy.guarded as G
import mcsynth.strategy.tabulate as T
from mcsynth.logic.evaluate import compile_formula
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.replay import replay
from mcsynth.strategy.verify import verify
from mcsynth.logic.ast import Const, Name, Op, eq
from mcsynth.logic.domains import BOOL, Domain, Variable
from test_verify import agrees_with_brute, cases, formulas
from test_verify_speed import guarded_cases

P = Variable("p", Domain.int_range(1, 4), "env")
C = Variable("c", Domain.enum(("s", "u", "d")), "sys")
Q = Variable("q", BOOL, "env")
VARS = (P, C, Q)
ATOMS = ([Name("q"), Name("q", True), Op("<", (Name("p"), Name("p", True))),
          Op("!=", (Name("c", True), Const("d"))), eq(Op("+", (Name("p"), Const(1))), Name("p", True))]
         + [eq(Name("p", primed), Const(i)) for i in range(1, 5) for primed in (False, True)]
         + [eq(Name("c"), Const(v)) for v in ("s", "u", "d")])


def _set(mode: str, mp: pytest.MonkeyPatch) -> None:
    if mode == "forced":
        mp.setattr(G, "_BUCKET_ROWS_PER_CELL", 0)
        mp.setattr(T, "_TABLE_LIMIT", 1 << 16)
    elif mode == "off":
        mp.setattr(G, "_BUCKET_LIMIT", 0)
        mp.setattr(T, "_TABLE_LIMIT", 0)
        mp.setattr(G, "_FAMILY_TABLE", 0)


@pytest.fixture(params=["forced", "off", "default"])
def mode(request: Any, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    _set(request.param, monkeypatch)
    yield request.param


@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cases())
def test_verdicts_agree_with_brute_force(mode: str, case: Any) -> None:
    agrees_with_brute(*case)


@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(guarded_cases())
def test_guarded_families_agree_with_brute_force(mode: str, case: Any) -> None:
    agrees_with_brute(*case)


@settings(max_examples=200, deadline=None)
@given(formulas(ATOMS), st.integers(0, 2 ** 32 - 1))
def test_tabulated_formula_equals_compile_formula(f: Any, seed: int) -> None:
    vmap = T.VarMap({v.name: v for v in VARS})
    rng = np.random.default_rng(seed)
    a = {}
    for v in VARS:
        for k in (v.name, v.name + "'"):
            a[k] = rng.integers(v.domain.lo, v.domain.hi + 1, size=64)
    want = np.broadcast_to(np.asarray(compile_formula(f, vmap)(a), dtype=bool), (64,))
    got = np.broadcast_to(np.asarray(T.tabulated(f, vmap)(a), dtype=bool), (64,))
    assert np.array_equal(want, got)


def _robot_machines() -> tuple[dict[str, Mealy], dict[str, Any]]:
    from pathlib import Path

    from conftest import ENCODINGS
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import load_scenario
    r = run_flow(load_scenario(Path(ENCODINGS) / "scenarios" / "table1_16_2_4.toml"),
                 FlowOptions(robust=True))
    specs = {n: r.contracts[m.meta.get("contract", f"C_R_{n}")].to_spec()
             for n, m in r.machines.items()}
    return r.machines, specs


def _verdict(m: Mealy, spec: Any) -> tuple[Any, ...]:
    r = verify(m, spec)
    return (r.ok, r.kind, r.clause.name if r.clause else None, r.nodes, r.loop)


def test_flow_machines_and_their_mutants_get_one_verdict_in_every_mode() -> None:
    machines, specs = _robot_machines()
    rng = np.random.default_rng(11)
    kinds = set()
    for name, m in machines.items():
        spec = specs[name]
        cases = [m]
        for t in range(6):
            state, to = m.state.copy(), m.trans_to.copy()
            if t % 2:
                e = int(rng.integers(to.size))
                to[e] = int(rng.integers(m.n_nodes))
            else:                        # another command at one node
                node = int(rng.integers(m.n_nodes))
                col = len(m.inputs) + [v.name for v in m.outputs].index(
                    next(v.name for v in m.outputs if v.name.startswith("command")))
                d = m.variables[col].domain
                state[node, col] = d.lo + (state[node, col] - d.lo + 1) % d.size
            cases.append(Mealy(m.inputs, m.outputs, state, m.mode, m.initial, m.trans_ptr, to))
        for i, case in enumerate(cases):
            got = {}
            for mode in ("forced", "off", "default"):
                with pytest.MonkeyPatch.context() as mp:
                    _set(mode, mp)
                    got[mode] = _verdict(case, spec)
            assert got["forced"] == got["off"] == got["default"], (name, i, got)
            ok = got["default"][0]
            if i == 0:
                assert ok, (name, got)          # the flow's own machine is correct
            if not ok:
                kinds.add(got["default"][1])
                assert replay(spec, verify(case, spec), case) is None
    assert kinds, "no mutant was rejected"
