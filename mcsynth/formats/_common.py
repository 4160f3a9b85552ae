"""Helpers shared by the format readers and writers of :mod:`mcsynth.formats`.

* a small regex tokenizer that keeps 1-based line/column positions, so every
  error and every clause gets a :class:`~mcsynth.errors.Loc` with its source line;
* ``#@mcsynth`` pragmas: structured comments that peers ignore and mcsynth
  reads back, recording what a peer format cannot say (enum values, integer
  offsets, the contract name) so that a round trip gives an equal spec;
* truth-table expansion of an atom that a target format cannot write
  (``x' = x + 1`` for gr1c, enum and arithmetic for bit-level formats) into
  an equivalent propositional formula over elementary ``v = k`` / ``v <= k``
  atoms, by Shannon decomposition of its table (evaluated with numpy);
* atomic file writing (temp file + rename).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, NamedTuple, Sequence

import numpy as np

from mcsynth.atomic import write_bytes
from mcsynth.errors import Loc, SpecError
from mcsynth.logic.ast import FALSE, TRUE, Const, Formula, Name, Op, conj, disj, neg, walk
from mcsynth.logic.domains import Domain, Variable
from mcsynth.logic.evaluate import compile_formula, key
from mcsynth.text import IDENT_RE, one_line

__all__ = [
    "Token", "tokenize", "TokenStream", "Pragmas", "parse_pragma", "pragma_lines",
    "expand_atom", "value_set", "atomic_write", "free_names", "MAX_TABLE",
]

# largest truth table an atom may expand into (cells)
MAX_TABLE = 1 << 20


class Token(NamedTuple):
    kind: str
    text: str
    loc: Loc


@functools.lru_cache(maxsize=32)
def _compile(spec: tuple[tuple[str, str], ...], flags: int) -> "re.Pattern[str]":
    return re.compile("|".join(f"(?P<{k}>{p})" for k, p in spec), flags)


def tokenize(text: str, filename: str, spec: Sequence[tuple[str, str]],
             skip: Iterable[str] = ("ws", "comment"),
             line_offset: int = 0, col_offset: int = 0, flags: int = 0) -> list[Token]:
    """Split ``text`` with the ``(kind, regex)`` pairs of ``spec`` (first match wins).

    A character no pattern matches is a :class:`SpecError` at its position.
    """
    lines = text.split("\n")
    rx = _compile(tuple(spec), flags)
    skip_set = set(skip)
    out: list[Token] = []
    pos, line, line_start = 0, 1, 0
    n = len(text)
    match = rx.match
    while pos < n:
        m = match(text, pos)
        if m is None or m.end() == pos:
            col = pos - line_start + 1 + (col_offset if line == 1 else 0)
            raise SpecError(f"unexpected character {text[pos]!r}",
                            Loc(filename, line + line_offset, col, lines[line - 1]))
        kind = m.lastgroup or ""
        tok = m.group()
        if kind not in skip_set:
            col = pos - line_start + 1 + (col_offset if line == 1 else 0)
            out.append(Token(kind, tok, Loc(filename, line + line_offset, col, lines[line - 1])))
        if "\n" in tok:
            line += tok.count("\n")
            line_start = pos + tok.rindex("\n") + 1
        pos = m.end()
    return out


class TokenStream:
    """A cursor over tokens with ``peek``/``take``/``expect`` and EOF handling."""

    def __init__(self, tokens: list[Token], eof_loc: Loc) -> None:
        self.toks = tokens
        self.i = 0
        self.eof = Token("eof", "", eof_loc)

    def peek(self, k: int = 0) -> Token:
        j = self.i + k
        return self.toks[j] if j < len(self.toks) else self.eof

    def take(self) -> Token:
        t = self.peek()
        if self.i < len(self.toks):
            self.i += 1
        return t

    def at(self, *texts: str) -> bool:
        t = self.peek()
        return t.kind != "eof" and t.text in texts

    def expect(self, text: str, what: str | None = None) -> Token:
        t = self.peek()
        if t.kind == "eof" or t.text != text:
            found = "end of input" if t.kind == "eof" else f'"{t.text}"'
            raise SpecError(f'expected {what or repr(text)}, found {found}', t.loc)
        return self.take()

    def done(self) -> bool:
        return self.i >= len(self.toks)


# ---------------------------------------------------------------- pragmas

@dataclass
class Pragmas:
    """What ``#@mcsynth`` comments recorded: contract name, enum values, int ranges."""

    contract: str | None = None
    enums: dict[str, tuple[str, ...]] | None = None
    ints: dict[str, tuple[int, int]] | None = None

    def domain_for(self, name: str) -> Domain | None:
        if self.enums and name in self.enums:
            return Domain.enum(self.enums[name])
        if self.ints and name in self.ints:
            return Domain.int_range(*self.ints[name])
        return None


