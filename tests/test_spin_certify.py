"""Strategies re-verified by SPIN: every machine mcsynth writes holds, every broken one fails.

The Promela export (:mod:`mcsynth.formats.promela`) and the SPIN run
(:mod:`mcsynth.checking.spin`) are checked both ways on real SPIN runs: a
machine that mcsynth's own model checker accepts must be accepted by SPIN,
and a machine broken on purpose -- one transition answering with other
outputs, one transition removed, one initial node dropped, a goal never
reached -- that mcsynth's checker refuses must be refused by SPIN too (the
test that the export is not vacuous).  The sweep over the peers' corpus
and the robot machines of every Table 1 row is the issue's done-when.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import CORPUS, ENCODINGS
from mcsynth.checking.spin import check_with_spin, parse_pan
from mcsynth.engines.base import InitSemantics
from mcsynth.synthesis.explicit import synthesize
from mcsynth.formats.load import load_module, pick_contract
from mcsynth.formats.promela import write_promela
from mcsynth.logic.parser import parse_text
from mcsynth.logic.spec import GR1Spec
from mcsynth.strategy.mealy import Mealy
from mcsynth.strategy.verify import verify

pytestmark = pytest.mark.skipif(shutil.which("spin") is None or shutil.which("gcc") is None,
                                reason="SPIN (Debian package spin) and gcc are needed")

DEFAULT = InitSemantics.ALL_ENV_EXIST_SYS_INIT
SMALL = ["traffic_light", "thermostat", "gridworld_obstacle"]


def _spec(path: Path) -> GR1Spec:
    return pick_contract(load_module(str(path)), None).to_spec()


def _machine(spec: GR1Spec, init: InitSemantics = DEFAULT) -> Mealy:
    r = synthesize(spec, init=init)
    assert r.strategy is not None, r.reason
    return r.strategy


# ---------------------------------------------------------------------------
# machines broken on purpose (each one checked broken by mcsynth's verify first)


def _rebuild(m: Mealy, state: np.ndarray, mode: np.ndarray, initial: np.ndarray,
             succ: list[list[int]]) -> Mealy:
    ptr = np.zeros(len(succ) + 1, dtype=np.int64)
    ptr[1:] = np.cumsum([len(s) for s in succ])
    to = np.array([j for s in succ for j in s], dtype=np.int64)
    return Mealy(m.inputs, m.outputs, state, mode, initial, ptr, to, None, dict(m.meta))


def _succ(m: Mealy) -> list[list[int]]:
    return [[int(j) for j in m.successors(i)] for i in range(m.n_nodes)]


def _other_output(m: Mealy, spec: GR1Spec, init: InitSemantics, budget: int = 400) -> Mealy | None:
    """``m`` with one transition going to a copy of its target that answers other outputs."""
    k = len(m.inputs)
    grids = [list(v.domain.codes()) for v in m.outputs]
    succ = _succ(m)
    tried = 0
    for u in range(m.n_nodes):
        for pos, j in enumerate(succ[u]):
            for outs in itertools.product(*grids):
                if list(outs) == [int(x) for x in m.state[j, k:]]:
                    continue
                row = m.state[j].copy()
                row[k:] = outs
                s2 = [list(s) for s in succ] + [list(succ[j])]
                s2[u][pos] = m.n_nodes
                bad = _rebuild(m, np.vstack([m.state, row[None]]), np.append(m.mode, m.mode[j]),
                               m.initial, s2)
                if not verify(bad, spec, init).ok:
                    return bad
                tried += 1
                if tried >= budget:
                    return None
    return None


def _dropped_edge(m: Mealy, spec: GR1Spec, init: InitSemantics) -> Mealy | None:
    """``m`` without one transition (an allowed move left unanswered)."""
    succ = _succ(m)
    for u in range(m.n_nodes):
        for pos in range(len(succ[u])):
            s2 = [list(s) for s in succ]
            del s2[u][pos]
            bad = _rebuild(m, m.state, m.mode, m.initial, s2)
            r = verify(bad, spec, init)
            if not r.ok and r.kind == "deadlock":
                return bad
    return None


def _dropped_initial(m: Mealy, spec: GR1Spec, init: InitSemantics) -> Mealy | None:
    for i in range(m.initial.shape[0]):
        bad = _rebuild(m, m.state, m.mode, np.delete(m.initial, i), _succ(m))
        if not verify(bad, spec, init).ok:
            return bad
    return None


def _assert_both_ways(m: Mealy, spec: GR1Spec, init: InitSemantics = DEFAULT,
                      breaks: tuple[str, ...] = ("output",), c_table: bool | None = None) -> None:
    assert verify(m, spec, init).ok
    v = check_with_spin(m, spec, init, timeout=300, c_table=c_table)
    assert v.status == "holds", v.message
    assert v.states and v.states > m.n_nodes   # SPIN explored the closed loop
    makers = {"output": _other_output, "edge": _dropped_edge, "initial": _dropped_initial}
    for what in breaks:
        if what == "any":
            # the first kind of break that exists: a permissive spec (no guarantees)
            # accepts every other output, never a missing answer
            bad = next((b for b in (f(m, spec, init) for f in makers.values())
                        if b is not None), None)
        else:
            bad = makers[what](m, spec, init)
        assert bad is not None, f"no broken variant ({what}) of {spec.name}"
        vb = check_with_spin(bad, spec, init, timeout=300, c_table=c_table)
        assert vb.status == "fails", (what, vb.message)


@pytest.mark.parametrize("name,c_table", [("door", False), ("lift3", True), ("arbiter2", False)])
def test_spin_confirms_and_refuses_on_native_specs(name: str, c_table: bool) -> None:
    """Both ways of writing the machine's answers: Promela statements and C tables."""
    spec = _spec(ENCODINGS / "specs" / f"{name}.mcs")
    _assert_both_ways(_machine(spec), spec, breaks=("output", "edge", "initial"), c_table=c_table)
    assert ("c_decl" in write_promela(_machine(spec), spec, c_table=c_table)) == c_table


