"""C_E and C_S written compactly mean what the per-cell contracts meant (issue 18).

The per-cell generators are kept in ``compact_reference``.  On small maps
(obstacles, three robots that claim cells, one-way lanes) the initial
conditions of both contracts are the same BDD, and so are their
transition relations on every state where the robots stand on free cells
and ``free_p`` agrees with the positions -- which the initial states are
and every allowed step keeps (checked too).  The realizability verdicts
agree, and the contracts stay linear in size.
"""

from __future__ import annotations

from typing import Any

import pytest

from compact_reference import old_environment_contract, old_system_contract
from mcsynth.synthesis.registry import get_engine
from mcsynth.engines.bdd import SymbolicGame
from mcsynth.engines.bitblast import Compiler
from mcsynth.engines.base import Status
from mcsynth.logic.ast import Formula, Op, Const, Name, conj, disj, neg
from mcsynth.logic.printer import format_contract
from mcsynth.logic.spec import Clause, Contract
from mcsynth.robots.contracts import all_contracts, environment_contract, system_contract
from mcsynth.robots.scenario import Scenario, parse_scenario
from mcsynth.robots.system import contract_files, gr1c_text, system_text


def _scenario(rows: str, robots: str, targets: str, head: str = "") -> Scenario:
    text = f'{head}\nmap = """\n{rows}\n"""\n[robots]\n{robots}\n[targets]\n{targets}\n'
    return parse_scenario(text, "test.toml", strict=True)


SCENARIOS = {
    "3x3_2": _scenario("A . .\n. # .\n. . B", 'r1 = "A"\nr2 = ["B", 5]', 'T1 = 1\nT2 = 7'),
    "3x3_3": _scenario("A . .\n. # .\nB . C", 'r1 = "A"\nr2 = "B"\nr3 = ["C", 2]', 'T1 = 1'),
    "2x4_3": _scenario("A . # .\nB . . C", 'r1 = "A"\nr2 = "B"\nr3 = "C"', 'T1 = 1\nT2 = 3'),
    "lanes": _scenario(". . .\n. A .\nB . .", 'r1 = "A"\nr2 = "B"', 'T1 = 0\nT2 = 8',
                       head='traffic = "lanes"'),
}


class _Bdds:
    """Both contracts' sections as BDDs of one manager (the old contract's variables)."""

    def __init__(self, old: Contract, new: Contract) -> None:
        assert {v.name: v.domain for v in old.variables} == \
            {v.name: v.domain for v in new.variables}
        self.g = SymbolicGame(old.to_spec())
        self.comp = Compiler(self.g.alg, self.g.vmap)
        self.env = {v.name + ("'" if p else ""): self.g.vb[(v.name, p)].term()
                    for v in old.variables for p in (False, True)}

    def f(self, formula: Formula) -> Any:
        return self.comp.formula(formula, self.env)

    def conj(self, clauses: tuple[Clause, ...]) -> Any:
        return self.g.alg.and_([self.f(c.formula) for c in clauses])


def _invariant(s: Scenario, primed: bool) -> Formula:
    """Every robot on a free cell, ``free_p`` agrees with the positions."""
    g = s.grid
    names = s.robot_names
    parts: list[Formula] = []
    for r in names:
        parts.append(disj([Op("=", (Name(f"position_{r}", primed), Const(n)))
                           for n in g.free_cells]))
    for p in range(g.ncells):
        fp = Name(f"free_{p}", primed)
        if p in g.obstacles:
            parts.append(neg(fp))
        else:
            parts.append(Op("<->", (fp, conj([Op("!=", (Name(f"position_{r}", primed),
                                                          Const(p))) for r in names]))))
    return conj(parts)


