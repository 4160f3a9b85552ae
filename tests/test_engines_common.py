"""One behavioural suite, run on every engine (the dd habit: ``tests/common.py`` reused
per backend): the golden specs' verdicts, verified strategies, agreement with the
explicit engine on random specs, and agreement of the bounded-horizon games with
the attractor layers of the explicit game graph."""

from __future__ import annotations

import functools
import math
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mcsynth.synthesis.registry import get_engine
from mcsynth.engines.base import InitSemantics, Status
from mcsynth.errors import McsynthError
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.spec import GR1Spec
from mcsynth.logic.typecheck import RawClause, build_contract
from mcsynth.strategy.verify import verify

from conftest import ENCODINGS

ALL_ENGINES = ["explicit", "sat", "smt", "bdd"]
OTHER_ENGINES = [e for e in ALL_ENGINES if e != "explicit"]
SPECS = sorted((ENCODINGS / "specs").glob("*.mcs"))


def _verdicts(path: Path) -> dict[InitSemantics, Status]:
    """The header of a golden file: ``# verdict: ...`` and ``# init-semantics: S V`` lines."""
    out: dict[InitSemantics, Status] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        m = re.match(r"#\s*verdict:\s*(\w+)", line)
        if m:
            out[InitSemantics.ALL_ENV_EXIST_SYS_INIT] = Status(m.group(1))
        m = re.match(r"#\s*init-semantics:\s*(\w+)\s+(\w+)", line)
        if m:
            out[InitSemantics(m.group(1))] = Status(m.group(2))
    return out


def _specs(path: Path) -> list[GR1Spec]:
    from mcsynth.logic.parser import parse_file
    return [c.to_spec() for c in parse_file(path).contracts]


def _check(result: Any, spec: GR1Spec, init: InitSemantics) -> None:
    """A realizable answer carries a strategy that the independent verifier accepts."""
    if result.status is Status.REALIZABLE:
        assert result.strategy is not None
        check_spec = spec
        if init is InitSemantics.ONE_SIDE_INIT and spec.sys_init and result.strategy.initial.size:
            from mcsynth.engines.support import state_formula
            from mcsynth.logic.spec import Clause
            f = state_formula(result.strategy, int(result.strategy.initial[0]))
            check_spec = spec.with_sections(sys_init=(Clause(f),))
        res = verify(result.strategy, check_spec, init)
        assert res.ok, res.message


@pytest.mark.parametrize("engine", ALL_ENGINES)
@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_golden_verdicts(engine: str, path: Path) -> None:
    expected = _verdicts(path)
    assert expected, f"{path.name} has no verdict header"
    for spec in _specs(path):
        for init, want in expected.items():
            res = get_engine(engine).synthesize(spec, init=init, timeout=120)
            assert res.status is want, f"{spec.name} under {init.value}: {res.reason}"
            _check(res, spec, init)


def test_golden_corpus_is_nonempty() -> None:
    statuses = {v for p in SPECS for v in _verdicts(p).values()}
    assert {Status.REALIZABLE, Status.UNREALIZABLE} <= statuses


# ---------------------------------------------------------------------------
# random small specs

_IN = (Variable("a", Domain.boolean(), "env"), Variable("u", Domain.int_range(0, 2), "env"))
_OUT = (Variable("b", Domain.boolean(), "sys"), Variable("v", Domain.int_range(0, 2), "sys"))


def _atoms(vs: tuple[Variable, ...], primed: bool) -> st.SearchStrategy[Formula]:
    opts: list[st.SearchStrategy[Formula]] = []
    for v in vs:
        for p in ((False, True) if primed else (False,)):
            n = Name(v.name, p)
            if v.domain.is_bool:
                opts.append(st.just(n))
            else:
                opts.append(st.builds(lambda c, n=n: Op("=", (n, Const(c))),
                                      st.integers(v.domain.lo, v.domain.hi)))
                opts.append(st.builds(lambda c, n=n: Op("<=", (n, Const(c))),
                                      st.integers(v.domain.lo, v.domain.hi)))
    # integer arithmetic across variables (exercises the bit-blasted adders)
    ints = [v for v in vs if v.domain.is_int]
    if primed and ints:
        opts.append(st.builds(lambda x, y: Op("=", (Name(x.name, True),
                                                    Op("%", (Op("+", (Name(y.name), Const(1))),
                                                             Const(3))))),
                              st.sampled_from(ints), st.sampled_from(ints)))
    return st.one_of(opts)


