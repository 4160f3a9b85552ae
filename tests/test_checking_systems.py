"""Golden system files: expected verdicts and blamed clauses; both model checkers agree.

Each ``encodings/systems/*.mcs`` states what its checks give in header
comments::

    # expect: <check number>.<obligation id> <OK|FAILS|UNKNOWN> [clause C:line] [blame C1,C2] [kind k]
    # expect: all OK

An obligation without an ``expect`` line must be OK.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from conftest import CORPUS, ENCODINGS
from mcsynth.checking.fragment import holds_on_lasso
from mcsynth.checking.obligations import Obligation, Options, check_decl, run_checks
from mcsynth.contracts import clause_formula
from mcsynth.logic.parser import parse_file
from mcsynth.logic.spec import CheckDecl, ContractRef, Module

SYSTEMS = sorted((ENCODINGS / "systems").glob("*.mcs"))
_EXPECT = re.compile(r"#\s*expect:\s*(\S+)\s+(OK|FAILS|UNKNOWN)(.*)$")
_KIND_WORD = {"initial": "init", "safety": "safety", "liveness": "justice"}


def expectations(path: Path) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for line in path.read_text().splitlines():
        m = _EXPECT.match(line.strip())
        if not m or m.group(1) == "all":
            continue
        rest = m.group(3).split()
        e: dict[str, Any] = {"verdict": m.group(2)}
        for k, v in zip(rest[::2], rest[1::2]):
            e[k] = v
        out[m.group(1)] = e
    return out


def numbered(module: Module, opts: Options) -> list[tuple[str, Obligation]]:
    out = []
    for i, d in enumerate(module.checks, 1):
        for ob in check_decl(d, module, opts):
            out.append((f"{i}.{ob.id}", ob))
    return out


def replays(ob: Obligation) -> None:
    """A failure's lasso satisfies its claim and violates the failing clause."""
    assert ob.trace and ob.loop is not None
    if ob.claim is not None:
        assert holds_on_lasso(ob.claim, ob.scope, ob.trace, ob.loop), ob.title
    if ob.clause is not None and ob.kind is not None and ob.check == "refines":
        f = clause_formula(_KIND_WORD[ob.kind], ob.clause)
        assert not holds_on_lasso(f, ob.scope, ob.trace, ob.loop), ob.title


def test_there_are_passing_and_failing_systems() -> None:
    verdicts = {e["verdict"] for p in SYSTEMS for e in expectations(p).values()}
    assert "FAILS" in verdicts and len(SYSTEMS) >= 5
    assert any("all OK" in p.read_text() for p in SYSTEMS)


@pytest.mark.parametrize("path", SYSTEMS, ids=lambda p: p.stem)
def test_golden_system(path: Path) -> None:
    module = parse_file(path)
    expect = expectations(path)
    got = dict(numbered(module, Options(method="explicit")))
    assert set(expect) <= set(got), sorted(got)
    for oid, ob in got.items():
        e = expect.get(oid, {"verdict": "OK"})
        assert ob.verdict == e["verdict"], (oid, ob.verdict, ob.message)
        if "clause" in e:
            owner, line = e["clause"].split(":")
            assert ob.contract == owner and ob.clause is not None and ob.clause.loc is not None
            assert ob.clause.loc.line == int(line), (oid, ob.clause.loc)
        if "blame" in e:
            assert set(ob.blame) == set(e["blame"].split(",")), (oid, ob.blame)
        if "kind" in e:
            assert ob.kind == e["kind"], (oid, ob.kind)
        if ob.verdict == "FAILS" and ob.trace:
            replays(ob)
        if ob.check == "compatible" and ob.verdict == "OK":
            replays(ob)


@pytest.mark.parametrize("path", SYSTEMS, ids=lambda p: p.stem)
def test_explicit_and_bmc_agree_on_golden_systems(path: Path) -> None:
    module = parse_file(path)
    ex = numbered(module, Options(method="explicit"))
    bmc = numbered(module, Options(method="bmc"))
    assert [k for k, _ in ex] == [k for k, _ in bmc]
    for (oid, a), (_, b) in zip(ex, bmc):
        # the BMC may lack the bound to prove a validity; it never contradicts
        assert b.verdict in (a.verdict, "UNKNOWN"), (oid, a.verdict, b.verdict)
        if a.verdict == "FAILS":
            assert b.verdict == "FAILS", oid
            # the lassos may differ, and with them the clauses they violate,
            # but not the sub-contract the failing clause belongs to
            assert b.contract == a.contract, oid
            if b.trace:
                replays(b)


def _corpus_modules() -> list[Path]:
    files = sorted((CORPUS / "gr1c").glob("*.spc")) if CORPUS.exists() else []
    return files


@pytest.mark.skipif(not CORPUS.exists(), reason="peer corpus not present")
def test_explicit_and_bmc_agree_on_corpus_assumptions() -> None:
    """Compatibility and vacuity of every small gr1c spec: same verdicts both ways."""
    from mcsynth.formats.load import load_module
    from mcsynth.errors import McsynthError
    checked = 0
    for path in _corpus_modules():
        try:
            module = load_module(str(path))
        except McsynthError:
            continue  # files gr1c rejects are rejected here too (tested elsewhere)
        for c in module.contracts:
            size = 1
            for v in c.variables:
                size *= v.domain.size
            # small enough for the explicit checker, so both must decide
            if size > 256 or len(c.assumptions) == 0:
                continue
            for kind in ("compatible", "vacuity"):
                d = CheckDecl(kind, (ContractRef(c.name),))
                a = check_decl(d, module, Options(method="explicit"))
                b = check_decl(d, module, Options(method="bmc"))
                for x, y in zip(a, b):
                    known = {x.verdict, y.verdict} - {"UNKNOWN"}
                    assert len(known) <= 1, (path.name, x.id, x.verdict, y.verdict)
                    # a witness needs no completeness bound: the BMC finds it too
                    if x.id in ("compatible", "vacuity:satisfiable") and x.verdict == "OK":
                        assert y.verdict == "OK", (path.name, x.id)
                    for ob in (x, y):
                        if ob.check == "compatible" and ob.verdict == "OK":
                            replays(ob)
                checked += 1
    assert checked >= 10


def test_no_checks_means_consistency_of_each_contract(tmp_path: Path) -> None:
    f = tmp_path / "two.mcs"
    f.write_text("contract A { input x : bool; output y : bool; "
                 "guarantee { always y' <-> x'; } }\n"
                 "contract B { input x : bool; output y : bool; "
                 "guarantee { always y' <-> !y; infinitely often y && x; } }\n")
    obs = run_checks(parse_file(f))
    assert [(o.check, o.verdict) for o in obs] == [("consistent", "OK"), ("consistent", "FAILS")]
