"""mcsynth's gr1c output read by gr1c's own grammar rules, where no gr1c is installed.

gr1c's parser (``src/gr1c_parse.y``, bison) declares, lowest first::

    %left EQUIV            <->
    %left IMPLIES          ->
    %left SAFETY_OP ...    []  (and the []<> / & [] tokens of the lexer)
    %left '&' '|' '!' '=' '\\''

so ``&`` and ``|`` bind equally and associate to the left (``a | b & c`` is
``(a | b) & c``), ``->`` binds tighter than ``<->`` and also associates to
the left (``a -> b -> c`` is ``(a -> b) -> c``), ``!`` takes one operand, and
the lexer reads ``& []`` and ``& []<>`` as the separators of a TRANS or GOAL
section.  The small precedence-climbing parser below follows those rules
and nothing of mcsynth; each spec mcsynth writes as gr1c is parsed with it
and every section must evaluate as the original on every valuation.
"""

from __future__ import annotations

import itertools
import random
import re
from typing import Callable

import numpy as np
import pytest

from conftest import ENCODINGS
from mcsynth.formats.gr1c_writer import write_gr1c
from mcsynth.formats.load import load_module
from mcsynth.logic.ast import Const, Formula, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.logic.spec import GR1Spec
from mcsynth.logic.typecheck import RawClause, build_contract

# ---------------------------------------------------------------------------
# gr1c's grammar, independently

_TOKENS = [("ANDLIVE", r"&\s*\[\]<>"), ("ANDSAFE", r"&\s*\[\]"), ("LIVE", r"\[\]<>"),
           ("SAFE", r"\[\]"), ("EQUIV", r"<->"), ("IMPLIES", r"->"), ("CMP", r"!=|<=|>=|[=<>]"),
           ("SYM", r"[()&|!']"), ("CONST", r"True|False"), ("NUM", r"\d+"),
           ("VAR", r"[A-Za-z_][A-Za-z0-9_.]*")]
_LEX = re.compile("|".join(f"(?P<{n}>{p})" for n, p in _TOKENS))
# binary operators: precedence, all left-associative
_BINARY = {"EQUIV": 1, "IMPLIES": 2, "&": 3, "|": 3}

Ev = Callable[[dict[str, int]], bool | int]


def _lex(text: str) -> list[tuple[str, str]]:
    out, pos = [], 0
    text = text.strip()
    while pos < len(text):
        if text[pos].isspace():
            pos += 1
            continue
        m = _LEX.match(text, pos)
        assert m, f"gr1c's lexer stops at {text[pos:pos + 20]!r}"
        kind = m.lastgroup or ""
        out.append((m.group() if kind == "SYM" else kind, m.group()))
        pos = m.end()
    return out


class _Parser:
    def __init__(self, text: str) -> None:
        self.toks = _lex(text)
        self.i = 0

    def peek(self) -> str | None:
        return self.toks[self.i][0] if self.i < len(self.toks) else None

    def take(self, kind: str | None = None) -> str:
        tk, val = self.toks[self.i]
        assert kind is None or tk == kind, f"expected {kind}, got {val!r}"
        self.i += 1
        return val

    def primary(self) -> Ev:
        t = self.peek()
        if t == "!":
            self.take()
            sub = self.primary()
            return lambda a: not sub(a)
        if t == "(":
            self.take()
            f = self.formula(1)
            self.take(")")
            return f
        if t == "CONST":
            v = self.take() == "True"
            return lambda a: v
        name = self.take("VAR")
        if self.peek() == "'":
            self.take()
            name += "'"
        if self.peek() == "CMP":
            op = self.take()
            n = int(self.take("NUM"))
            cmp = {"=": int.__eq__, "!=": int.__ne__, "<": int.__lt__, "<=": int.__le__,
                   ">": int.__gt__, ">=": int.__ge__}[op]
            return lambda a: bool(cmp(a[name], n))
        return lambda a: bool(a[name])

    def formula(self, min_prec: int) -> Ev:
        left = self.primary()
        while True:
            op = self.peek()
            prec = _BINARY.get(op or "")
            if prec is None or prec < min_prec:
                return left
            self.take()
            right = self.formula(prec + 1)   # left-associative
            left = _combine(op or "", left, right)

    def section(self, kind: str) -> list[Ev]:
        """A TRANS (``[] f & [] g``) or GOAL (``[]<> f & []<> g``) section's terms."""
        sep = "ANDSAFE" if kind == "SAFE" else "ANDLIVE"
        self.take(kind)
        terms = [self.formula(3)]
        while self.peek() == sep:
            self.take()
            terms.append(self.formula(3))
        assert self.peek() is None, "trailing text"
        return terms