_PRAGMA = re.compile(r"#@mcsynth\s+(.*)$")


def parse_pragma(comment: str, prag: Pragmas, loc: Loc) -> None:
    """Apply one comment to ``prag`` if it is an ``#@mcsynth`` pragma."""
    m = _PRAGMA.match(comment.strip())
    if not m:
        return
    words = m.group(1).split()
    try:
        if words[0] == "contract" and len(words) == 2:
            prag.contract = words[1]
            return
        if words[0] == "var" and len(words) >= 3:
            name, kind = words[1], words[2]
            if kind == "enum" and len(words) >= 4:
                prag.enums = prag.enums or {}
                prag.enums[name] = tuple(words[3:])
                return
            if kind == "int" and len(words) == 5:
                lo, hi = int(words[3]), int(words[4])
                if lo > hi:
                    raise ValueError
                prag.ints = prag.ints or {}
                prag.ints[name] = (lo, hi)
                return
    except (ValueError, IndexError):
        pass
    raise SpecError("malformed #@mcsynth pragma (expected `contract NAME`, "
                    "`var NAME enum V...` or `var NAME int LO HI`)", loc)


def pragma_lines(contract_name: str | None, variables: Sequence[Variable],
                 needs_offset: Callable[[Variable], bool]) -> list[str]:
    """The pragma comments that let mcsynth read back what the peer format loses."""
    out = []
    # a pragma is read back as words: a name that is not one would be syntax
    if contract_name:
        if not IDENT_RE.match(contract_name):
            raise SpecError(f"contract name {one_line(repr(contract_name), 80)} is not an "
                            "identifier (letters, digits, _)", None)
        out.append(f"#@mcsynth contract {contract_name}")
    for v in variables:
        if v.domain.is_enum:
            for val in v.domain.values:
                if not IDENT_RE.match(val):
                    raise SpecError(f"enum value {one_line(repr(val), 80)} of {v.name} is not "
                                    "an identifier (letters, digits, _)", v.loc)
            out.append(f"#@mcsynth var {v.name} enum {' '.join(v.domain.values)}")
        elif v.domain.is_int and needs_offset(v):
            out.append(f"#@mcsynth var {v.name} int {v.domain.lo} {v.domain.hi}")
    return out


# ---------------------------------------------------------------- expansion

def free_names(f: Formula) -> list[tuple[str, bool]]:
    """``(name, primed)`` pairs of ``f`` in first-occurrence order (enum literals excluded)."""
    seen: dict[tuple[str, bool], None] = {}
    for n in walk(f):
        if isinstance(n, Name):
            seen.setdefault((n.name, n.primed), None)
    return list(seen)


def value_set(var: Variable, primed: bool, codes: Sequence[int]) -> Formula:
    """``var`` (or ``var'``) takes one of the encoded values ``codes``.

    Booleans become literals; integers become runs (``v = k``, ``v <= b``,
    ``v >= a``, ``v >= a & v <= b``); enums become ``v = value`` disjunctions.
    """
    d = var.domain
    cs = sorted(set(int(c) for c in codes))
    name = Name(var.name, primed)
    if len(cs) == d.size:
        return TRUE
    if not cs:
        return FALSE
    if d.is_bool:
        return name if cs == [1] else Op("!", (name,))
    if d.is_enum:
        return disj([Op("=", (name, Const(d.values[c]))) for c in cs])
    runs: list[tuple[int, int]] = []
    for c in cs:
        if runs and runs[-1][1] == c - 1:
            runs[-1] = (runs[-1][0], c)
        else:
            runs.append((c, c))
    parts: list[Formula] = []
    for a, b in runs:
        if a == b:
            parts.append(Op("=", (name, Const(a))))
        elif a == d.lo:
            parts.append(Op("<=", (name, Const(b))))
        elif b == d.hi:
            parts.append(Op(">=", (name, Const(a))))
        else:
            parts.append(Op("&", (Op(">=", (name, Const(a))), Op("<=", (name, Const(b))))))
    return disj(parts)


