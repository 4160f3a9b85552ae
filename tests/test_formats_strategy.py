"""Strategy JSON (gr1c automaton layout) both ways, and DOT export.

Strategies synthesized by the explicit engine are written, read back and
still pass ``verify``; the JSON has exactly gr1c's keys; malformed files
give clear errors.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import CORPUS
from mcsynth.errors import SpecError
from mcsynth.formats.dot import mealy_to_dot, write_dot
from mcsynth.formats.gr1c import parse_gr1c, read_gr1c
from mcsynth.formats.strategy_json import (
    dumps_strategy, loads_strategy, mealy_to_json, read_strategy, write_strategy,
)
from mcsynth.logic.ast import Const, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import GR1Spec
from mcsynth.logic.typecheck import RawClause, build_contract
from mcsynth.strategy.mealy import Mealy


def _door() -> GR1Spec:
    vs = [Variable("door", BOOL, "env"), Variable("cmd", Domain.enum(["stay", "up"]), "sys"),
          Variable("pos", Domain.int_range(1, 3), "sys")]
    raw = [
        RawClause("assume", "init", Op("!", (Name("door"),))),
        RawClause("assume", "justice", Op("!", (Name("door"),))),
        RawClause("guarantee", "init", Op("=", (Name("pos"), Const(1)))),
        RawClause("guarantee", "safety", Op("->", (Name("door"), Op("=", (Name("pos", True),
                                                                          Name("pos")))))),
        RawClause("guarantee", "safety", Op("<->", (Op("=", (Name("cmd", True), Const("up"))),
                                                     Op(">", (Name("pos", True), Name("pos")))))),
        RawClause("guarantee", "safety", Op("<=", (Name("pos", True),
                                                    Op("+", (Name("pos"), Const(1)))))),
        RawClause("guarantee", "justice", Op("=", (Name("pos"), Const(3)))),
        RawClause("guarantee", "justice", Op("=", (Name("pos"), Const(1)))),
    ]
    return build_contract("Door", vs, raw).to_spec()


def _synth(spec: GR1Spec) -> Mealy:
    from mcsynth.synthesis.explicit import synthesize
    r = synthesize(spec)
    assert r.strategy is not None, r.reason
    return r.strategy


def _same(a: Mealy, b: Mealy) -> None:
    assert a.variables == b.variables
    for f in ("state", "mode", "initial", "trans_ptr", "trans_to"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_json_round_trip_keeps_the_machine_and_it_still_verifies(tmp_path: Path) -> None:
    from mcsynth.strategy.verify import verify
    spec = _door()
    m = _synth(spec)
    p = tmp_path / "door.json"
    write_strategy(m, p)
    back = read_strategy(p, spec.variables)
    _same(m, back)
    assert verify(back, spec).ok
    # without the spec, the file alone restores the enum names
    alone = read_strategy(p)
    assert alone.variables == spec.variables


def test_json_has_the_gr1c_layout() -> None:
    m = _synth(_door())
    obj = json.loads(dumps_strategy(m))
    assert obj["version"] == 1 and set(obj) >= {"gr1c", "date", "extra", "ENV", "SYS", "nodes"}
    assert obj["ENV"] == [{"door": "boolean"}]
    assert obj["SYS"] == [{"cmd": [0, 1]}, {"pos": [1, 3]}]
    assert obj["mcsynth"]["enums"] == {"cmd": ["stay", "up"]}
    assert len(obj["nodes"]) == m.n_nodes
    for nid, node in obj["nodes"].items():
        assert set(node) == {"state", "mode", "rgrad", "initial", "trans"}
        assert len(node["state"]) == 3
        assert all(str(t) in obj["nodes"] for t in node["trans"])
    assert sum(n["initial"] for n in obj["nodes"].values()) == len(m.initial)
    assert mealy_to_json(m)["nodes"] == obj["nodes"]


def test_gr1c_style_zero_based_values_are_shifted_into_the_spec_range() -> None:
    spec = _door()
    m = _synth(spec)
    obj = mealy_to_json(m)
    obj.pop("mcsynth")
    obj["SYS"] = [{"cmd": [0, 1]}, {"pos": [0, 2]}]
    for node in obj["nodes"].values():
        node["state"][2] -= 1
    _same(m, loads_strategy(json.dumps(obj), "g.json", spec.variables))


@pytest.mark.skipif(not (CORPUS / "gr1c").is_dir(), reason="peer corpus not present")
def test_a_gr1c_corpus_strategy_round_trips() -> None:
    from mcsynth.strategy.verify import verify
    spec = read_gr1c(CORPUS / "gr1c" / "examples_trivial.spc").contracts[0].to_spec()
    m = _synth(spec)
    back = loads_strategy(dumps_strategy(m), "t.json", spec.variables)
    _same(m, back)
    assert verify(back, spec).ok


def _tiny() -> str:
    spec = parse_gr1c("ENV: x;\nSYS: y;\nSYSTRANS: [](y' <-> x');\n").contracts[0].to_spec()
    return dumps_strategy(_synth(spec))


@pytest.mark.parametrize("mutate,msg", [
    (lambda o: o.pop("nodes"), 'missing key "nodes"'),
    (lambda o: o.update(version=2), "unsupported version"),
    (lambda o: o.update(ENV=[{"x": "int"}]), "domain must be"),
    (lambda o: o["nodes"]["0"].update(state=[0]), "state must list 2 values"),
    (lambda o: o["nodes"]["0"].update(state=[0, 5]), "outside"),
    (lambda o: o["nodes"]["0"].update(trans=[99]), "unknown node 99"),
    (lambda o: o["nodes"]["0"].pop("trans"), 'has no "trans"'),
    (lambda o: o["nodes"]["0"].update(initial="yes"), '"initial" must be'),
])
def test_malformed_strategies_are_clear_errors(mutate, msg: str) -> None:  # type: ignore[no-untyped-def]
    obj = json.loads(_tiny())
    mutate(obj)
    with pytest.raises(SpecError, match="malformed strategy") as exc:
        loads_strategy(json.dumps(obj), "bad.json")
    assert msg in exc.value.message


def test_json_syntax_errors_are_located() -> None:
    with pytest.raises(SpecError) as exc:
        loads_strategy('{"version": 1,\n "ENV": [}', "bad.json")
    assert exc.value.loc is not None and exc.value.loc.line == 2


def test_variables_that_do_not_match_the_spec_are_refused() -> None:
    text = _tiny()
    other = (Variable("a", BOOL, "env"), Variable("y", BOOL, "sys"))
    with pytest.raises(SpecError, match="do not match"):
        loads_strategy(text, "t.json", other)


def test_dot_shows_every_node_with_its_values(tmp_path: Path) -> None:
    m = _synth(_door())
    text = mealy_to_dot(m, "door")
    assert text.startswith('digraph "door" {') and text.rstrip().endswith("}")
    for i in range(m.n_nodes):
        assert f"  n{i} [label=" in text
    assert text.count(" -> n") == m.n_transitions + len(m.initial)
    assert "cmd=stay" in text or "cmd=up" in text
    assert "door=false" in text and "pos=1" in text
    assert text.count("peripheries=2") == len(set(int(i) for i in m.initial))
    p = tmp_path / "d.dot"
    write_dot(m, p)
    assert p.read_text() == mealy_to_dot(m)
