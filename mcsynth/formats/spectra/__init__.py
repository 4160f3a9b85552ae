"""Spectra ``.spectra`` files (the SYNTECH group's specification language): reader.

The grammar followed is Spectra's (``module``/``spec`` NAME, declarations,
``asm``/``gar`` constraints), with its operator precedence, lowest first:
``forall``/``exists``, ``in``, ``->`` (right-associative), ``<->``,
``|``/``or``/``xor``, ``&``/``and``, one comparison, ``mod``, ``+ -``,
``* /``, the binary past operators ``S``/``SINCE``, the unary past
operators ``Y``/``PREV``, ``H``, ``O``, and primaries (``!`` and unary
``-`` bind to a primary, ``next(e)``, ``ite(c, a, b)``, calls).  Comments
are ``//``, ``--`` and ``/* */``.

What is read, and how it becomes one :class:`~mcsynth.logic.spec.Contract`
(the semantics is Spectra's compilation to a GR(1) game):

* ``env`` / ``sys`` / ``aux`` variables (``input``, ``output`` ... too) of
  type ``boolean``, ``Int(a..b)``, ``{A, B, ...}`` or a ``type`` name;
  ``aux`` variables belong to the system, as in Spectra;
* ``define`` (macros, may use ``next``), ``predicate`` (typed macros),
  ``type`` declarations, in any order;
* ``asm``/``gar`` (``assumption``/``guarantee``) with an optional
  ``name:`` label and ``ini``/``initially`` (or no keyword: initial),
  ``G``/``trans``/``alw``/``always`` (safety) and ``GF``/``alwEv``/
  ``alwaysEventually`` (justice);
* past operators: each distinct past subformula becomes a Boolean system
  variable ``a`` with guarantees, as Spectra's translation does:
  ``PREV p``: ``!a`` initially, ``G(a' <-> p)``; ``O p``: ``a <-> p``,
  ``G(a' <-> a | p')``; ``H p``: ``a <-> p``, ``G(a' <-> a & p')``;
  ``p S q``: ``a <-> q``, ``G(a' <-> q' | a & p')``;
* ``pattern`` declarations and instances: the pattern's variables become
  fresh system variables, its initial and safety constraints guarantees,
  its justice constraints justice of the side that instantiates it (as
  Spectra compiles them).  An instance must be a whole constraint
  (optionally under ``G``, which changes nothing for a pattern);
* ``monitor`` declarations: a system variable whose constraints are guarantees;
* ``import "…/DwyerPatterns.spectra"``: an imported file beside the spec is
  read for its patterns, predicates and types; when it is absent the
  library's response pattern ``pRespondsToS(p, s)`` (``G(p -> F s)``,
  a two-state monitor with justice "nothing pending") is built in;
* arrays (``sys boolean[N] a;``) become one variable per cell (``a_0`` ...),
  indexed by constants only; ``forall``/``exists`` over a finite type are
  expanded into the conjunction/disjunction of their instances; integer
  constants fold (``N/2``, ``(N-1)`` in ranges, sizes and indices).

``H`` is read with its meaning "at every step so far" (``a' <-> a & p'``);
Spectra's translator writes ``a | p'`` for it, the same as ``O``, so a
spec using ``H`` may get a different verdict from the Spectra tool.

Refused with ``file:line:col`` and the construct named, because a wrong
translation would be worse than none: counters, ``TRIGGERED``/``T``,
regular expressions and triggers (``trig``, ``regexp``), ``weight``,
existential guarantees (``GE``/``GEF``), parametrized constraints,
``.all``/``.any``-style aggregates, ``mod``, division of variables, array
defines and non-constant array indices, a pattern instance inside a larger
formula, next under a past operator, the future LTL operators
``F``/``U``/``X`` (not GR(1)), and Dwyer patterns other than
``pRespondsToS`` when their library file is absent.  What the GR(1) checker
refuses (an assumption on the next value of a system variable, ``<`` on
enums) is reported by it at the clause.
"""

from __future__ import annotations

from pathlib import Path

from mcsynth.errors import SpecError, read_source
from mcsynth.formats.spectra.elaborate import _Elaborator
from mcsynth.formats.spectra.syntax import _Decls, _Parser, _refuse
from mcsynth.logic.spec import Module

__all__ = ["parse_spectra", "read_spectra"]


def _parse_imports(d: _Decls, base: Path | None, depth: int = 0) -> None:
    """Read imported files that exist beside the spec (patterns, predicates, types, defines)."""
    if base is None:
        return
    for rel, loc in list(d.imports):
        p = (base / rel)
        if not p.is_file():
            if Path(rel).name == "DwyerPatterns.spectra":
                continue
            raise SpecError(f"cannot read imported file {rel}", loc)
        if depth > 8:
            raise SpecError("imports nested too deeply", loc)
        sub = _Parser(read_source(p), str(p)).parse()
        _parse_imports(sub, p.parent, depth + 1)
        if sub.vars or sub.clauses or sub.monitors:
            raise _refuse("imported files with variables or constraints", loc)
        for table in ("types", "defines", "predicates", "patterns"):
            mine = getattr(d, table)
            for k, v in getattr(sub, table).items():
                mine.setdefault(k, v)
    d.imports = [(rel, loc) for rel, loc in d.imports
                 if Path(rel).name == "DwyerPatterns.spectra" and not (base / rel).is_file()]


def parse_spectra(text: str, filename: str = "<string>", base: Path | None = None) -> Module:
    """Parse Spectra text into a module with one contract (see module docstring)."""
    d = _Parser(text, filename).parse()
    _parse_imports(d, base)
    return _Elaborator(d, filename, text.split("\n")).run()


def read_spectra(path: str | Path) -> Module:
    """Read a ``.spectra`` file."""
    p = Path(path)
    return parse_spectra(read_source(p), str(path), p.parent)
