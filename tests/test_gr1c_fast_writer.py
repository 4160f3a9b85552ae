"""The gr1c writer's formula text against a plain reference printer.

``write_gr1c`` formats each shared node once through memo tables and inline
operator cases; the reference below is the definition of the text, written
the obvious way (one recursive call per node of every clause, no tables).
Both must give the same text, clause by clause and as whole files, on the
contracts ``mcsynth flow`` writes, on golden specs, on the corpus round
trips and on random contracts with atoms gr1c has no syntax for.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings

from conftest import CORPUS, ENCODINGS
from mcsynth.errors import SpecError
from mcsynth.formats._common import expand_atom
from mcsynth.formats.gr1c import read_gr1c
from mcsynth.formats.gr1c_writer import Writer, write_gr1c
from mcsynth.logic.ast import CMP_OPS, Const, Formula, Name, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Contract
from test_formats_roundtrip import contracts

_FLIP = {"=": "=", "!=": "!=", "<": ">", "<=": ">=", ">": "<", ">=": "<="}


def _binary(f: Formula) -> bool:
    return isinstance(f, Op) and f.op not in CMP_OPS and f.op != "!"


def ref_text(f: Formula, vs: dict[str, Variable]) -> str:
    """gr1c text of ``f`` (operands that are binary operators in parentheses)."""
    def sub(g: Formula) -> str:
        return f"({ref_text(g, vs)})" if _binary(g) else ref_text(g, vs)

    if isinstance(f, Name):
        return f.name + ("'" if f.primed else "")
    if isinstance(f, Const):
        if not isinstance(f.value, bool):
            raise SpecError(f"cannot write the value {f.value!r} as a gr1c formula", f.loc)
        return str(f.value)
    a = f.args
    if f.op == "!":
        inner = ref_text(a[0], vs)
        return "!" + (f"({inner})" if isinstance(a[0], Op) else inner)
    if f.op in ("&", "|"):
        return f" {f.op} ".join(sub(x) for x in a)
    if f.op in ("->", "<->"):
        return f"{sub(a[0])} {f.op} {sub(a[1])}"
    if f.op == "^":
        return f"!({sub(a[0])} <-> {sub(a[1])})"
    if f.op == "ite":
        c, t, e = (sub(x) for x in a)
        return f"({c} -> {t}) & (!{c} -> {e})"
    if f.op in CMP_OPS:
        direct = ref_comparison(f, vs)
        if direct is not None:
            return direct
        return f"({ref_text(expand_atom(f, vs, 'gr1c', f.loc), vs)})"
    raise SpecError(f'gr1c has no operator "{f.op}" in a clause body', f.loc)


def ref_comparison(f: Op, vs: dict[str, Variable]) -> str | None:
    x, y = f.args
    op = f.op
    if isinstance(x, Const) and isinstance(y, Name):
        x, y, op = y, x, _FLIP[op]
    if not (isinstance(x, Name) and isinstance(y, Const)) or x.name not in vs:
        return None
    d = vs[x.name].domain
    lhs = x.name + ("'" if x.primed else "")
    val = y.value
    if d.is_bool:
        if isinstance(val, bool) and op in ("=", "!="):
            return lhs if val == (op == "=") else "!" + lhs
        return None
    if d.is_enum:
        if isinstance(val, str) and op in ("=", "!="):
            return f"{lhs} {op} {d.values.index(val)}"
        return None
    if isinstance(val, bool) or not isinstance(val, int):
        return None
    if val < d.lo:
        return "True" if op in ("!=", ">", ">=") else "False"
    return f"{lhs} {op} {val - d.lo}"


def _outcome(fn: object, *args: object) -> tuple[str, str]:
    try:
        return ("ok", fn(*args))  # type: ignore[operator]
    except (SpecError, ValueError, KeyError) as e:
        return (type(e).__name__, str(e))


def assert_writes_like_reference(c: Contract) -> None:
    vs = {v.name: v for v in c.inputs + c.outputs}
    w = Writer(c.inputs + c.outputs)
    pieces: list[str] = []
    for side in (c.assumptions, c.guarantees):
        for kind, sec in (("init", side.init), ("safety", side.safety),
                          ("justice", side.justice)):
            for cl in sec:
                if kind == "init":
                    want = _outcome(lambda g: f"({ref_text(g, vs)})" if _binary(g)
                                    else ref_text(g, vs), cl.formula)
                    got = _outcome(w.sub, cl.formula)
                else:
                    want = _outcome(ref_text, cl.formula, vs)
                    got = _outcome(w.emit, cl.formula)
                assert got == want
                if want[0] != "ok":
                    # the file fails with the first clause that does
                    assert _outcome(write_gr1c, c)[0] == want[0]
                    return
                pieces.append(want[1] if kind == "init" else
                              f"[]({want[1]})" if kind == "safety" else f"[]<>({want[1]})")
    text = write_gr1c(c)
    # the clauses, in order, joined as the file joins them
    body = "\n".join(line for line in text.splitlines()
                     if line[:1] not in ("#", "") and not line.startswith(("ENV:", "SYS:")))
    for p in pieces:
        at = body.find(p)
        assert at >= 0
        body = body[at + len(p):]


def _flow_contracts() -> list[tuple[str, Contract]]:
    from mcsynth.robots.contracts import all_contracts
    from mcsynth.robots.scenario import load_scenario
    out = []
    for name in ("table1_25_5_15.toml", "paper_fig2.toml", "flow_lanes.toml"):
        sc = load_scenario(ENCODINGS / "scenarios" / name)
        for robust in (False, True):
            for cname, c in all_contracts(sc, robust=robust).items():
                out.append((f"{name}.{'robust' if robust else 'plain'}.{cname}", c))
    return out


FLOW = _flow_contracts()


@pytest.mark.parametrize("label,c", FLOW, ids=[f[0] for f in FLOW])
def test_flow_contracts_are_written_as_the_reference_writes_them(label: str, c: Contract) -> None:
    assert_writes_like_reference(c)


def test_golden_specs_and_corpus_round_trips_are_written_as_the_reference() -> None:
    from mcsynth.logic.parser import parse_file
    cs = [c for p in sorted((ENCODINGS / "specs").glob("*.mcs")) for c in parse_file(p).contracts]
    for p in sorted((CORPUS / "gr1c").glob("*.spc")):
        try:
            cs.append(read_gr1c(p).contracts[0])
        except SpecError:
            continue
    assert cs
    for c in cs:
        assert_writes_like_reference(c)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(contracts(exotic=True))
def test_random_contracts_are_written_as_the_reference_writes_them(c: Contract) -> None:
    assert_writes_like_reference(c)


def test_shared_nodes_are_written_alike_wherever_they_occur() -> None:
    from mcsynth.logic.domains import BOOL, Domain
    from mcsynth.logic.typecheck import RawClause, build_contract
    x, k = Variable("x", BOOL, "env"), Variable("k", Domain.int_range(2, 5), "sys")
    atom = Op("=", (Name("k", True), Const(3)))
    shared = Op("&", (Op("->", (Name("x"), atom)), Op("!", (atom,))))
    c = build_contract("Shared", [x, k], [
        RawClause("guarantee", "safety", Op("|", (shared, shared))),
        RawClause("guarantee", "init", Op("&", (Name("x"), Op("=", (Name("k"), Const(2)))))),
        RawClause("guarantee", "safety", Op("^", (shared, Name("x"))))])
    assert_writes_like_reference(c)
    text = write_gr1c(c)
    assert "[](((x -> k' = 1) & !(k' = 1)) | ((x -> k' = 1) & !(k' = 1)))" in text
    assert "[](!(((x -> k' = 1) & !(k' = 1)) <-> x))" in text
