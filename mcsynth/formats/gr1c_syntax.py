"""What gr1c's ``.spc`` readers and writer share: names, sections, atoms.

The section headers, the identifier rule (what the writer may emit as a
variable name), the contract name a file gets from its own name, and the
reading of gr1c's ``VAR op NUMBER`` atoms in a variable's true domain (the
``#@mcsynth var`` pragmas, Booleans as 0/1).  Both readers
(:mod:`mcsynth.formats.gr1c_reader`, :mod:`mcsynth.formats.gr1c_fast_reader`)
decode atoms through :func:`decode`, so they build the same nodes.
"""

from __future__ import annotations

import re
from pathlib import Path

from mcsynth.errors import Loc
from mcsynth.logic.ast import CMP_OPS, Const, Formula, Name, Op
from mcsynth.logic.domains import Variable

from mcsynth.formats._common import value_set

__all__ = ["GR1C_NAME", "SECTIONS", "contract_name", "decode"]


GR1C_NAME = re.compile(r"[a-zA-Z][a-zA-Z0-9_.]*\Z")

SECTIONS = ("ENVINIT", "ENVTRANS", "ENVGOAL", "SYSINIT", "SYSTRANS", "SYSGOAL", "ENV", "SYS")


# compiled with the module: compiled on first use it cost a read ~0.2 ms
_NOT_NAME = re.compile(r"[^A-Za-z0-9_]")


def contract_name(filename: str) -> str:
    """The contract name of a file read without a pragma: its stem, made an identifier."""
    if not filename or filename.startswith("<"):
        stem = "spec"
    else:
        # Path(filename).stem without building a Path (a bench cell times the
        # read); a name Path would normalize ("a/", "a/.", "") goes through it
        base = filename[filename.rfind("/") + 1:]
        if base and base != "." and base != "..":
            i = base.rfind(".")
            stem = base[:i] if 0 < i < len(base) - 1 else base
        else:
            stem = Path(filename).stem
    name = _NOT_NAME.sub("_", stem) or "spec"
    return name if not name[0].isdigit() else "c_" + name


def decode(f: Formula, vars_: dict[str, Variable]) -> Formula:
    """gr1c's ``VAR op NUMBER`` read in the variable's true domain (pragmas, Booleans)."""
    if isinstance(f, (Const, Name)):
        return f
    if f.op in CMP_OPS and isinstance(f.args[0], Name) and isinstance(f.args[1], Const):
        name, num = f.args[0], f.args[1]
        v = vars_.get(name.name)
        if v is None:
            return f
        k = int(num.value)
        d = v.domain
        if d.is_int and (f.op not in ("=", "!=") or k <= d.hi - d.lo):
            return Op(f.op, (name, Const(k + d.lo, num.loc)), f.loc)
        if d.is_enum and f.op in ("=", "!=") and k < d.size:
            return Op(f.op, (name, Const(d.values[k], num.loc)), f.loc)
        # gr1c reads Booleans as 0/1 and allows any comparison with them; a literal
        # outside the domain (gr1c accepts `x = 3` for x in [0,2]) makes a constant
        codes = [c for c in range(d.size) if _cmp(f.op, c, k)]
        out = value_set(v, name.primed, [c + d.lo for c in codes])
        return _with_loc(out, f.loc)
    return Op(f.op, tuple(decode(a, vars_) for a in f.args), f.loc)


def _with_loc(f: Formula, loc: Loc | None) -> Formula:
    if isinstance(f, Const):
        return Const(f.value, loc)
    if isinstance(f, Name):
        return Name(f.name, f.primed, loc)
    return Op(f.op, f.args, loc)


def _cmp(op: str, a: int, b: int) -> bool:
    return {"=": a == b, "!=": a != b, "<": a < b, "<=": a <= b,
            ">": a > b, ">=": a >= b}[op]
