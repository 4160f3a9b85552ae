"""Syntax errors of the native spec language, in plain words and at the exact place.

Every lark error of the LALR path (:mod:`mcsynth.logic.lalr`) becomes one
:class:`~mcsynth.errors.SpecError` with its :class:`~mcsynth.errors.Loc` and
a message that says what was found and what was expected.  What the parser
"expected" is recomputed here: the tokens before the error are replayed
without callbacks, stopping short of it (:func:`_configuration`), and only
the terminals it could really shift from there are named (:func:`_can_shift`),
grouped into words ("a formula", "a domain ...") rather than token names.
Where the cause sits elsewhere -- a forgotten ``;`` at the end of the
previous line, a ``(`` never closed -- the error points there.
"""

from __future__ import annotations

import difflib
import re
from typing import Any, Iterable

from lark import Token
from lark.parsers.lalr_analysis import Shift
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from mcsynth.errors import Loc, SpecError
from mcsynth.logic.lalr import start_state
from mcsynth.logic.tokens import DriverState, scan_tokens

__all__ = ["syntax_error"]


_KEYWORD_TERMINALS = {
    "CONTRACT": "contract", "INPUT": "input", "OUTPUT": "output", "BOOL": "bool",
    "ASSUME": "assume", "GUARANTEE": "guarantee", "INIT": "init", "ALWAYS": "always",
    "INFINITELY": "infinitely", "OFTEN": "often", "CHECK": "check",
    "CONSISTENT": "consistent", "COMPATIBLE": "compatible", "WELL_SEPARATED": "well_separated",
    "VACUITY": "vacuity", "IF": "if", "THEN": "then", "ELSE": "else", "NEXT": "next",
    "NEXT_X": "X", "UNTIL": "U", "RELEASE": "R", "TRUE": "true", "FALSE": "false",
}
_PUNCT_TERMINALS = {
    "IFF": "<->", "IMPLIES": "->", "OR": "||", "XOR": "^", "AND": "&&", "NOT": "!",
    "ALWAYS_OP": "[]", "EVENTUALLY": "<>", "CMP": "a comparison", "PLUS": "+", "MINUS": "-",
    "MULOP": "*", "PRIME": "'", "LPAR": "(", "_RPAR": ")", "_LBRACE": "{", "_RBRACE": "}",
    "_SEMI": ";", "_COLON": ":", "_COMMA": ",", "_DOTDOT": "..",
}
_FORMULA_START = {"NAME", "INT", "SIGNED_INT", "TRUE", "FALSE", "LPAR", "MINUS", "NEXT",
                  "NOT", "NEXT_X", "ALWAYS_OP", "EVENTUALLY", "IF"}
_BOOL_START = {"NOT", "NEXT_X", "ALWAYS_OP", "EVENTUALLY", "IF"}
_EXPR_START = {"NAME", "INT", "SIGNED_INT", "TRUE", "FALSE", "LPAR", "MINUS", "NEXT"}
_OPERATORS = {"IFF", "IMPLIES", "OR", "XOR", "AND", "UNTIL", "RELEASE", "CMP", "PLUS",
              "MINUS", "MULOP", "PRIME"}
_KINDS = {"INIT", "ALWAYS", "INFINITELY"}
_DOMAIN_START = {"BOOL", "INT", "SIGNED_INT", "_LBRACE"}


def _describe_found(tok: Token) -> str:
    t = tok.type
    if t == "$END":
        return "the end of the file"
    if t == "NAME":
        return f'the name "{tok}"'
    if t in ("INT", "SIGNED_INT"):
        return f"the number {tok}"
    if t in _KEYWORD_TERMINALS:
        return f'the keyword "{tok}"'
    return f'"{tok}"'


def _describe_expected(expected: set[str], context: str) -> str:
    exp = set(expected)
    parts: list[str] = []
    if context == "check" and exp & {"OR", "AND", "MULOP"}:
        exp -= {"OR", "AND", "MULOP"}
        parts.append("a contract operator (||, &&, /)")
    if context == "check" and "CMP" in exp:
        exp.discard("CMP")
        parts.append('"<="')
    if exp & _KINDS and "NAME" in exp and exp & _BOOL_START:
        exp -= _KINDS | _FORMULA_START
        parts.append("a clause")
    elif "NAME" in exp and exp & _BOOL_START:
        exp -= _FORMULA_START
        parts.append("a formula")
    elif {"NAME", "INT", "LPAR"} <= exp:
        exp -= _EXPR_START
        parts.append("a value or an expression")
    elif "CONSISTENT" in exp and "NAME" in exp:
        exp -= {"NAME", "LPAR", "CONSISTENT", "COMPATIBLE", "WELL_SEPARATED", "VACUITY"}
        parts.append("a contract name or a check kind (consistent, compatible, "
                     "well_separated, vacuity)")
    if _DOMAIN_START <= exp:
        exp -= _DOMAIN_START
        parts.append("a domain (bool, a range lo..hi or an enum {a, b, ...})")
    ops = exp & _OPERATORS
    if len(ops) >= 3:
        exp -= _OPERATORS
        parts.append("an operator")
    if {"INPUT", "OUTPUT", "ASSUME", "GUARANTEE"} <= exp:
        exp -= {"INPUT", "OUTPUT", "ASSUME", "GUARANTEE"}
        parts.append('a declaration ("input", "output")')
        parts.append('a block ("assume", "guarantee")')
    if {"CONTRACT", "CHECK"} <= exp:
        exp -= {"CONTRACT", "CHECK"}
        parts.append('"contract"')
        parts.append('"check"')
    for t in sorted(exp):
        if t == "$END":
            parts.append("the end of the file")
        elif t == "NAME":
            parts.append("a name")
        elif t in ("INT", "SIGNED_INT"):
            if "a number" not in parts:
                parts.append("a number")
        elif t in _KEYWORD_TERMINALS:
            parts.append(f'"{_KEYWORD_TERMINALS[t]}"')
        elif t in _PUNCT_TERMINALS:
            parts.append(_PUNCT_TERMINALS[t] if t == "CMP" else f'"{_PUNCT_TERMINALS[t]}"')
        else:
            parts.append(t.lower())
    if not parts:
        return "something else"
    if len(parts) == 1:
        return parts[0]
    return ", ".join(parts[:-1]) + " or " + parts[-1]