def _formulas(vs: tuple[Variable, ...], primed: bool, depth: int = 2) -> st.SearchStrategy[Formula]:
    base = _atoms(vs, primed)
    return st.recursive(base, lambda sub: st.one_of(
        st.builds(lambda a: Op("!", (a,)), sub),
        st.builds(lambda a, b: Op("&", (a, b)), sub, sub),
        st.builds(lambda a, b: Op("|", (a, b)), sub, sub),
        st.builds(lambda a, b: Op("->", (a, b)), sub, sub)), max_leaves=4)


@st.composite
def random_specs(draw: Any, small: bool = False) -> GR1Spec:
    ins = _IN[:1] if small else draw(st.sampled_from([_IN[:1], _IN[1:], _IN]))
    outs = _OUT[:1] if small else draw(st.sampled_from([_OUT[:1], _OUT[1:], _OUT]))
    allv = ins + outs
    env_next = tuple(Variable(v.name, v.domain, v.owner) for v in ins)
    clauses: list[RawClause] = []
    for _ in range(draw(st.integers(0, 1))):
        clauses.append(RawClause("assume", "init", draw(_formulas(ins, False))))
    for _ in range(draw(st.integers(0, 1))):
        clauses.append(RawClause("guarantee", "init", draw(_formulas(allv, False))))
    for _ in range(draw(st.integers(0, 1))):
        f = draw(_formulas(allv, False))
        g = draw(_atoms(env_next, True).filter(lambda x: _primed(x)))
        clauses.append(RawClause("assume", "safety", Op("->", (f, g))))
    for _ in range(draw(st.integers(0, 2))):
        clauses.append(RawClause("guarantee", "safety", draw(_formulas(allv, True))))
    for _ in range(draw(st.integers(0, 2))):
        clauses.append(RawClause("assume", "justice", draw(_formulas(allv, False))))
    for _ in range(draw(st.integers(0, 2))):
        clauses.append(RawClause("guarantee", "justice", draw(_formulas(allv, False))))
    return build_contract("Random", allv, clauses).to_spec()


def _primed(f: Formula) -> bool:
    from mcsynth.logic.ast import names
    return any(p for _, p in names(f))


