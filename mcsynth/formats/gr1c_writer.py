"""The writer of gr1c ``.spc`` files.

Writing is exact where gr1c can say it; what it cannot is recorded in
``#@mcsynth`` pragmas or rewritten equivalently (see
:mod:`mcsynth.formats.gr1c`).  The writer formats a node shared by many
clauses once (by identity; an atom also by value) and pauses the garbage
collector while it builds the text, as the native printer does
(:mod:`mcsynth.logic.printer`).
"""

from __future__ import annotations

from typing import Callable

from mcsynth.errors import SpecError
from mcsynth.logic.ast import CMP_OPS, Const, Formula, Name, Op
from mcsynth.logic.domains import Variable
from mcsynth.logic.printer import gc_paused
from mcsynth.logic.spec import Clause, Contract, GR1Spec
from mcsynth.text import comment_line

from mcsynth.formats._common import expand_atom, pragma_lines
from mcsynth.formats.gr1c_syntax import GR1C_NAME

__all__ = ["write_gr1c", "Writer"]


_FLIP = {"=": "=", "!=": "!=", "<": ">", "<=": ">=", ">": "<", ">=": "<="}


class Writer:
    """Formula text, each shared node once.

    The text of a node is kept by node identity (generated contracts share
    atoms and per-cell pieces among many clauses), the bare text and the
    parenthesized one apart; a formula made here (the expansion of an atom
    gr1c has no syntax for) is kept alive with the writer, so no ``id`` is
    reused while it runs.  ``emit`` and ``sub`` are closures over local
    tables: they run once per node of every clause.
    """

    def __init__(self, variables: tuple[Variable, ...]) -> None:
        self.vars = {v.name: v for v in variables}
        self.made: list[Formula] = []
        self.emit, self.sub = self._emitters()

    def _emitters(self) -> tuple[Callable[[Formula], str], Callable[[Formula], str]]:
        vars_ = self.vars
        made = self.made
        memo: dict[int, str] = {}       # id -> text
        smemo: dict[int, str] = {}      # id -> text as an operand (binary operators in parentheses)
        bare = memo.get
        operand = smemo.get
        # per variable: how a comparison with a constant is written
        kinds = {v.name: ("b" if v.domain.is_bool else "e" if v.domain.is_enum else "i",
                          v.domain.lo, {x: i for i, x in enumerate(v.domain.values)}
                          if v.domain.is_enum else None, v.domain)
                 for v in vars_.values()}
        cmp_ops = CMP_OPS
        flip = _FLIP

        # an atom's text by its value as well: generated contracts repeat an
        # atom (robot r at cell k) in distinct nodes, which the identity
        # tables do not share; the value's type keeps True apart from 1
        atoms: dict[tuple[str, bool, str, object, type], str] = {}
        atom_text = atoms.get

        def compare(f: Op) -> str:
            a, b = f.args
            key = None
            if a.__class__ is Name and b.__class__ is Const:
                v = b.value  # type: ignore[union-attr]
                key = (a.name, a.primed, f.op, v, v.__class__)  # type: ignore[union-attr]
                got = atom_text(key)
                if got is not None:
                    return got
            direct = comparison(f)
            if direct is None:
                expanded = expand_atom(f, vars_, 'gr1c', f.loc)
                made.append(expanded)
                i = id(expanded)
                direct = "(" + (bare(i) or emit(expanded, i)) + ")"
            if key is not None:
                atoms[key] = direct
            return direct

        # emit and sub run on a miss (callers try the tables first, and pass
        # the id they looked up: id() is an audited builtin), one call per
        # node: the operator cases are inline, the loops are plain loops; sub
        # writes atoms, names and negated names itself (most operands)
        def emit(f: Formula, k: int) -> str:
            cls = f.__class__
            if cls is Op:
                op = f.op  # type: ignore[union-attr]
                args = f.args  # type: ignore[union-attr]
                if op == "&" or op == "|":
                    parts = []
                    for a in args:
                        i = id(a)
                        t = operand(i)
                        parts.append(t if t is not None else sub(a, i))
                    got = (" & " if op == "&" else " | ").join(parts)
                elif op in cmp_ops:
                    got = compare(f)  # type: ignore[arg-type]
                elif op == "->" or op == "<->":
                    x, y = args
                    i = id(x)
                    tx = operand(i)
                    if tx is None:
                        tx = side(x, i)
                    i = id(y)
                    ty = operand(i)
                    if ty is None:
                        ty = side(y, i)
                    # one f-string: one new string, not one per "+"
                    got = f"{tx} {op} {ty}"
                elif op == "!":
                    a = args[0]
                    i = id(a)
                    inner = bare(i) or emit(a, i)
                    got = "!" + inner if a.__class__ is not Op else f"!({inner})"
                elif op == "^":
                    x, y = args
                    tx = operand(id(x)) or sub(x, id(x))
                    got = f"!({tx} <-> {operand(id(y)) or sub(y, id(y))})"
                elif op == "ite":
                    cs, ts, es = (operand(id(x)) or sub(x, id(x)) for x in args)
                    got = f"({cs} -> {ts}) & (!{cs} -> {es})"
                else:
                    raise SpecError(f'gr1c has no operator "{op}" in a clause body', f.loc)
            elif cls is Name:
                got = f.name + "'" if f.primed else f.name  # type: ignore[union-attr]
            else:
                value = f.value  # type: ignore[union-attr]
                if not isinstance(value, bool):
                    raise SpecError(f"cannot write the value {value!r} as a gr1c formula",
                                    f.loc)
                got = "True" if value else "False"
            memo[k] = got
            return got

        def side(f: Formula, k: int) -> str:
            # a side of "->" or "<->": usually a chain, written here without sub
            # and emit (nor their tables: such a chain is rarely shared)
            op = f.op if f.__class__ is Op else ""  # type: ignore[union-attr]
            if op != "&" and op != "|":
                return sub(f, k)
            parts = []
            for a in f.args:  # type: ignore[union-attr]
                i = id(a)
                t = operand(i)
                parts.append(t if t is not None else sub(a, i))
            return f"({(' & ' if op == '&' else ' | ').join(parts)})"

        def sub(f: Formula, k: int) -> str:
            cls = f.__class__
            if cls is Op:
                op = f.op  # type: ignore[union-attr]
                if op in cmp_ops:
                    got = bare(k) or compare(f)  # type: ignore[arg-type]
                elif op == "!":
                    a = f.args[0]  # type: ignore[union-attr]
                    if a.__class__ is Name:
                        n = a.name  # type: ignore[union-attr]
                        got = f"!{n}'" if a.primed else "!" + n  # type: ignore[union-attr]
                    else:
                        got = bare(k) or emit(f, k)
                else:
                    got = f"({bare(k) or emit(f, k)})"
            elif cls is Name:
                got = f.name + "'" if f.primed else f.name  # type: ignore[union-attr]
            else:
                got = bare(k) or emit(f, k)
            smemo[k] = got
            return got

        def comparison(f: Op) -> str | None:
            a, b = f.args
            op = f.op
            if a.__class__ is Const and b.__class__ is Name:
                a, b, op = b, a, flip[op]
            if a.__class__ is not Name or b.__class__ is not Const:
                return None
            assert isinstance(a, Name) and isinstance(b, Const)
            info = kinds.get(a.name)
            if info is None:
                return None
            kind, lo, index, dom = info
            lhs = a.name + "'" if a.primed else a.name
            val = b.value
            if kind == "b":
                if isinstance(val, bool) and (op == "=" or op == "!="):
                    return lhs if val == (op == "=") else "!" + lhs
                return None
            if kind == "e":
                if isinstance(val, str) and (op == "=" or op == "!="):
                    assert index is not None
                    k = index.get(val)
                    if k is None:
                        k = dom.values.index(val)    # the error it always gave
                    return f"{lhs} {op} {k}"
                return None
            if isinstance(val, bool) or not isinstance(val, int):
                return None
            k = val - lo
            if k < 0:
                # below every encoded value: the comparison is constant
                return "True" if op in ("!=", ">", ">=") else "False"
            return f"{lhs} {op} {k}"

        def emit_one(f: Formula) -> str:
            i = id(f)
            return bare(i) or emit(f, i)

        def sub_one(f: Formula) -> str:
            i = id(f)
            return operand(i) or sub(f, i)

        return emit_one, sub_one


