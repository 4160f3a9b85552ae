"""SPIN LTL export: a whole GR(1) spec as one ``ltl`` implication.

The formula is the GR(1) winning condition (Bloem et al., JCSS 2012) in
SPIN's syntax (``[]``, ``<>``, ``X``, ``!``, ``&&``, ``||``, ``->``, ``<->``)::

    ltl NAME { (env_init && [](env_safety) && []<>(j1) && ...)
               -> (sys_init && [](sys_safety) && []<>(g1) && ...) }

SPIN's LTL atoms are propositions, so every comparison becomes a ``#define``
macro over the model's variables (``#define p_pos_eq_3 (pos == 3)``), enum
values become their indices (named in a comment), and a next value becomes
``X``: ``pos' = 3`` is ``X p_pos_eq_3``.  A comparison mixing current and
next values (``pos' = pos + 1``) has no single macro; it is written as an
equivalent formula over such propositions (truth-table expansion).

This is the plain (non-strict) implication, the property a closed-loop model
of the system and its environment is checked against with SPIN.
"""

from __future__ import annotations

import re

from mcsynth.errors import SpecError
from mcsynth.logic.ast import CMP_OPS, Const, Formula, Name, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.spec import Clause, Contract, GR1Spec

from mcsynth.formats._common import expand_atom

__all__ = ["write_spin"]

_C_OPS = {"=": "==", "!=": "!=", "<": "<", "<=": "<=", ">": ">", ">=": ">=",
          "+": "+", "-": "-", "*": "*", "/": "/", "%": "%"}
_WORD = {"=": "eq", "!=": "ne", "<": "lt", "<=": "le", ">": "gt", ">=": "ge"}


def _ident(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "_", s)


class _Spin:
    def __init__(self, variables: tuple[Variable, ...]) -> None:
        self.vars = {v.name: v for v in variables}
        self.macros: dict[str, str] = {}   # C expression -> macro name
        self.order: list[tuple[str, str]] = []

    def expr(self, f: Formula) -> str:
        """A C expression over current values (no primes inside)."""
        if isinstance(f, Const):
            if isinstance(f.value, bool):
                return "1" if f.value else "0"
            if isinstance(f.value, str):
                raise AssertionError("enum literals are resolved by the caller")
            return str(f.value)
        if isinstance(f, Name):
            return f.name
        if f.op == "neg":
            return f"(-{self.expr(f.args[0])})"
        if f.op in _C_OPS and len(f.args) == 2:
            return f"({self.expr(f.args[0])} {_C_OPS[f.op]} {self.expr(f.args[1])})"
        if f.op == "ite":
            c, a, b = (self.expr(x) for x in f.args)
            return f"({c} -> {a} : {b})"
        raise SpecError(f'cannot write operator "{f.op}" in a SPIN expression', f.loc)

    def macro(self, cmp: Op) -> str:
        text = self.expr(_resolve_enums(cmp, self.vars))
        name = self.macros.get(text)
        if name is None:
            a, b = cmp.args
            if isinstance(a, Name) and isinstance(b, Const):
                val = b.value if not isinstance(b.value, bool) else int(b.value)
                base = f"p_{_ident(a.name)}_{_WORD[cmp.op]}_{_ident(str(val))}".replace("-", "m")
            else:
                base = f"p{len(self.macros)}"
            name = base
            k = 1
            while name in self.macros.values() or name in self.vars:
                k += 1
                name = f"{base}_{k}"
            self.macros[text] = name
            self.order.append((name, text))
        return name

    def ltl(self, f: Formula) -> str:
        if isinstance(f, Const):
            if isinstance(f.value, bool):
                return "true" if f.value else "false"
            raise SpecError(f"a value {f.value!r} where a formula is expected", f.loc)
        if isinstance(f, Name):
            return f"X {f.name}" if f.primed else f.name
        op = f.op
        if op == "!":
            return f"!{self.sub(f.args[0])}"
        if op in ("&", "|"):
            return f" {'&&' if op == '&' else '||'} ".join(self.sub(a) for a in f.args)
        if op in ("->", "<->"):
            return f"{self.sub(f.args[0])} {op} {self.sub(f.args[1])}"
        if op == "^":
            return f"!({self.sub(f.args[0])} <-> {self.sub(f.args[1])})"
        if op == "ite":
            c, a, b = (self.sub(x) for x in f.args)
            return f"(({c} -> {a}) && (!{c} -> {b}))"
        if op in CMP_OPS:
            ns = [x for x in _names(f)]
            if all(not p for _, p in ns):
                return self.macro(f)
            if all(p for _, p in ns):
                return "X " + self.macro(_unprime(f))  # type: ignore[arg-type]
            return self.ltl(expand_atom(f, self.vars, "SPIN", f.loc))
        raise SpecError(f'cannot write operator "{op}" in a clause body', f.loc)

    def sub(self, f: Formula) -> str:
        s = self.ltl(f)
        if isinstance(f, (Const, Name)) and not (isinstance(f, Name) and f.primed):
            return s
        if isinstance(f, Op) and f.op in CMP_OPS and not s.startswith("("):
            return s if " " not in s else f"({s})"
        return f"({s})"