def _context(state: Any) -> str:
    """What the parser was in the middle of: from the unreduced tokens on its stack."""
    stack = getattr(state, "value_stack", None)
    if not stack:
        return "top"
    for v in reversed(stack):
        if isinstance(v, Token):
            if v.type in ("INPUT", "OUTPUT"):
                return "declaration"
            if v.type in ("ASSUME", "GUARANTEE"):
                return "clause"
            if v.type == "CONTRACT":
                return "contract"
            if v.type == "CHECK":
                return "check"
    return "top"


_START_SYMBOLS = ("start", "formula_only")


def _can_shift(states: Any, stack: list[int], term: str) -> bool:
    """Whether the parser, from state ``stack``, would eventually shift ``term``.

    The row of a merged LALR state lists lookaheads that only lead to an
    error after some reductions (a ``)`` with no parenthesis open, say);
    running those reductions on a copy of the state stack tells.
    """
    stack = list(stack)
    for _ in range(10_000):  # every reduction shortens the input-independent work
        row = states[stack[-1]]
        if term not in row:
            return False
        action, arg = row[term]
        if action is Shift:
            return True
        if arg.origin.name in _START_SYMBOLS:
            return term == "$END"
        size = len(arg.expansion)
        if size:
            del stack[-size:]
        stack.append(states[stack[-1]][arg.origin.name][1])
    return False


class _Config:
    """The parser configuration just before the offending token was looked at."""

    def __init__(self, states: Any, state_stack: list[int], value_stack: list[Any]) -> None:
        self.states = states
        self.state_stack = state_stack
        self.value_stack = value_stack


def _configuration(e: UnexpectedInput, text: str, start: str) -> _Config | None:
    """Replay the tokens before the error without callbacks, stopping short of it.

    An LALR parser may reduce on a lookahead before it finds that the
    lookahead cannot be shifted; the configuration before those reductions
    is the one that knows everything that could have come next.
    """
    state = getattr(e, "state", None)
    try:
        states = state.parse_conf.states  # type: ignore[union-attr]
        sstack: list[int] = [start_state(start)]
    except (AttributeError, KeyError, TypeError):
        return None
    stop = e.pos_in_stream if e.pos_in_stream is not None else len(text)
    if isinstance(e, UnexpectedToken) and e.token.type == "$END":
        stop = len(text) + 1
    vstack: list[Any] = []
    try:
        for tok in scan_tokens(text, DriverState(0, None)):
            if (tok.start_pos or 0) >= stop:
                break
            while True:
                action, arg = states[sstack[-1]][tok.type]
                if action is Shift:
                    sstack.append(arg)
                    vstack.append(tok)
                    break
                size = len(arg.expansion)
                if size:
                    del sstack[-size:]
                    del vstack[-size:]
                sstack.append(states[sstack[-1]][arg.origin.name][1])
                vstack.append(None)
    except UnexpectedCharacters as bad:
        if (bad.pos_in_stream or 0) < stop:
            return None
    except (KeyError, UnexpectedInput):
        return None  # the replay disagrees with the parse: keep lark's view
    return _Config(states, sstack, vstack)


def _expected(config: _Config | None, fallback: Iterable[str]) -> set[str]:
    """Terminals the parser could really take at the error."""
    if config is None:
        return set(fallback)
    states, stack = config.states, config.state_stack
    try:
        exp = {t for t in states[stack[-1]] if t.isupper() and _can_shift(states, stack, t)}
    except (KeyError, IndexError):
        return set(fallback)
    return exp or set(fallback)