def write_gr1c(spec: Contract | GR1Spec) -> str:
    """gr1c ``.spc`` text for a contract or spec (see module docstring)."""
    c = spec.as_contract() if isinstance(spec, GR1Spec) else spec
    variables = c.inputs + c.outputs
    for v in variables:
        if not GR1C_NAME.match(v.name) or v.name in ("True", "False"):
            raise SpecError(f'variable "{v.name}" is not a valid gr1c name (a letter followed '
                            f'by letters, digits, "_" or ".")', v.loc)
    with gc_paused():
        return _write(c, variables)


def _mentions(clauses: tuple[Clause, ...], names: set[str]) -> bool:
    """Whether a formula of ``clauses`` has a name in ``names`` (each shared node once)."""
    seen: set[int] = set()
    stack: list[Formula] = [cl.formula for cl in clauses]
    while stack:
        f = stack.pop()
        cls = f.__class__
        if cls is Op:
            if id(f) not in seen:
                seen.add(id(f))
                stack.extend(f.args)  # type: ignore[union-attr]
        elif cls is Name and f.name in names:  # type: ignore[union-attr]
            return True
    return False


def _write(c: Contract, variables: tuple[Variable, ...]) -> str:
    w = Writer(variables)
    offset: Callable[[Variable], bool] = lambda v: v.domain.lo != 0
    lines = [f"# gr1c specification written by mcsynth from contract {comment_line(c.name)}"]
    lines += pragma_lines(c.name, variables, offset)

    def decl(v: Variable) -> str:
        if v.domain.is_bool:
            return v.name
        return f"{v.name} [0,{v.domain.size - 1}]"

    for sec, vs in (("ENV", c.inputs), ("SYS", c.outputs)):
        enums = [f"{v.name} = {{{', '.join(f'{i}: {x}' for i, x in enumerate(v.domain.values))}}}"
                 for v in vs if v.domain.is_enum]
        shifted = [f"{v.name} = value - {v.domain.lo}" for v in vs
                   if v.domain.is_int and v.domain.lo != 0]
        for note in enums + shifted:
            lines.append(f"# {sec} encoding: {note}")
        lines.append(f"{sec}: " + " ".join(decl(v) for v in vs) + ";")
    lines.append("")
    if _mentions(c.guarantees.init, {v.name for v in c.inputs}):
        # gr1c checks this itself; say why its verdict may differ from mcsynth's
        lines.append("# note: SYSINIT reads ENV variables; gr1c's default initial-state semantics "
                     "(ALL_ENV_EXIST_SYS_INIT) takes SYSINIT over SYS variables only, so gr1c may "
                     "refuse this file or need another -n mode")
    for prefix, a in (("ENV", c.assumptions), ("SYS", c.guarantees)):
        # sub parenthesizes exactly the non-atomic formulas: a top-level
        # conjunction stays one clause only when parenthesized
        init = [w.sub(cl.formula) for cl in a.init]
        lines.append(f"{prefix}INIT: " + "\n  & ".join(init) + ";")
        trans = [f"[]({w.emit(cl.formula)})" for cl in a.safety]
        lines.append(f"{prefix}TRANS: " + "\n  & ".join(trans) + ";")
        goals = [f"[]<>({w.emit(cl.formula)})" for cl in a.justice]
        lines.append(f"{prefix}GOAL: " + "\n  & ".join(goals) + ";")
        lines.append("")
    return "\n".join(lines)