def test_spin_confirms_every_small_native_spec() -> None:
    for name in SMALL:
        spec = _spec(ENCODINGS / "specs" / f"{name}.mcs")
        v = check_with_spin(_machine(spec), spec, timeout=300)
        assert v.status == "holds", (name, v.message)


# ---------------------------------------------------------------------------
# the parts of the property, one small machine each


GOAL = """\
contract Goal {
  input  e : bool;
  output y : bool;
  assume { infinitely often e; }
  guarantee { infinitely often y; }
}
"""


def _one_state(spec: GR1Spec, y: int) -> Mealy:
    """A machine with one output value forever: nodes (e, y) for e = 0, 1, all linked."""
    state = np.array([[0, y], [1, y]], dtype=np.int64)
    return Mealy(spec.inputs, spec.outputs, state, np.zeros(2, dtype=np.int64),
                 np.array([0, 1]), np.array([0, 2, 4]), np.array([0, 1, 0, 1]))


def test_a_goal_never_reached_fails_and_env_fairness_is_honoured() -> None:
    spec = parse_text(GOAL, "goal.mcs").contracts[0].to_spec()
    assert check_with_spin(_one_state(spec, 1), spec).status == "holds"
    never = _one_state(spec, 0)
    assert verify(never, spec).kind == "liveness"
    assert check_with_spin(never, spec).status == "fails"
    # without e's justice the same machine wins: the environment may stay unfair
    fair = parse_text(GOAL.replace("infinitely often e", "infinitely often !e && e"),
                      "unfair.mcs").contracts[0].to_spec()
    assert verify(never, fair).ok
    assert check_with_spin(never, fair).status == "holds"


GUARDED = """\
contract Guarded {
  input  e : bool;
  output y : bool;
  assume { init !e; always !e -> !e'; }
  guarantee { always y' <-> e'; }
}
"""


