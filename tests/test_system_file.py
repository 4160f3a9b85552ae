"""The generated system file: its checks pass, the paper's relations fail for the stated reasons."""

from __future__ import annotations

from pathlib import Path

from conftest import ENCODINGS

from mcsynth.checking.fragment import holds_on_lasso
from mcsynth.checking.obligations import Obligation, check_decl, run_checks
from mcsynth.logic.ast import names
from mcsynth.logic.parser import parse_text
from mcsynth.logic.printer import format_module
from mcsynth.robots.scenario import load_scenario
from mcsynth.robots.system import contract_files, paper_relations, system_checks, system_module

SMALL = ENCODINGS / "scenarios" / "table1_9_2_2.toml"


def _replays(o: Obligation) -> bool:
    assert o.claim is not None and o.trace
    return holds_on_lasso(o.claim, o.scope, o.trace, o.loop if o.loop is not None else 0)


def test_every_check_of_the_generated_file_holds(tmp_path: Path) -> None:
    s = load_scenario(SMALL)
    text = contract_files(s, formats=())["system.mcs"]
    (tmp_path / "system.mcs").write_text(text)
    mod = parse_text(text, str(tmp_path / "system.mcs"))
    assert mod.checks == system_checks(s, {c.name: c for c in mod.contracts})
    kinds = {(d.kind, type(d.args[0]).__name__) for d in mod.checks}
    assert kinds == {("compatible", "ContractRef"), ("consistent", "ContractRef"),
                     ("compatible", "ContractOp"), ("consistent", "ContractOp")}
    obs = run_checks(mod)
    assert obs and all(o.verdict == "OK" for o in obs), [(o.title, o.message) for o in obs
                                                         if o.verdict != "OK"]
    # compatibility comes with a witness run of the assumptions
    for o in obs:
        if o.check == "compatible":
            assert _replays(o), o.title


def test_the_flow_writes_the_same_checks() -> None:
    s = load_scenario(SMALL)
    mod = system_module(s)
    again = parse_text(format_module(mod), "system.mcs")
    assert again.checks == mod.checks == system_checks(s)


def test_the_papers_relations_are_documented_comments() -> None:
    s = load_scenario(SMALL)
    text = contract_files(s, formats=())["system.mcs"]
    for rel in paper_relations(s):
        line = "# " + format_module(parse_text("", "x").__class__((), (rel.check,))).strip()
        assert line in text
        assert f"# expected {rel.expected}: {rel.reason}" in text
    assert "refinement is A ⊇ A'" in text


def _outputs(mod: object, name: str) -> set[str]:
    return {v.name for v in mod.contract(name).outputs}  # type: ignore[attr-defined]


def test_the_papers_relations_fail_for_the_documented_reasons() -> None:
    s = load_scenario(SMALL)
    mod = system_module(s)
    rels = paper_relations(s)
    assert [r.expected for r in rels] == ["FAILS"] * len(rels)
    parts = [c.name for c in mod.contracts if c.name != "C_S"]
    for rel in rels:
        obs = check_decl(rel.check, mod)
        # C_E assumes nothing (no initial stay): its environment obligation holds trivially
        assert all(o.verdict == ("OK" if o.id == "env:C_E" else "FAILS") for o in obs), \
            [(o.id, o.verdict) for o in obs]
        obs = [o for o in obs if o.id != "env:C_E"]
        for o in obs:
            # every counterexample really violates what it claims to
            assert _replays(o), o.title
            assert o.clause is not None
        left, right = rel.check.args
        if rel.check.args[1].__class__.__name__ == "ContractRef" and \
                left.__class__.__name__ == "ContractRef":
            part = right.name  # type: ignore[union-attr]
            half = next(o for o in obs if o.id == "assumptions")
            # the part's assumptions leave one of C_S's assumptions open: one
            # about variables the part does not read, or ones it produces itself
            assert half.contract == "C_S" and half.side == "assumption"
            read = {n for n, _ in names(half.clause.formula)}  # type: ignore[union-attr]
            theirs = {v.name for v in mod.contract(part).variables}
            assert (read - theirs) or (read & _outputs(mod, part)), (part, read)
        else:
            by_id = {o.id: o for o in obs}
            assert set(by_id) == {"impl"} | {f"env:{p}" for p in parts if p != "C_E"}
            for p in parts:
                if p == "C_E":
                    continue
                o = by_id[f"env:{p}"]
                # circular: what p assumes is another part's output
                read = {n for n, _ in names(o.clause.formula)}  # type: ignore[union-attr]
                others = set().union(*(_outputs(mod, q) for q in parts if q != p))
                assert o.contract == p and read & others, (p, read)
