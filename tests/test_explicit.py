"""The explicit engine: game sizes, verdicts on golden files, strategies, counterstrategies.

Closed-form oracle: the robot contract on an n x n grid with a fixed target
has exactly n^2 + 4 n (n - 1) reachable states (every cell with ``stay`` or
any move its sensors allow).  Golden files in ``encodings/specs`` carry
their verdict in a ``# verdict:`` header; every strategy is checked by the
independent ``verify``; hand-broken strategies are rejected; minimization
preserves the behaviour; counterstrategies replay to a loss.
"""

from __future__ import annotations

import random
import re
from pathlib import Path

import numpy as np
import pytest

from conftest import ENCODINGS
from mcsynth.bench.engine_bench import bench_engine, robot_spec
from mcsynth.synthesis.registry import available_engines, get_engine
from mcsynth.engines.base import InitSemantics, Status
from mcsynth.synthesis.explicit import ENGINE, synthesize
from mcsynth.engines.game import build_game
from mcsynth.errors import McsynthError
from mcsynth.explain.core import explain
from mcsynth.synthesis.explicit import unrealizable_core
from mcsynth.logic.ast import Name, Op
from mcsynth.logic.domains import BOOL, Variable
from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.synthesis.counter import replay
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.minimize import minimize
from mcsynth.strategy.verify import verify

from tests.conftest import ENCODINGS

GOLDEN = sorted((ENCODINGS / "specs").glob("*.mcs")) if (ENCODINGS / "specs").is_dir() else []


def _header(path: Path) -> tuple[str | None, dict[str, str]]:
    verdict = None
    extra: dict[str, str] = {}
    for line in path.read_text(encoding="utf-8").splitlines()[:5]:
        m = re.match(r"#\s*verdict:\s*(\w+)", line)
        if m:
            verdict = m.group(1)
        m = re.match(r"#\s*init-semantics:\s*(\w+)\s+(\w+)", line)
        if m:
            extra[m.group(1)] = m.group(2)
    return verdict, extra


def _load(path: Path) -> list[GR1Spec]:
    from mcsynth.logic.parser import parse_file
    return [c.to_spec() for c in parse_file(path).contracts]


@pytest.mark.parametrize("path", GOLDEN, ids=[p.stem for p in GOLDEN])
def test_golden_verdicts(path: Path) -> None:
    verdict, extra = _header(path)
    if verdict is None:
        pytest.skip("no verdict header")
    for spec in _load(path):
        r = synthesize(spec)
        assert r.status.value == verdict, f"{spec.name}: {r.reason}"
        if r.realizable and r.strategy is not None:
            assert verify(r.strategy, spec).ok
        else:
            assert r.counterstrategy is not None
            play = replay(r.counterstrategy, spec)
            assert play.kind in ("init", "deadlock", "liveness")
        for sem, v in extra.items():
            assert synthesize(spec, init=InitSemantics(sem)).status.value == v


def _door() -> GR1Spec:
    from mcsynth.logic.parser import parse_file
    return parse_file(ENCODINGS / "specs" / "door_shuttle.mcs").contracts[0].to_spec()


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_robot_game_size_closed_form(n: int) -> None:
    g = build_game(robot_spec(n, target=n * n - 1))
    assert g.n_states == n * n + 4 * n * (n - 1)
    # one env move per state: the sensors and the position follow from the command
    assert g.n_moves == g.n_states


def test_robot_strategy_reaches_target() -> None:
    spec = robot_spec(4, target=15)
    r = synthesize(spec)
    assert r.realizable and r.strategy is not None
    assert verify(r.strategy, spec).ok
    st = r.stats
    for k in ("states", "env_moves", "edges", "construction_seconds", "fixpoint_seconds",
              "construction_states_per_second", "fixpoint_states_per_second",
              "strategy_states_before", "strategy_states"):
        assert k in st


def test_bench_rows() -> None:
    rows = bench_engine([3], repeat=1)
    assert rows[0]["status"] == "realizable" and rows[0]["states"] == 9 + 4 * 3 * 2


def test_strategy_json_roundtrip(tmp_path: Path) -> None:
    from mcsynth.formats.strategy_json import read_strategy, write_strategy
    spec = _door()
    r = synthesize(spec)
    assert r.strategy is not None
    out = tmp_path / "door.json"
    write_strategy(r.strategy, out)
    back = read_strategy(out, spec.variables)
    assert back.n_nodes == r.strategy.n_nodes
    assert verify(back, spec).ok


def test_broken_strategy_is_rejected() -> None:
    spec = _door()
    r = synthesize(spec)
    m = r.strategy
    assert m is not None
    rng = random.Random(1)
    rejected = 0
    for _ in range(20):
        e = rng.randrange(m.n_transitions)
        to = m.trans_to.copy()
        to[e] = (to[e] + 1 + rng.randrange(m.n_nodes - 1)) % m.n_nodes
        bad = Mealy(m.inputs, m.outputs, m.state, m.mode, m.initial, m.trans_ptr, to)
        res = verify(bad, spec)
        if not res.ok:
            rejected += 1
            assert res.trace, "a rejection comes with a counterexample"
    assert rejected > 0