def expand_atom(f: Formula, vars_: dict[str, Variable], what: str = "this format",
                loc: Loc | None = None) -> Formula:
    """An equivalent formula over elementary atoms of the variables ``f`` reads.

    The truth table of ``f`` over the domains of its variables is evaluated
    at once (numpy), then decomposed variable by variable (Shannon), merging
    values with the same cofactor, so ``x' = x + 1`` becomes
    ``(x = 0 & x' = 1) | (x = 1 & x' = 2) | ...``.
    """
    fast = _offset_pair(f, vars_)
    if fast is not None:
        return fast
    fn = free_names(f)
    doms = [vars_[n].domain for n, _ in fn]
    cells = 1
    for d in doms:
        cells *= d.size
    if cells > MAX_TABLE:
        raise SpecError(f"cannot write {_show(f)} in {what}: expanding it over the "
                        f"domains of its variables needs {cells} cases", loc or f.loc)
    if not fn:
        val = bool(compile_formula(f, vars_)({}))
        return TRUE if val else FALSE
    grids = np.indices(tuple(d.size for d in doms), dtype=np.int64)
    assignment = {key(n, p): grids[i] + doms[i].lo for i, (n, p) in enumerate(fn)}
    table = np.broadcast_to(np.asarray(compile_formula(f, vars_)(assignment), dtype=bool),
                            grids.shape[1:])
    return _decompose(table, fn, [vars_[n] for n, _ in fn], 0)


def _side(g: Formula) -> tuple[Name, int] | None:
    """``x`` or ``x + k`` (k a constant): the name and k, else None."""
    if isinstance(g, Name):
        return g, 0
    if (isinstance(g, Op) and g.op == "+" and len(g.args) == 2 and isinstance(g.args[0], Name)
            and isinstance(g.args[1], Const) and isinstance(g.args[1].value, int)
            and not isinstance(g.args[1].value, bool)):
        return g.args[0], g.args[1].value
    return None


def _offset_pair(f: Formula, vars_: dict[str, Variable]) -> Formula | None:
    """``x + i = y + j`` or ``x + i != y + j`` over two integer variables, value by value.

    The cell relations of the robot contracts (``position_q' = position_r' +
    k``, ``position_r != position_q``) are of this form; listing the values of
    ``y`` directly gives the same atoms as the truth-table decomposition of
    :func:`expand_atom` at a fraction of its cost.  Anything else: None.
    """
    if not (isinstance(f, Op) and f.op in ("=", "!=") and len(f.args) == 2):
        return None
    a, b = _side(f.args[0]), _side(f.args[1])
    if a is None or b is None or a[0] == b[0]:
        return None
    (x, i), (y, j) = a, b
    vx, vy = vars_.get(x.name), vars_.get(y.name)
    if vx is None or vy is None or not (vx.domain.is_int and vy.domain.is_int):
        return None
    xs = range(vx.domain.lo, vx.domain.hi + 1)
    ys = range(vy.domain.lo, vy.domain.hi + 1)
    # x + i = y + j  <=>  x = y + j - i
    d = j - i
    if f.op == "=":
        return disj([conj([Op("=", (x, Const(v + d))), Op("=", (y, Const(v)))])
                     for v in ys if v + d in xs])
    return disj([conj([Op("=", (y, Const(v))), neg(Op("=", (x, Const(v + d))))])
                 if v + d in xs else Op("=", (y, Const(v))) for v in ys])


def _decompose(table: np.ndarray, fn: list[tuple[str, bool]], vs: list[Variable],
               i: int) -> Formula:
    if table.all():
        return TRUE
    if not table.any():
        return FALSE
    groups: dict[bytes, list[int]] = {}
    subs: dict[bytes, np.ndarray] = {}
    for j in range(table.shape[0]):
        sub = table[j]
        k = np.ascontiguousarray(sub).tobytes()
        groups.setdefault(k, []).append(j)
        subs[k] = sub
    parts: list[Formula] = []
    v, primed = vs[i], fn[i][1]
    for k, js in groups.items():
        sub = subs[k]
        if not sub.any():
            continue
        inner = _decompose(sub, fn, vs, i + 1) if sub.ndim else TRUE
        member = value_set(v, primed, [j + v.domain.lo for j in js])
        parts.append(conj([member, inner]))
    return disj(parts)


def _show(f: Formula) -> str:
    if isinstance(f, Const):
        return str(f.value)
    if isinstance(f, Name):
        return f.name + ("'" if f.primed else "")
    if len(f.args) == 1:
        return f"{f.op}({_show(f.args[0])})"
    return "(" + f" {f.op} ".join(_show(a) for a in f.args) + ")"


# ---------------------------------------------------------------- files

def atomic_write(path: str | Path, text: str | bytes) -> None:
    """Write ``text`` to ``path`` through a temp file in the same folder and a rename
    (:func:`mcsynth.atomic.write_bytes`: a new file follows the umask).

    A failure is a :class:`SpecError` naming ``path`` (never the temp file),
    and leaves neither the temp file nor a partial ``path`` behind.
    """
    p = Path(path)
    if p.is_dir():
        raise SpecError(f"cannot write {path}: it is a directory")
    try:
        write_bytes(p, text.encode("utf-8") if isinstance(text, str) else text, parents=False)
    except OSError as e:
        raise SpecError(f"cannot write {path}: {e.strerror or e}") from None