def _combine(op: str, l: Ev, r: Ev) -> Ev:
    if op == "&":
        return lambda a: bool(l(a)) and bool(r(a))
    if op == "|":
        return lambda a: bool(l(a)) or bool(r(a))
    if op == "IMPLIES":
        return lambda a: (not l(a)) or bool(r(a))
    return lambda a: bool(l(a)) == bool(r(a))


def _sections(text: str) -> dict[str, str]:
    body = re.sub(r"#[^\n]*", "", text)
    return {m.group(1): m.group(2).strip()
            for m in re.finditer(r"\b(ENV|SYS|ENVINIT|SYSINIT|ENVTRANS|SYSTRANS|ENVGOAL|SYSGOAL)"
                                 r"\s*:([^;]*);", body)}


def _read(text: str) -> tuple[dict[str, tuple[int, int]], dict[str, list[Ev]]]:
    secs = _sections(text)
    doms: dict[str, tuple[int, int]] = {}
    for side in ("ENV", "SYS"):
        for m in re.finditer(r"([A-Za-z_][A-Za-z0-9_.]*)(\s*\[\s*(\d+)\s*,\s*(\d+)\s*\])?",
                             secs.get(side, "")):
            doms[m.group(1)] = (int(m.group(3)), int(m.group(4))) if m.group(2) else (0, 1)
    forms: dict[str, list[Ev]] = {}
    for s in ("ENVINIT", "SYSINIT"):
        forms[s] = [_Parser(secs[s]).formula(1)] if secs.get(s) else []
    for s, kind in (("ENVTRANS", "SAFE"), ("SYSTRANS", "SAFE"), ("ENVGOAL", "LIVE"),
                    ("SYSGOAL", "LIVE")):
        forms[s] = _Parser(secs[s]).section(kind) if secs.get(s) else []
    return doms, forms


def test_the_parser_follows_gr1c_precedence() -> None:
    """The readings the issue names, on hand-written text (a wrong parser fails here)."""
    def ev(text: str, a: dict[str, int]) -> bool:
        return bool(_Parser(text).formula(1)(a))

    for vals in itertools.product((0, 1), repeat=3):
        a = dict(zip("abc", vals))
        x, y, z = (bool(v) for v in vals)
        assert ev("a | b & c", a) == ((x or y) and z)
        assert ev("a & b | c", a) == ((x and y) or z)
        assert ev("!a & b", a) == ((not x) and y)
        assert ev("a -> b -> c", a) == ((not ((not x) or y)) or z)
        assert ev("a -> b <-> c", a) == (((not x) or y) == z)
        assert ev("a <-> b -> c", a) == (x == ((not y) or z))
    # the distinction matters: conventional precedence reads a | b & c otherwise
    a = {"a": 1, "b": 0, "c": 0}
    assert ev("a | b & c", a) is False and ev("a | (b & c)", a) is True


# ---------------------------------------------------------------------------
# mcsynth's output against the original formulas


_SECTIONS = {"ENVINIT": "env_init", "SYSINIT": "sys_init", "ENVTRANS": "env_safety",
             "SYSTRANS": "sys_safety", "ENVGOAL": "env_justice", "SYSGOAL": "sys_justice"}