_SETTINGS = settings(max_examples=40, deadline=None, database=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@pytest.mark.parametrize("engine", OTHER_ENGINES)
@_SETTINGS
@given(spec=random_specs(), init=st.sampled_from(list(InitSemantics)))
def test_random_specs_agree_with_explicit(engine: str, spec: GR1Spec, init: InitSemantics) -> None:
    try:
        ref = get_engine("explicit").synthesize(spec, init=init)
    except McsynthError:
        # ONE_SIDE_INIT with both init sections: every engine must refuse it
        with pytest.raises(McsynthError):
            get_engine(engine).synthesize(spec, init=init)
        return
    res = get_engine(engine).synthesize(spec, init=init)
    assert res.status is ref.status, (res.reason, ref.reason)
    _check(res, spec, init)


@pytest.mark.parametrize("engine", ALL_ENGINES)
def test_unrealizable_sys_init_and_vacuous_env_init(engine: str) -> None:
    """The edge cases the explicit engine documents, answered alike by every engine."""
    a, b = Name("a"), Name("b")
    vs = (_IN[0], _OUT[0])
    bad_sys = build_contract("BadSys", vs, [
        RawClause("guarantee", "init", Op("&", (b, Op("!", (b,)))))]).to_spec()
    vacuous = build_contract("Vacuous", vs, [
        RawClause("assume", "init", Op("&", (a, Op("!", (a,))))),
        RawClause("guarantee", "justice", Const(False))]).to_spec()
    assert get_engine(engine).synthesize(bad_sys).status is Status.UNREALIZABLE
    res = get_engine(engine).synthesize(vacuous)
    assert res.status is Status.REALIZABLE
    _check(res, vacuous, InitSemantics.ALL_ENV_EXIST_SYS_INIT)


def test_unknown_engine_lists_the_available_ones() -> None:
    with pytest.raises(McsynthError, match="available engines are: .*sat.*smt.*bdd"):
        get_engine("nusmv")


def test_missing_bdd_backend_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    # a None entry in sys.modules makes the import fail, as on a machine without dd
    monkeypatch.setitem(sys.modules, "dd.cudd", None)
    monkeypatch.setitem(sys.modules, "dd.autoref", None)
    from mcsynth.engines.bdd import BddEngine
    spec = build_contract("T", (_IN[0], _OUT[0]), []).to_spec()
    with pytest.raises(McsynthError, match="available backends are: .*pysat.*z3"):
        BddEngine().synthesize(spec)


def test_missing_z3_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import mcsynth.engines.smt as smt
    from mcsynth.synthesis.smt import SmtEngine
    monkeypatch.setitem(sys.modules, "z3", None)
    monkeypatch.setattr(smt, "_z3", None)
    spec = build_contract("T", (_IN[0], _OUT[0]), []).to_spec()
    with pytest.raises(McsynthError, match='needs the backend "z3".*available backends are'):
        SmtEngine().synthesize(spec)


# ---------------------------------------------------------------------------
# bounded-horizon games against the attractor layers of the explicit game graph


def attractor_layers(spec: GR1Spec, goal: Formula) -> tuple[np.ndarray, np.ndarray]:
    """States of the full explicit game and the least k with s in Attr_k(goal) (-1: never).

    Attr_0 = goal, Attr_{k+1} = Attr_k | cpre(Attr_k), with cpre over the game
    graph of :mod:`mcsynth.engines.game` (a state without env moves is in cpre).
    """
    from mcsynth.engines.game import build_game
    game = build_game(spec, init_roots="all")
    n = game.n_states
    attr = game.mask(goal)
    layer = np.where(attr, 0, -1)
    mv_src = game.move_src()
    edge_mv = game.edge_move()
    k = 0
    while True:
        k += 1
        move_ok = np.zeros(game.n_moves, dtype=bool)
        np.logical_or.at(move_ok, edge_mv, attr[game.ans_to])
        state_bad = np.zeros(n, dtype=bool)
        np.logical_or.at(state_bad, mv_src, ~move_ok)
        new = ~state_bad & ~attr
        if not new.any():
            return game.state_matrix(np.arange(n)), layer
        layer[new] = k
        attr = attr | new


@pytest.mark.parametrize("backend", ["sat", "smt"])
@settings(max_examples=15, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(spec=random_specs(), data=st.data())
def test_bounded_horizon_matches_attractor_layers(backend: str, spec: GR1Spec, data: Any) -> None:
    from mcsynth.engines.bounded import BoundedGame
    from mcsynth.logic.spec import Clause
    if any(v.name == "v" for v in spec.outputs):
        # the output climbs at most one step a round, so layers up to 2 and beyond occur
        v, vp = Name("v"), Name("v", True)
        step = Op("&", (Op("<=", (vp, Op("+", (v, Const(1))))),
                        Op("<=", (v, Op("+", (vp, Const(1)))))))
        spec = spec.with_sections(sys_safety=spec.sys_safety + (Clause(step),))
    goal = data.draw(_formulas(spec.variables, False))
    states, layer = attractor_layers(spec, goal)
    kmax = 3
    game = BoundedGame(spec, goal, backend)
    for s, want in zip(states, layer):
        got = game.layer(tuple(int(c) for c in s), kmax)
        assert got == (int(want) if 0 <= want <= kmax else None), (tuple(s), want, got)


@pytest.mark.parametrize("backend", ["sat", "smt"])
def test_bounded_horizon_corridor_closed_form(backend: str) -> None:
    """A robot on a corridor 0..N moving at most one cell a round; a barrier (input a)
    holds it in place but never stays up two rounds in a row.  The barrier blocks every
    step it can, so from cell c with s = N - c steps to go the goal takes 2s rounds when
    the barrier is down now and 2s - 1 when it is up (it must drop next round)."""
    from mcsynth.engines.bounded import BoundedGame
    n = 4
    spec, goal = corridor_spec(n)
    game = BoundedGame(spec, goal, backend)
    for c in range(n + 1):
        for a in (0, 1):
            steps = n - c
            want = 0 if steps == 0 else 2 * steps - a
            assert game.layer((a, c), 2 * n + 1) == want, (a, c)
    states, layer = attractor_layers(spec, goal)
    for s, k in zip(states, layer):
        assert game.layer(tuple(int(v) for v in s), 2 * n + 1) == int(k)


def corridor_spec(n: int) -> tuple[GR1Spec, Formula]:
    """The corridor of :func:`test_bounded_horizon_corridor_closed_form` and its goal."""
    pos = Variable("pos", Domain.int_range(0, n), "sys")
    x, xp = Name("pos"), Name("pos", True)
    spec = build_contract("Corridor", (_IN[0], pos), [
        RawClause("guarantee", "safety", Op("&", (Op("<=", (xp, Op("+", (x, Const(1))))),
                                                  Op("<=", (x, xp))))),
        # a raised barrier (a') holds the robot in place
        RawClause("guarantee", "safety", Op("->", (Name("a", True), Op("=", (xp, x))))),
        # the barrier never stays up two rounds in a row
        RawClause("assume", "safety", Op("->", (Name("a"), Op("!", (Name("a", True),))))),
    ]).to_spec()
    return spec, Op("=", (x, Const(n)))


# ---------------------------------------------------------------------------
# the peers' corpus: gr1c's own specs, with the verdict gr1c and omega give

def _corpus_cases() -> list[tuple[str, str]]:
    import csv

    from conftest import CORPUS
    tsv = CORPUS / "gr1c" / "VERDICTS.tsv"
    if not tsv.is_file():
        return []
    with tsv.open(encoding="utf-8") as f:
        rows = list(csv.DictReader((line for line in f if not line.startswith("# ")),
                                   fieldnames=["file", "gr1c", "omega", "expected", "note"],
                                   delimiter="\t"))
    return [(r["file"], r["expected"]) for r in rows
            if r["expected"] in ("realizable", "unrealizable")]


_CORPUS_CASES = _corpus_cases()
# explicit game states above which a corpus spec is left to the benchmark
_CORPUS_STATES = 130


@functools.lru_cache(maxsize=None)
def _corpus_spec(name: str) -> tuple[GR1Spec, int]:
    """The spec and its explicit game size (-1 when even that is too slow for a unit test)."""
    from conftest import CORPUS

    from mcsynth.engines.game import build_game
    from mcsynth.formats.load import load_module
    spec = load_module(CORPUS / "gr1c" / name).contracts[0].to_spec()
    if math.prod(v.domain.size for v in spec.variables) > 1 << 12:
        return spec, -1
    try:
        return spec, build_game(spec, timeout=2).n_states
    except McsynthError:
        return spec, -1


@pytest.mark.parametrize("engine", OTHER_ENGINES)
@pytest.mark.parametrize("name,expected", _CORPUS_CASES, ids=[c[0] for c in _CORPUS_CASES])
def test_gr1c_corpus_verdicts(engine: str, name: str, expected: str) -> None:
    spec, size = _corpus_spec(name)
    if size < 0 or size > _CORPUS_STATES:
        pytest.skip(f"{size} states: left to the engines benchmark")
    res = get_engine(engine).synthesize(spec, timeout=120)
    assert res.status is Status(expected), res.reason
    _check(res, spec, InitSemantics.ALL_ENV_EXIST_SYS_INIT)


@pytest.mark.parametrize("engine", ALL_ENGINES)
def test_timeout_is_unknown(engine: str) -> None:
    """A budget that runs out is UNKNOWN (exit 4), never a wrong verdict or a traceback."""
    spec = _specs(ENCODINGS / "specs" / "lift3.mcs")[0]
    res = get_engine(engine).synthesize(spec, timeout=1e-9)
    assert res.status is Status.UNKNOWN, res.status
    assert "timeout" in res.reason or "within" in res.reason, res.reason
    assert res.strategy is None


@pytest.mark.parametrize("path", SPECS[:8], ids=[p.stem for p in SPECS[:8]])
def test_bdd_pure_python_backend_agrees(path: Path) -> None:
    """dd.autoref (no CUDD) gives the same verdicts and verified strategies."""
    from mcsynth.engines.bdd import BddEngine
    want = _verdicts(path)[InitSemantics.ALL_ENV_EXIST_SYS_INIT]
    for spec in _specs(path):
        res = BddEngine(backend="autoref").synthesize(spec)
        assert res.status is want and res.stats["backend"] == "dd.autoref"
        _check(res, spec, InitSemantics.ALL_ENV_EXIST_SYS_INIT)


@pytest.mark.parametrize("engine", ["sat", "smt"])
def test_solver_engines_refuse_state_codes_beyond_64_bits(engine: str) -> None:
    # 64 Boolean inputs: a state code x * ysize + y would wrap in int64 and the
    # initial-state check would read garbage (it once gave a wrong verdict)
    wide = tuple(Variable(f"b{i}", Domain.boolean(), "env") for i in range(64))
    spec = build_contract("Wide", wide + (Variable("y", Domain.boolean(), "sys"),), [
        RawClause("guarantee", "justice", Name("y"))]).to_spec()
    with pytest.raises(McsynthError, match="64 bits"):
        get_engine(engine).synthesize(spec)