def test_moves_the_assumptions_forbid_need_no_answer() -> None:
    spec = parse_text(GUARDED, "guarded.mcs").contracts[0].to_spec()
    # e stays false: one node (e=0, y=0) answering only e'=0
    m = Mealy(spec.inputs, spec.outputs, np.array([[0, 0]]), np.zeros(1, dtype=np.int64),
              np.array([0]), np.array([0, 1]), np.array([0]))
    assert verify(m, spec).ok
    assert check_with_spin(m, spec).status == "holds"
    loose = parse_text(GUARDED.replace("always !e -> !e';", ""), "loose.mcs").contracts[0].to_spec()
    assert verify(m, loose).kind == "deadlock"
    assert check_with_spin(m, loose).status == "fails"


STARTS = """\
contract Starts {
  input  e : bool;
  output y : bool;
  assume { init !e; }
  guarantee { init !y; always y' <-> !y; infinitely often y; }
}
"""


@pytest.mark.parametrize("init,drop", [(InitSemantics.ALL_INIT, ""),
                                       (InitSemantics.ROBOTICS, ""),
                                       (InitSemantics.ONE_SIDE_INIT, "init !y;"),
                                       (InitSemantics.ONE_SIDE_INIT, "init !e;")])
def test_other_init_semantics(init: InitSemantics, drop: str) -> None:
    text = STARTS.replace(drop, "") if drop else STARTS
    spec = parse_text(text, "starts.mcs").contracts[0].to_spec()
    _assert_both_ways(_machine(spec, init), spec, init, breaks=("initial",))


def test_a_nondeterministic_machine_is_refused_with_a_message() -> None:
    spec = parse_text(GOAL, "goal.mcs").contracts[0].to_spec()
    state = np.array([[0, 0], [0, 1]], dtype=np.int64)
    m = Mealy(spec.inputs, spec.outputs, state, np.zeros(2, dtype=np.int64), np.array([0]),
              np.array([0, 2, 2]), np.array([0, 1]))
    from mcsynth.errors import McsynthError
    with pytest.raises(McsynthError, match="deterministic"):
        write_promela(m, spec)


def test_pan_reports_are_read() -> None:
    ok = "State-vector 28 byte, depth reached 27, errors: 0\n       68 states, stored (91 visited)\n"
    assert parse_pan(ok).status == "holds" and parse_pan(ok).states == 68
    bad = "pan:1: acceptance cycle (at depth 12)\nState-vector 28 byte, depth reached 14, errors: 1\n"
    v = parse_pan(bad)
    assert v.status == "fails" and "acceptance cycle" in v.message
    assert parse_pan("error: max search depth too small\nerrors: 0\n").status == "unknown"
    assert parse_pan("Error: proctype has unconditional self-loop\n").status == "unknown"


# ---------------------------------------------------------------------------
# the command line


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mcsynth", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def test_verify_with_spin_prints_both_verdicts(tmp_path: Path) -> None:
    spec_path = ENCODINGS / "specs" / "arbiter2.mcs"
    out = tmp_path / "a.json"
    assert _cli("synth", str(spec_path), "-o", str(out)).returncode == 0
    r = _cli("verify", str(spec_path), str(out), "--with", "spin")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("holds:") and "spin: holds: errors: 0" in r.stdout
    r = _cli("verify", str(spec_path), str(out), "--with", "spin", "--json")
    data = json.loads(r.stdout)
    assert data["ok"] is True and data["spin"]["status"] == "holds"
    assert data["spin"]["errors"] == 0 and data["spin"]["states"] > 0
    # a broken strategy file: both refuse it, exit 3
    spec = _spec(spec_path)
    from mcsynth.formats.strategy_json import read_strategy, write_strategy
    bad = _other_output(read_strategy(out, spec.variables), spec, DEFAULT)
    assert bad is not None
    write_strategy(bad, tmp_path / "bad.json")
    r = _cli("verify", str(spec_path), str(tmp_path / "bad.json"), "--with", "spin", "--json")
    assert r.returncode == 3
    data = json.loads(r.stdout)
    assert data["ok"] is False and data["spin"]["status"] == "fails"


