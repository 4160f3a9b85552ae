"""Parser of the native mcsynth spec language (``.mcs`` files).

Owns the text -> :class:`~mcsynth.logic.spec.Module` direction: contracts
with input/output declarations, assume/guarantee blocks of GR(1) clauses,
and ``check`` statements.

Two paths over one grammar.  Text is first read by
:func:`~mcsynth.logic.descent.descent`, a
line-by-line regex lexer and a precedence-climbing (recursive-descent)
parser that builds the nodes directly; it accepts only what the grammar
accepts and declines at the first doubt (any syntax, name, type or depth
error), handing the text to the LALR path, which reports the error.
A generated 25-cell / 5-robot system file (0.6 MB) parses about three times
faster than through the LALR tables; tests check that both paths build equal
modules with equal locations and that errors are the LALR path's.

The two paths and their parts have their own modules: the words and the
lexer (:mod:`mcsynth.logic.tokens`), the reduction callbacks that build the
nodes (:mod:`mcsynth.logic.builder`), the LALR driver over lark's tables
(:mod:`mcsynth.logic.lalr`), the recursive descent
(:mod:`mcsynth.logic.descent`) and the error messages
(:mod:`mcsynth.logic.syntax_errors`).  This module chooses the path and
checks what spans contracts (duplicate names, undeclared references).

Locations: every Name, Const and Op node, variable, clause, contract and
check carries a :class:`Loc` with its source line; an operator node sits at
its operator token, a clause at its first token (label, kind or formula).

Each contract goes through :func:`mcsynth.logic.typecheck.build_contract`,
so name resolution, typing and GR(1) classification errors come from one
place.  Every lark error is translated into a :class:`SpecError` carrying
the exact :class:`Loc` and a message in plain words (what was found, what
was expected); nothing else escapes.
"""

from __future__ import annotations

import gc
from pathlib import Path
from typing import Any, Iterable, Sequence

from lark.exceptions import UnexpectedInput

from mcsynth.errors import Loc, SpecError, read_source
from mcsynth.logic.ast import MAX_DEPTH, Formula, nesting_depth
from mcsynth.logic.descent import Decline, descent
from mcsynth.logic.lalr import lalr_parser, run_lalr
from mcsynth.logic.spec import CheckDecl, Contract, ContractExpr, ContractRef, Module
from mcsynth.logic.syntax_errors import syntax_error

__all__ = ["parse_text", "parse_file", "parse_formula"]


def _run(parser: Any, text: str, filename: str, start: str) -> tuple[Any, list[str]]:
    lines = [ln.rstrip("\r") for ln in text.split("\n")]
    if parser is None:
        # parsing allocates only acyclic nodes; the collector's passes, set off
        # by allocation counts, would each walk the whole growing heap
        collecting = gc.isenabled()
        gc.disable()
        try:
            return descent(text, filename, lines, start), lines
        except (Decline, RecursionError):
            parser = lalr_parser()
        finally:
            if collecting:
                gc.enable()
    try:
        return run_lalr(parser, text, filename, lines, start), lines
    except UnexpectedInput as e:
        raise syntax_error(e, text, filename, lines, start) from None
    except RecursionError:
        raise SpecError("formula nested too deeply", Loc(filename, 1, 1, lines[0])) from None


def parse_text(text: str, filename: str = "<string>") -> Module:
    """Parse native spec text into a checked :class:`Module`.

    Raises :class:`SpecError` (with file, line, column and source line) for
    any syntax, name, type or GR(1) shape error.
    """
    return _module(None, text, filename)


def _module(parser: Any, text: str, filename: str) -> Module:
    items, _lines = _run(parser, text, filename, "start")
    contracts: list[Contract] = []
    checks: list[CheckDecl] = []
    for it in items:
        (contracts if isinstance(it, Contract) else checks).append(it)
    _check_contract_names(contracts, checks)
    return Module(tuple(contracts), tuple(checks), filename)


def parse_formula(text: str, filename: str = "<string>") -> Formula:
    """Parse one formula, without name resolution or type checking.

    Names stay :class:`Name` nodes (enum literals included) and temporal
    operators stay as written; use :func:`mcsynth.logic.typecheck.check_formula`
    to resolve and type-check the result against declared variables.
    """
    f, lines = _run(None, text, filename, "formula_only")
    depth = nesting_depth(f)
    if depth > MAX_DEPTH:
        raise SpecError(f"formula nested too deeply ({depth} levels; at most {MAX_DEPTH})",
                        Loc(filename, 1, 1, lines[0]))
    return f  # type: ignore[no-any-return]


def parse_file(path: str | Path) -> Module:
    """Parse a ``.mcs`` file; errors name the file as given."""
    p = Path(path)
    text = read_source(path, "spec file")
    return parse_text(text, str(path))


def _check_contract_names(contracts: Sequence[Contract], checks: Sequence[CheckDecl]) -> None:
    seen: dict[str, Contract] = {}
    for c in contracts:
        if c.name in seen:
            first = seen[c.name].loc
            raise SpecError(f'duplicate contract "{c.name}" (first declared at {first})', c.loc)
        seen[c.name] = c
    declared = ", ".join(seen) or "(none)"
    for chk in checks:
        for ref in _refs(chk.args):
            if ref.name not in seen:
                raise SpecError(f'undeclared contract "{ref.name}", the declared contracts are: '
                                f"{declared}", ref.loc)


def _refs(exprs: Iterable[ContractExpr]) -> Iterable[ContractRef]:
    stack = list(exprs)
    while stack:
        e = stack.pop()
        if isinstance(e, ContractRef):
            yield e
        else:
            stack.extend(e.args)