def test_minimize_merges_duplicates_and_keeps_behaviour() -> None:
    spec = _door()
    r = synthesize(spec, minimize=False)
    m = r.strategy
    assert m is not None
    n = m.n_nodes
    # a copy of every node: the copies are equivalent to their originals
    state = np.concatenate([m.state, m.state])
    mode = np.concatenate([m.mode, m.mode])
    deg = np.diff(m.trans_ptr)
    ptr = np.concatenate([m.trans_ptr, m.trans_ptr[1:] + m.trans_ptr[-1]])
    to = np.concatenate([m.trans_to + n, m.trans_to])  # originals go to copies and back
    big = Mealy(m.inputs, m.outputs, state, mode, m.initial, ptr, to)
    assert np.array_equal(np.diff(ptr)[:n], deg)
    small = minimize(big)
    assert small.n_nodes <= n
    assert verify(small, spec).ok
    # same outputs on random input sequences
    rng = random.Random(0)
    for _ in range(30):
        a, b = int(big.initial[0]), int(small.initial[0])
        for _ in range(20):
            succ = big.successors(a)
            if succ.size == 0:
                break
            nxt = int(succ[rng.randrange(succ.size)])
            inputs = big.input_part(nxt)
            b2 = small.step(b, inputs)
            assert b2 is not None
            assert np.array_equal(small.output_part(b2), big.output_part(nxt))
            a, b = nxt, b2


def _xy() -> tuple[Variable, Variable]:
    return Variable("x", BOOL, "env"), Variable("y", BOOL, "sys")


def test_false_envinit_is_vacuously_realizable() -> None:
    x, y = _xy()
    spec = GR1Spec((x, y), env_init=(Clause(Op("&", (Name("x"), Op("!", (Name("x"),))))),),
                   sys_justice=(Clause(Op("&", (Name("y"), Op("!", (Name("y"),))))),))
    for init in InitSemantics:
        r = synthesize(spec, init=init)
        assert r.realizable and r.stats.get("vacuous"), init
        assert "vacuous" in r.reason
    assert "vacuously" in explain(spec).text()


def test_unsatisfiable_sysinit() -> None:
    x, y = _xy()
    contra = Clause(Op("&", (Name("y"), Op("!", (Name("y"),)))))
    spec = GR1Spec((x, y), sys_init=(contra,))
    r = synthesize(spec)
    assert r.status is Status.UNREALIZABLE
    assert unrealizable_core(spec) == (contra,)
    play = replay(r.counterstrategy, spec)
    assert play.kind == "init"
    # ALL_INIT quantifies over env_init & sys_init, which is empty: vacuous
    a = synthesize(spec, init=InitSemantics.ALL_INIT)
    assert a.realizable and a.stats.get("vacuous")
    # ONE_SIDE_INIT picks a state of sys_init: there is none
    assert synthesize(spec, init=InitSemantics.ONE_SIDE_INIT).status is Status.UNREALIZABLE


def test_one_side_init_rejects_both_sides() -> None:
    x, y = _xy()
    spec = GR1Spec((x, y), env_init=(Clause(Name("x")),), sys_init=(Clause(Name("y")),))
    with pytest.raises(McsynthError, match="ONE_SIDE_INIT"):
        synthesize(spec, init=InitSemantics.ONE_SIDE_INIT)


def test_counterstrategy_beats_every_system() -> None:
    """GF b & GF !b with b sticking once true: whatever the system does, it loses."""
    from mcsynth.logic.parser import parse_text
    src = """
contract Bad {
  input a : bool;
  output b : bool;
  assume { infinitely often a; }
  guarantee {
    always a' -> !b';
    always b -> b';
    infinitely often b;
    infinitely often !b;
  }
}
"""
    spec = parse_text(src, "bad.mcs").contracts[0].to_spec()
    r = synthesize(spec)
    assert r.status is Status.UNREALIZABLE and r.counterstrategy is not None
    rng = random.Random(3)
    for _ in range(20):
        play = replay(r.counterstrategy, spec,
                      lambda cur, inp, legal: rng.choice(list(legal)) if legal else None)
        assert play.kind in ("liveness", "deadlock")
    ex = explain(spec, result=r)
    text = ex.text()
    assert "bad.mcs:" in text and "unrealizable core" in text
    lines = {c["line"] for c in ex.core}
    assert lines == {8, 9, 10}


def test_timeout_gives_unknown() -> None:
    r = synthesize(robot_spec(12), timeout=0.0)
    assert r.status is Status.UNKNOWN


def test_registry() -> None:
    assert "explicit" in available_engines()
    assert get_engine("explicit") is ENGINE
    assert get_engine(None) is ENGINE
    with pytest.raises(McsynthError, match="available engines are: explicit"):
        get_engine("nosuch")


@pytest.mark.parametrize("other", [e for e in ("bdd", "sat", "smt") if e in available_engines()])
def test_other_engines_agree_on_golden(other: str) -> None:
    """Every engine against the reference: same verdict on the golden files."""
    eng = get_engine(other)
    for path in GOLDEN[:8]:
        for spec in _load(path):
            try:
                theirs = eng.synthesize(spec, strategy=False, timeout=20)
            except McsynthError as e:
                pytest.skip(f"{other}: {e}")
            if theirs.status is Status.UNKNOWN:
                continue
            assert theirs.status is synthesize(spec, strategy=False).status, path.name


def test_core_in_result() -> None:
    x, y = _xy()
    contra = Clause(Op("&", (Name("y"), Op("!", (Name("y"),)))))
    keep = Clause(Op("|", (Name("y"), Name("x"))))
    spec = GR1Spec((x, y), sys_init=(contra,), sys_safety=(keep,))
    r = synthesize(spec, core=True)
    assert r.status is Status.UNREALIZABLE and r.core == (contra,)