def test_flow_certify_spin_writes_the_verdicts_into_validation_md(tmp_path: Path) -> None:
    scen = ENCODINGS / "scenarios" / "table1_9_2_2.toml"
    r = _cli("flow", str(scen), "-o", str(tmp_path / "d"), "--no-ros", "-q", "--certify", "spin")
    assert r.returncode == 0, r.stderr
    md = (tmp_path / "d" / "validation.md").read_text(encoding="utf-8")
    assert "## Certificates" in md
    rows = [ln for ln in md.splitlines() if "| C_R" in ln and "| spin |" in ln]
    assert len(rows) == 2 and all("| spin | holds: errors: 0" in ln for ln in rows)
    vj = json.loads((tmp_path / "d" / "validation.json").read_text(encoding="utf-8"))
    assert {c["status"] for c in vj["certificates"].values()} == {"holds"}


# ---------------------------------------------------------------------------
# done-when: the corpus and the robot machines of every Table 1 row


# confirmed (holds; its broken copy fails) but too long for every test run
SPIN_LARGE = {"gen_arbiter7.spc": "3541 nodes, 42143 transitions: 13.6 million SPIN states, "
                                  "185 s of pan (-O0, two shared cores)"}


def _corpus_realizable() -> list[str]:
    from test_explicit_corpus import TOO_LARGE
    manifest = CORPUS / "gr1c" / "VERDICTS.tsv"
    if not manifest.is_file():
        return []
    rows = [ln.split("\t") for ln in manifest.read_text(encoding="utf-8").splitlines()
            if ln.strip() and not ln.startswith("#")]
    return [r[0] for r in rows if len(r) > 3 and r[3] == "realizable" and r[0] not in TOO_LARGE]


@pytest.mark.slow
@pytest.mark.parametrize("name", _corpus_realizable() or ["(corpus missing)"])
def test_spin_on_the_gr1c_corpus(name: str) -> None:
    path = CORPUS / "gr1c" / name
    if not path.is_file():
        pytest.skip("peer corpus not present")
    if name in SPIN_LARGE and not os.environ.get("MCSYNTH_SPIN_ALL"):
        pytest.skip(SPIN_LARGE[name] + "; set MCSYNTH_SPIN_ALL=1 to run it")
    spec = _spec(path)
    _assert_both_ways(_machine(spec), spec, breaks=("any",))


TABLE1 = sorted((ENCODINGS / "scenarios").glob("table1_*.toml"))
# the paper's robot contracts on every row; the robust ones (the flow's default)
# on the small rows only: on table1_25_5_15 they take SPIN 270 s, on 16_4_8 185 s
ROWS = [(p, False) for p in TABLE1] + [(p, True) for p in TABLE1
                                        if p.stem in ("table1_9_2_2", "table1_16_2_2")]


@pytest.mark.slow
@pytest.mark.parametrize("scenario,robust", ROWS,
                         ids=[p.stem + ("-robust" if r else "-paper") for p, r in ROWS])
def test_spin_on_the_robot_machines_of_table1(scenario: Path, robust: bool) -> None:
    from mcsynth.flow.certify import robot_contract
    from mcsynth.flow.pipeline import FlowOptions, run_flow
    from mcsynth.robots.scenario import load_scenario
    result = run_flow(load_scenario(scenario), FlowOptions(executor="inprocess", robust=robust))
    # every robot's machine holds; one of them, broken, fails (the machines of a
    # row are instances of one synthesis, so one broken copy per row suffices)
    for i, (r, m) in enumerate(result.machines.items()):
        spec = robot_contract(result, r).to_spec()
        _assert_both_ways(m, spec, breaks=("output",) if i == 0 else ())


def test_spin_reads_the_initial_states_as_the_semantics_table() -> None:
    """sys_init_unsat: no initial node is right for gr1c's default, wrong for the default."""
    from mcsynth.engines.gr1c_init import gr1c_default
    spec = _spec(ENCODINGS / "specs" / "semantics" / "sys_init_unsat.mcs")
    m = _machine(gr1c_default(spec))
    assert m.initial.size == 0
    assert check_with_spin(m, gr1c_default(spec)).status == "holds"
    assert not verify(m, spec).ok
    assert check_with_spin(m, spec).status == "fails"
