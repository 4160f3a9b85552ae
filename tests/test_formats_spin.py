"""SPIN LTL export: one implication, comparisons as macros, next as X."""

from __future__ import annotations

import re

import numpy as np

from mcsynth.formats.spin import write_spin
from mcsynth.logic.ast import Const, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import Contract
from mcsynth.logic.typecheck import RawClause, build_contract


def _spec() -> Contract:
    vs = [Variable("door", BOOL, "env"), Variable("cmd", Domain.enum(["stay", "up"]), "sys"),
          Variable("pos", Domain.int_range(0, 3), "sys")]
    raw = [
        RawClause("assume", "init", Op("!", (Name("door"),))),
        RawClause("assume", "safety", Op("->", (Name("door"), Op("!", (Name("door", True),))))),
        RawClause("assume", "justice", Op("!", (Name("door"),))),
        RawClause("guarantee", "init", Op("&", (Op("=", (Name("pos"), Const(0))),
                                                 Op("=", (Name("cmd"), Const("stay")))))),
        RawClause("guarantee", "safety", Op("->", (Op("=", (Name("pos"), Const(3))),
                                                    Op("=", (Name("pos", True), Const(3)))))),
        RawClause("guarantee", "safety", Op("=", (Name("pos", True),
                                                   Op("+", (Name("pos"), Const(1)))))),
        RawClause("guarantee", "justice", Op("=", (Name("pos"), Const(3)))),
        RawClause("guarantee", "justice", Op("<", (Name("pos"), Name("pos")))),
    ]
    return build_contract("Door", vs, raw)


def _parts(text: str) -> tuple[dict[str, str], str]:
    macros = dict(re.findall(r"^#define (\w+) (.*)$", text, re.M))
    m = re.search(r"ltl (\w+) \{(.*)\}", text, re.S)
    assert m is not None
    return macros, m.group(2)


def test_spin_text_is_one_ltl_implication_over_macros() -> None:
    c = _spec()
    text = write_spin(c)
    macros, body = _parts(text)
    assert re.search(r"ltl Door \{", text)
    assert "'" not in body and not re.search(r"[^=!<>]=[^=]", body)
    assert body.count("(") == body.count(")")
    idents = set(re.findall(r"[A-Za-z_]\w*", body))
    assert idents <= {"door", "X", "true", "false"} | set(macros)
    assert body.count("[]<>") == 3 and ") -> (" in body
    assert "X door" in body


def test_macros_mean_their_comparisons() -> None:
    macros, body = _parts(write_spin(_spec()))
    pos = np.arange(4)
    cmd = np.arange(2)
    env = {"pos": pos, "cmd": cmd}
    # the init guarantee names pos == 0 and cmd == stay (enum index 0)
    assert "p_pos_eq_0" in macros and "p_cmd_eq_stay" in macros
    assert list(eval(macros["p_pos_eq_0"], {}, env)) == list(pos == 0)
    assert list(eval(macros["p_cmd_eq_stay"], {}, env)) == list(cmd == 0)
    # a primed comparison is X of the unprimed macro
    assert "X p_pos_eq_3" in body
    # pos' = pos + 1 mixes now and next: expanded into such propositions
    assert "p_pos_eq_1" in macros and "X p_pos_eq_1" in body


def test_empty_sides_are_true() -> None:
    c = build_contract("Free", [Variable("x", BOOL, "sys")], [])
    _, body = _parts(write_spin(c))
    assert re.fullmatch(r"\s*\(\s*true\s*\) -> \(\s*true\s*\)\s*", body)
