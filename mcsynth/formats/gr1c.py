"""gr1c ``.spc`` files: the format, and the choice between its two readers.

The language is gr1c's (tulip-control/gr1c, ``doc/spc_format.md`` and its
Bison grammar): sections ``ENV:`` / ``SYS:`` (declarations, ``name`` Boolean
or ``name [0,n]``), ``ENVINIT:`` / ``SYSINIT:`` (one propositional formula),
``ENVTRANS:`` / ``SYSTRANS:`` (a conjunction of ``[]`` formulas, primes
allowed), ``ENVGOAL:`` / ``SYSGOAL:`` (a conjunction of ``[]<>`` formulas),
each ended by ``;``; ``#`` comments.  Atoms are ``True``, ``False``, a
variable, or ``VAR op NUMBER``.  As in gr1c, ``&`` and ``|`` have the *same*
precedence and associate to the left (``a | b & c`` is ``(a | b) & c``);
``->`` binds tighter than ``<->``, both left-associative.

Reading checks what gr1c checks (duplicate names, names, at least one
variable, lower bound 0, duplicate INIT sections, ``[]`` around transition
conjuncts) and reports it at file:line:col; ``<>`` goals are gr1c's
reachability games (``gr1c rg``), refused as not GR(1).  Each ``[]`` /
``[]<>`` conjunct and each top-level conjunct of an INIT becomes its own
clause (a parenthesized group stays one clause).

Writing is exact where gr1c can say it.  What it cannot is recorded in
``#@mcsynth`` comments (which gr1c ignores) or rewritten equivalently:

* an integer ``lo..hi`` with ``lo != 0`` is declared ``[0,hi-lo]`` and its
  literals shifted; an enum of n values is declared ``[0,n-1]`` (literal =
  index); a ``#@mcsynth var`` pragma records the true domain, so reading the
  file back gives the original spec (negative ranges work the same way);
* an atom gr1c has no syntax for (``x' = x + 1``, ``x < y``, ``a ^ b``,
  comparisons of two Booleans) is written as an equivalent formula over
  ``VAR op NUMBER`` atoms (truth-table expansion), so such specs round-trip
  to an *equivalent*, not an identical, spec.

Reading has two paths over one grammar, in the manner of the native parser
(:mod:`mcsynth.logic.parser`): a fast reader (one regex scan of the whole
text, parallel token lists, a recursive descent that builds, decodes and
type-checks the nodes directly) takes text that parses and that
``build_contract`` would accept unchanged, and declines at its first doubt
to the careful reader
(:class:`~mcsynth.formats.gr1c_reader.Reader`), which reports every error; so
errors and their carets are the careful reader's by construction, and tests
check that both paths build equal modules with equal locations.

Each part has its own module: the names, sections and atom decoding that
the readers and the writer share (:mod:`~mcsynth.formats.gr1c_syntax`), the
careful reader (:mod:`~mcsynth.formats.gr1c_reader`), the fast reader
(:mod:`~mcsynth.formats.gr1c_fast_reader`) and the writer
(:mod:`~mcsynth.formats.gr1c_writer`).  This module reads a file: it tries
the fast reader and falls back on the careful one.
"""

from __future__ import annotations

import gc
from pathlib import Path

from mcsynth.errors import Loc, SpecError, read_source
from mcsynth.logic.ast import MAX_DEPTH
from mcsynth.logic.spec import Module

from mcsynth.formats.gr1c_fast_reader import Decline, fast_parse
from mcsynth.formats.gr1c_reader import Reader

__all__ = ["parse_gr1c", "read_gr1c"]


def read_gr1c(path: str | Path) -> Module:
    """Read a gr1c ``.spc`` file into a one-contract :class:`Module`."""
    p = Path(path)
    text = read_source(p, "gr1c file")
    return parse_gr1c(text, str(p))


def parse_gr1c(text: str, filename: str = "<string>") -> Module:
    """Parse gr1c ``.spc`` text (see module docstring).

    The fast path (:func:`fast_parse`) reads text that parses; at its first
    doubt the careful :class:`Reader` reads the text again and reports the
    error.  Neither leaves reference cycles, so the collector is paused (as
    gc_paused does, without the generator: a bench cell times this call).
    """
    was = gc.isenabled()
    gc.disable()
    try:
        try:
            return fast_parse(text, filename)
        except Decline:
            pass
        except Exception:  # pragma: no cover - a fast-path bug: the careful path decides
            pass
        try:
            return Reader(text, filename).parse()
        except RecursionError:
            raise SpecError(f"formula nested too deeply (at most {MAX_DEPTH} levels)",
                            Loc(filename, 1, 1, text[:text.find("\n")])) from None
    finally:
        if was:
            gc.enable()