def _end_of_previous_token(lines: list[str], line: int, col: int) -> tuple[int, int] | None:
    """Position just after the last token before (line, col), skipping comments."""
    ln = line
    seg = lines[ln - 1][: col - 1] if 0 < ln <= len(lines) else ""
    while True:
        cut = len(seg)
        for mark in ("#", "//"):
            i = seg.find(mark)
            if 0 <= i < cut:
                cut = i
        stripped = seg[:cut].rstrip()
        if stripped:
            return ln, len(stripped) + 1
        ln -= 1
        if ln < 1:
            return None
        seg = lines[ln - 1]


_PAREN_SCAN = re.compile(r"#[^\n]*|//[^\n]*|[()]")


def _unclosed_paren(text: str, end: int) -> int | None:
    """Offset of the innermost "(" still open at offset ``end`` (comments skipped), or None."""
    stack: list[int] = []
    for m in _PAREN_SCAN.finditer(text, 0, end):
        if m.group() == "(":
            stack.append(m.start())
        elif m.group() == ")" and stack:
            stack.pop()
    return stack[-1] if stack else None


def _line_col(text: str, offset: int) -> tuple[int, int]:
    line = text.count("\n", 0, offset) + 1
    return line, offset - (text.rfind("\n", 0, offset) + 1) + 1


def syntax_error(e: UnexpectedInput, text: str, filename: str, lines: list[str],
                 start: str = "start") -> SpecError:
    """The :class:`SpecError` for lark's error ``e`` on ``text``: plain words, exact place."""
    def at(line: int, col: int) -> Loc:
        src = lines[line - 1] if 0 < line <= len(lines) else None
        return Loc(filename, line, col, src)

    if isinstance(e, UnexpectedCharacters):
        i = e.pos_in_stream if e.pos_in_stream is not None else -1
        ch = text[i] if 0 <= i < len(text) else "?"
        shown = ch if ch.isprintable() else repr(ch)[1:-1]
        config = _configuration(e, text, start)
        allowed = _expected(config, e.allowed or ())
        what = _describe_expected(allowed, _context(config or e.state)) if allowed else None
        msg = f'unexpected character "{shown}"'
        if ch == "'":
            msg += " (a prime can only follow a variable name, as in x')"
        elif what:
            msg += f"; expected {what}"
        return SpecError(msg, at(e.line, e.column))
    if isinstance(e, UnexpectedToken):
        tok = e.token
        config = _configuration(e, text, start)
        context = _context(config or e.state)
        expected = _expected(config, e.expected or ())
        found = _describe_found(tok)
        if tok.type == "$END":
            pos = _end_of_previous_token(lines, len(lines), len(lines[-1]) + 1) or (1, 1)
        else:
            pos = (tok.line or 1, tok.column or 1)
        hint = ""
        if tok.type in _KEYWORD_TERMINALS and "NAME" in expected:
            hint = " (a reserved word cannot be a name)"
        elif tok.type == "PRIME":
            hint = " (a prime can only follow a variable name, as in x')"
        elif tok.type == "EVENTUALLY" and "CMP" in expected:
            hint = ' (not-equal is written "!="; "<>" means eventually)'
        elif tok.type == "NAME":
            words = [_KEYWORD_TERMINALS[t] for t in expected if t in _KEYWORD_TERMINALS]
            close = difflib.get_close_matches(str(tok), words, n=1, cutoff=0.7)
            if close:
                hint = f' (did you mean "{close[0]}"?)'
        if "_SEMI" in expected and context in ("clause", "declaration", "check"):
            rest = expected - {"_SEMI"}
            what = {"clause": "the clause", "declaration": "the declaration",
                    "check": "the check"}[context]
            msg = f'expected ";" after {what}, found {found}'
            if hint:
                msg += hint
            elif rest and context != "declaration":
                msg += f" (or {_describe_expected(rest, context)} to continue it)"
            # a forgotten ";" shows up on the next line: point where it belongs
            if tok.type == "$END" or (tok.line or 0) > 0:
                prev = _end_of_previous_token(lines, pos[0], pos[1])
                if prev is not None and (prev[0] < pos[0] or tok.type == "$END"):
                    pos = prev
            return SpecError(msg, at(*pos))
        msg = f"expected {_describe_expected(expected, context)}, found {found}{hint}"
        if "_RPAR" in expected and tok.type in ("_SEMI", "_RBRACE", "_LBRACE", "$END"):
            # the clause ended inside parentheses: the cause is the "(" left open, not where
            # the text ran on (often the next line)
            end = tok.start_pos if tok.type != "$END" and tok.start_pos is not None else len(text)
            opened = _unclosed_paren(text, end)
            if opened is not None:
                line, col = _line_col(text, opened)
                return SpecError(f'this "(" is never closed: expected ")" before {found} at '
                                 f"{pos[0]}:{pos[1]}", at(line, col))
        return SpecError(msg, at(*pos))
    if isinstance(e, UnexpectedEOF):
        pos = _end_of_previous_token(lines, len(lines), len(lines[-1]) + 1) or (1, 1)
        return SpecError("unexpected end of the file", at(*pos))
    return SpecError(str(e).splitlines()[0] if str(e) else "syntax error", at(1, 1))