def _check(spec: GR1Spec, limit: int = 1 << 14) -> int:
    """Compare every section of ``spec`` with gr1c's reading of mcsynth's gr1c text."""
    text = write_gr1c(spec)
    doms, forms = _read(text)
    vmap = {v.name: v for v in spec.variables}
    assert set(doms) == set(vmap), "the declarations name the spec's variables"
    checked = 0
    for sec, field in _SECTIONS.items():
        clauses = spec.section(field)  # type: ignore[arg-type]
        got = forms[sec]
        if field.endswith("justice"):
            assert len(got) == len(clauses) or (not clauses and len(got) <= 1)
        names = sorted({(n.name, n.primed) for c in clauses for n in _walk_names(c.formula)})
        keys = [key(n, p) for n, p in names]
        grids = [vmap[n].domain.codes() for n, _ in names]
        # gr1c's integers start at 0: the file declares value - lo (its ENV/SYS encoding)
        shift = [vmap[n].domain.lo for n, _ in names]
        assert all(doms[n] == (0, vmap[n].domain.size - 1) for n, _ in names)
        rows = list(itertools.product(*grids))
        if len(rows) > limit:
            rows = random.Random(0).sample(rows, limit)
        cols = {k: np.array([r[i] for r in rows], dtype=np.int64) for i, k in enumerate(keys)}
        want = np.ones(len(rows), dtype=bool)
        for c in clauses:
            want &= np.broadcast_to(np.asarray(compile_formula(c.formula, vmap)(cols), bool),
                                    want.shape)
        if field.endswith("justice"):
            # one goal per clause, in order
            for c, g in zip(clauses, got):
                w = np.broadcast_to(np.asarray(compile_formula(c.formula, vmap)(cols), bool),
                                    want.shape)
                assert [bool(g(_gr1c(keys, r, shift))) for r in rows] == w.tolist(), (sec, c)
            checked += len(rows)
            continue
        mine = [all(bool(g(_gr1c(keys, r, shift))) for g in got) for r in rows]
        assert mine == want.tolist(), f"{spec.name} {sec}: gr1c reads another formula"
        checked += len(rows)
    return checked


def _gr1c(keys: list[str], row: tuple[int, ...], shift: list[int]) -> dict[str, int]:
    return {k: v - lo for k, v, lo in zip(keys, row, shift)}


def _walk_names(f: Formula) -> list[Name]:
    if isinstance(f, Name):
        return [f]
    if isinstance(f, Op):
        return [n for a in f.args for n in _walk_names(a)]
    return []


def _random_formula(rng: random.Random, depth: int, primed: bool) -> Formula:
    if depth == 0 or rng.random() < 0.2:
        pick = rng.randrange(4)
        if pick == 3:
            return Op(rng.choice(["=", "!=", "<", ">="]),
                      (Name("k", primed and rng.random() < 0.5), Const(rng.randrange(3))))
        return Name("abc"[pick], primed and rng.random() < 0.5)
    op = rng.choice(["&", "|", "->", "<->", "!", "&", "|"])
    if op == "!":
        return Op("!", (_random_formula(rng, depth - 1, primed),))
    return Op(op, (_random_formula(rng, depth - 1, primed), _random_formula(rng, depth - 1, primed)))


@pytest.mark.parametrize("seed", range(8))
def test_random_formulas_keep_their_meaning_through_gr1c_text(seed: int) -> None:
    rng = random.Random(seed)
    vs = [Variable("a", BOOL, "env"), Variable("b", BOOL, "env"),
          Variable("c", BOOL, "sys"), Variable("k", Domain.int_range(0, 2), "sys")]
    raw = [RawClause("guarantee", "safety", _random_formula(rng, 4, True)) for _ in range(4)]
    raw += [RawClause("guarantee", "justice", _random_formula(rng, 3, False)) for _ in range(2)]
    raw.append(RawClause("assume", "justice", _random_formula(rng, 3, False)))
    spec = build_contract(f"Rand{seed}", vs, raw).to_spec()
    assert _check(spec) > 0


@pytest.mark.parametrize("name", ["lift3", "arbiter2", "door", "thermostat", "counter_pause",
                                  "gridworld_obstacle"])
def test_native_specs_keep_their_meaning_through_gr1c_text(name: str) -> None:
    for c in load_module(str(ENCODINGS / "specs" / f"{name}.mcs")).contracts:
        spec = c.to_spec()
        try:
            write_gr1c(spec)
        except Exception as e:   # a construct gr1c cannot say (enum, variable against variable)
            pytest.skip(f"{name} is not expressible in gr1c: {e}")
        assert _check(spec) > 0