def _same_meaning(s: Scenario, old: Contract, new: Contract, side: str) -> None:
    b = _Bdds(old, new)
    g = b.g
    dom = g.dom & g.dom_xp & g.dom_yp
    inv, inv_next = b.f(_invariant(s, False)), b.f(_invariant(s, True))
    # the guarantees matter on the steps the assumptions allow (C_S: the environment moves)
    allowed = inv & b.conj(old.assumptions.safety)
    for part in ("assumptions", "guarantees"):
        o, n = getattr(old, part), getattr(new, part)
        assert b.conj(o.init) & g.dom == b.conj(n.init) & g.dom, f"{part} init"
        assert b.conj(o.justice) == b.conj(n.justice)
        ro, rn = b.conj(o.safety) & dom, b.conj(n.safety) & dom
        where = inv if part == "assumptions" else allowed
        assert ro & where == rn & where, f"{part} safety differ on the reachable states"
    # the invariant holds initially and every step of the side that moves the robots keeps it
    mover = getattr(old, side)
    assert b.conj(mover.init) & g.dom & ~inv == g.bdd.false
    assert b.conj(mover.safety) & dom & inv & ~inv_next == g.bdd.false
    # and it is not vacuous: some reachable state has a step
    assert b.conj(mover.safety) & dom & inv != g.bdd.false


@pytest.mark.parametrize("key", sorted(SCENARIOS))
def test_environment_contract_means_what_the_per_cell_one_meant(key: str) -> None:
    s = SCENARIOS[key]
    _same_meaning(s, old_environment_contract(s), environment_contract(s), "guarantees")


@pytest.mark.parametrize("key", sorted(SCENARIOS))
def test_system_contract_means_what_the_per_cell_one_meant(key: str) -> None:
    s = SCENARIOS[key]
    _same_meaning(s, old_system_contract(s), system_contract(s), "assumptions")


@pytest.mark.parametrize("engine", ["explicit", "bdd"])
def test_realizability_verdicts_agree(engine: str) -> None:
    s = SCENARIOS["3x3_2"]
    eng = get_engine(engine)
    for old, new in ((old_environment_contract(s), environment_contract(s)),
                     (old_system_contract(s), system_contract(s))):
        a = eng.synthesize(old.to_spec(), strategy=False, timeout=300)
        b = eng.synthesize(new.to_spec(), strategy=False, timeout=300)
        assert a.status is b.status is Status.REALIZABLE, (old.name, a.status, b.status)


def test_size_grows_linearly_with_cells_times_robots() -> None:
    """Twice the robots, at most ~twice C_E's and C_S's text; four times the cells, at most
    four times (the per-cell C_E grew with cells x robots^2: 3.5x from 6 to 12 robots)."""

    def size(n: int, k: int) -> tuple[int, int]:
        rows = "\n".join(" ".join("." for _ in range(n)) for _ in range(n))
        robots = "\n".join(f'r{i} = {i * 2}' for i in range(1, k + 1))
        s = _scenario(rows, robots, "T1 = 3")
        return (len(format_contract(environment_contract(s))),
                len(format_contract(system_contract(s))))

    few, many, wide = size(16, 6), size(16, 12), size(32, 12)
    for a, b in zip(few, many):
        assert b < 2.6 * a, (few, many)
    for a, b in zip(many, wide):
        assert b < 4.2 * a, (many, wide)


def test_system_file_from_printed_contracts_is_the_same_text() -> None:
    """The flow and ``scenario contracts`` print each contract once and reuse the text."""
    s = SCENARIOS["3x3_3"]
    cons = all_contracts(s, robust=True)
    texts = {n: format_contract(c) for n, c in cons.items()}
    assert system_text(s, cons, robust=True, texts=texts) == system_text(s, cons, robust=True)
    files = contract_files(s, robust=True, formats=())
    assert files["system.mcs"] == system_text(s, cons, robust=True)


def test_gr1c_export_is_written_on_small_maps_and_declined_on_large_ones() -> None:
    """gr1c compares variables with constants only: the export spells ``position_r1' !=
    position_r2'`` value by value, fine on 9 cells, hundreds of MB on 900."""
    small = gr1c_text(environment_contract(SCENARIOS["3x3_2"]))
    assert not small.startswith("# C_E is not written") and "position_r1" in small
    rows = "\n".join(" ".join("." for _ in range(10)) for _ in range(10))
    big = _scenario(rows, 'r1 = 0\nr2 = 99', "T1 = 50")
    for c in (environment_contract(big), system_contract(big)):
        text = gr1c_text(c)
        assert text.count("\n") == 1 and text.startswith(f"# {c.name} is not written for gr1c")