def _names(f: Formula) -> list[tuple[str, bool]]:
    if isinstance(f, Name):
        return [(f.name, f.primed)]
    if isinstance(f, Op):
        return [n for a in f.args for n in _names(a)]
    return []


def _unprime(f: Formula) -> Formula:
    if isinstance(f, Name):
        return Name(f.name, False, f.loc)
    if isinstance(f, Op):
        return Op(f.op, tuple(_unprime(a) for a in f.args), f.loc)
    return f


def _resolve_enums(f: Formula, vars_: dict[str, Variable]) -> Formula:
    """Enum literals become indices (SPIN's mtype would reorder them)."""
    if isinstance(f, Op) and f.op in ("=", "!="):
        a, b = f.args
        for n, c in ((a, b), (b, a)):
            if isinstance(n, Name) and isinstance(c, Const) and isinstance(c.value, str):
                d = vars_[n.name].domain
                return Op(f.op, (n, Const(d.values.index(c.value))), f.loc)
    return f


def write_spin(spec: Contract | GR1Spec, name: str | None = None) -> str:
    """SPIN text: ``#define`` lines and one ``ltl`` formula (see module docstring)."""
    s = spec.to_spec() if isinstance(spec, Contract) else spec
    w = _Spin(s.variables)
    label = _ident(name or s.name) or "spec"

    def side(init: tuple[Clause, ...], safety: tuple[Clause, ...],
             justice: tuple[Clause, ...]) -> str:
        parts = [w.sub(c.formula) for c in init]
        parts += [f"[]{w.sub(c.formula)}" for c in safety]
        parts += [f"[]<>{w.sub(c.formula)}" for c in justice]
        return " &&\n    ".join(parts) if parts else "true"

    assume = side(s.env_init, s.env_safety, s.env_justice)
    guarantee = side(s.sys_init, s.sys_safety, s.sys_justice)
    lines = [f"/* SPIN LTL of GR(1) spec {s.name}, written by mcsynth */"]
    for v in s.variables:
        d = v.domain
        what = ("bool" if d.is_bool else f"int {d.lo}..{d.hi}" if d.is_int
                else "enum " + ", ".join(f"{i}={x}" for i, x in enumerate(d.values)))
        lines.append(f"/* {'input ' if v.owner == 'env' else 'output'} {v.name}: {what} */")
    for mname, text in w.order:
        lines.append(f"#define {mname} {text}")
    lines.append(f"ltl {label} {{\n  (\n    {assume}\n  ) -> (\n    {guarantee}\n  )\n}}")
    return "\n".join(lines) + "\n"
