"""The words and symbols of the native spec language, and its one-regex lexer.

Owns what a piece of ``.mcs`` text is made of: the reserved words, the
keyword and symbol token types of ``grammar.lark``, the operator each
operator token stands for, and :func:`scan_tokens`, which cuts text into
lark tokens for the LALR driver (:mod:`mcsynth.logic.lalr`) and for the
replay that explains a syntax error (:mod:`mcsynth.logic.syntax_errors`).
The recursive-descent reader (:mod:`mcsynth.logic.descent`) lexes lines its
own way but from the same tables, so both paths see the same tokens.
"""

from __future__ import annotations

import re
from typing import Any, Iterator

from lark import Token
from lark.exceptions import UnexpectedCharacters

__all__ = ["RESERVED", "CHECK_KINDS", "UNARY_OPS", "BINARY_OPS", "KEYWORDS", "SYMBOLS", "SYM_RE",
           "DriverState", "scan_tokens"]


#: words of the language that cannot name a variable, enum value or contract
RESERVED = frozenset({
    "contract", "input", "output", "bool", "boolean", "assume", "guarantee",
    "init", "always", "infinitely", "often", "check", "consistent", "compatible",
    "well_separated", "vacuity", "if", "then", "else", "next", "X", "U", "R",
    "true", "false", "TRUE", "FALSE", "True", "False",
})

#: kinds of ``check KIND C;`` statements (besides ``check A <= B;``)
CHECK_KINDS = ("consistent", "compatible", "well_separated", "vacuity")


# the operator each unary and binary operator token stands for
UNARY_OPS = {"NOT": "!", "NEXT_X": "X", "ALWAYS_OP": "G", "EVENTUALLY": "F"}
BINARY_OPS = {"IFF": "<->", "IMPLIES": "->", "XOR": "^", "UNTIL": "U", "RELEASE": "R",
              "PLUS": "+", "MINUS": "-"}


class DriverState:
    """The parser state lark's contextual lexer and our error reporting look at."""

    __slots__ = ("state_stack", "value_stack", "parse_conf")

    def __init__(self, start: int, parse_conf: Any) -> None:
        self.state_stack = [start]
        self.value_stack: list[Any] = []
        self.parse_conf = parse_conf

    @property
    def position(self) -> int:
        return self.state_stack[-1]


# ---------------------------------------------------------------- fast lexer
#
# The same tokens as grammar.lark, scanned by one regular expression.  The
# one context-dependent token is SIGNED_INT: lark's contextual lexer only
# offers it where the parser can take a literal, which is exactly "not
# right after an operand" -- so `x-1` is x minus 1 and `x = -1` a literal.

KEYWORDS = {
    "contract": "CONTRACT", "input": "INPUT", "output": "OUTPUT", "bool": "BOOL",
    "boolean": "BOOL", "assume": "ASSUME", "guarantee": "GUARANTEE", "init": "INIT",
    "always": "ALWAYS", "infinitely": "INFINITELY", "often": "OFTEN", "check": "CHECK",
    "consistent": "CONSISTENT", "compatible": "COMPATIBLE", "well_separated": "WELL_SEPARATED",
    "vacuity": "VACUITY", "if": "IF", "then": "THEN", "else": "ELSE", "next": "NEXT",
    "X": "NEXT_X", "U": "UNTIL", "R": "RELEASE",
    "true": "TRUE", "TRUE": "TRUE", "True": "TRUE",
    "false": "FALSE", "FALSE": "FALSE", "False": "FALSE",
}
SYMBOLS = {
    "<->": "IFF", "->": "IMPLIES", "||": "OR", "|": "OR", "&&": "AND", "&": "AND", "^": "XOR",
    "!=": "CMP", "!": "NOT", "[]": "ALWAYS_OP", "<>": "EVENTUALLY", "==": "CMP", "<=": "CMP",
    ">=": "CMP", "=": "CMP", "<": "CMP", ">": "CMP", "+": "PLUS", "-": "MINUS", "*": "MULOP",
    "/": "MULOP", "%": "MULOP", "(": "LPAR", ")": "_RPAR", "{": "_LBRACE", "}": "_RBRACE",
    ";": "_SEMI", ":": "_COLON", ",": "_COMMA", "..": "_DOTDOT",
}
SYM_RE = "|".join(re.escape(k) for k in sorted(SYMBOLS, key=len, reverse=True))
_COMMON = r"(?P<NL>\n)|(?P<WS>[ \t\r\f]+)|(?P<COMMENT>#[^\n]*|//[^\n]*)|" \
          r"(?P<NAME>[A-Za-z_][A-Za-z0-9_]*)|(?P<INT>[0-9]+)|(?P<PRIME>'+)|"
_SCAN_LITERAL = re.compile(_COMMON + r"(?P<SIGNED_INT>-[0-9]+)|(?P<SYM>" + SYM_RE + ")")
_SCAN_AFTER_OPERAND = re.compile(_COMMON + r"(?P<SYM>" + SYM_RE + ")")
_OPERAND_END = frozenset({"NAME", "INT", "SIGNED_INT", "PRIME", "_RPAR", "TRUE", "FALSE"})


def scan_tokens(text: str, state: DriverState) -> Iterator[Token]:
    """Tokens of ``text`` with lark positions (1-based line and column)."""
    pos, n = 0, len(text)
    line, line_start = 1, 0
    scan = _SCAN_LITERAL.match
    keywords, symbols, after = KEYWORDS, SYMBOLS, _OPERAND_END
    new = str.__new__
    while pos < n:
        m = scan(text, pos)
        if m is None:
            raise UnexpectedCharacters(text, pos, line, pos - line_start + 1, state=state)
        kind = m.lastgroup
        end = m.end()
        if kind == "NL":
            line += 1
            line_start = end
        elif kind != "WS" and kind != "COMMENT":
            value = m.group()
            if kind == "NAME":
                kind = keywords.get(value, "NAME")
            elif kind == "SYM":
                kind = symbols[value]
            col = pos - line_start + 1
            # lark's Token.__new__ is a two-level Python call; fill the slots directly
            tok = new(Token, value)
            tok.type = kind  # type: ignore[assignment]
            tok.value = value
            tok.start_pos = pos
            tok.line = tok.end_line = line
            tok.column = col
            tok.end_column = col + end - pos
            tok.end_pos = end
            yield tok
            scan = _SCAN_AFTER_OPERAND.match if kind in after else _SCAN_LITERAL.match
        pos = end
