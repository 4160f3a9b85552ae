"""The LALR(1) path of the native parser: lark's tables, driven fast.

The grammar (``grammar.lark``) is LALR(1); lark builds its tables.  The
syntax tree is never materialized: the embedded :class:`~mcsynth.logic.builder.Builder`
builds AST nodes during the reductions (lark's "tree-less" LALR mode).  Those
tables are driven by :class:`FastLALR`, an integer-table loop fed by the
one-regex lexer of :mod:`mcsynth.logic.tokens`, which makes the same context
decision as lark's contextual lexer; lark's own driver and contextual lexer
remain available (:class:`LarkDriver`), are used if lark's internals ever
change shape, and are checked against the table loop in the tests.

This path reads every text the recursive-descent reader declines, so its
exceptions (lark's ``UnexpectedInput``) are what
:mod:`mcsynth.logic.syntax_errors` turns into messages.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from lark import Lark, Token
from lark.parse_tree_builder import ExpandSingleChild
from lark.parsers.lalr_analysis import Shift
from lark.exceptions import UnexpectedToken

from mcsynth.logic.builder import Builder
from mcsynth.logic.tokens import DriverState, scan_tokens

__all__ = ["FastLALR", "LarkDriver", "lark_parser", "lalr_parser", "start_state", "run_lalr"]


class FastLALR:
    """lark's LALR tables and callbacks, driven by a loop over integer tables.

    lark's own driver looks reductions up in dicts keyed by ``Rule`` objects
    (hashed in Python) and calls a pass-through for every unit rule of the
    precedence chain; here the tables are plain dicts of ints, chains of
    unit reductions are memoized, and tokens come from one regular
    expression (:func:`scan_tokens`).  Same tables, same callbacks, same
    exceptions: a 10,000-clause file parses about twice as fast.
    """

    def __init__(self, lk: Lark) -> None:
        frontend = lk.parser
        inner = frontend.parser.parser  # type: ignore[attr-defined]
        table = inner.parse_table
        self.parse_conf = _Conf(table.states)
        self.starts = dict(table.start_states)
        self.ends = dict(table.end_states)
        rule_index: dict[Any, int] = {}
        self.rules: list[tuple[int, str, Any]] = []
        n = max(table.states) + 1
        self.actions: list[dict[str, int]] = [{} for _ in range(n)]
        self.gotos: list[dict[str, int]] = [{} for _ in range(n)]
        for st, row in table.states.items():
            for sym, (action, arg) in row.items():
                if sym.isupper():
                    if action is Shift:
                        self.actions[st][sym] = arg
                    else:
                        i = rule_index.get(arg)
                        if i is None:
                            i = rule_index[arg] = len(self.rules)
                            cb = inner.callbacks[arg]
                            # a `?rule` reduced from one child returns that child:
                            # only the state changes, no call needed
                            if len(arg.expansion) == 1 and isinstance(cb, ExpandSingleChild):
                                cb = None
                            self.rules.append((len(arg.expansion), arg.origin.name, cb))
                        self.actions[st][sym] = ~i
                else:
                    self.gotos[st][sym] = arg
        # (state below, state on top, token type) -> top state after all unit reductions
        self.chains: dict[tuple[int, int, str], int] = {}

    def _chain(self, below: int, top: int, ttype: str) -> int:
        while True:
            a = self.actions[top].get(ttype)
            if a is None or a >= 0 or self.rules[~a][2] is not None:
                break
            top = self.gotos[below][self.rules[~a][1]]
        self.chains[(below, top, ttype)] = top
        return top

    def parse(self, text: str, start: str = "start") -> Any:
        state = DriverState(self.starts[start], self.parse_conf)
        final = self.ends[start]
        sstack, vstack = state.state_stack, state.value_stack
        actions, gotos, rules, chains = self.actions, self.gotos, self.rules, self.chains
        token: Token | None = None
        for token in scan_tokens(text, state):
            ttype = token.type
            while True:
                a = actions[sstack[-1]].get(ttype)
                if a is None:
                    raise UnexpectedToken(token, set(actions[sstack[-1]]), state=state)
                if a >= 0:
                    sstack.append(a)
                    vstack.append(token)
                    break
                size, origin, callback = rules[~a]
                if callback is None:
                    key = (sstack[-2], sstack[-1], ttype)
                    top = chains.get(key)
                    if top is None:
                        top = self._chain(key[0], key[1], ttype)
                        chains[key] = top
                    sstack[-1] = top
                    continue
                if size:
                    args = vstack[-size:]
                    del vstack[-size:]
                    del sstack[-size:]
                else:
                    args = []
                vstack.append(callback(args))
                sstack.append(gotos[sstack[-1]][origin])
        if token is None:
            end = Token("$END", "", 0, 1, 1)
        else:
            end = Token("$END", "", token.end_pos, token.end_line, token.end_column)
        while True:
            a = actions[sstack[-1]].get("$END")
            if a is None or a >= 0:
                raise UnexpectedToken(end, set(actions[sstack[-1]]), state=state)
            size, origin, callback = rules[~a]
            if callback is None:
                sstack[-1] = gotos[sstack[-2]][origin]
                if sstack[-1] == final:
                    return vstack[-1]
                continue
            if size:
                args = vstack[-size:]
                del vstack[-size:]
                del sstack[-size:]
            else:
                args = []
            value = callback(args)
            sstack.append(gotos[sstack[-1]][origin])
            vstack.append(value)
            if sstack[-1] == final:
                return value


class _Conf:
    __slots__ = ("states",)

    def __init__(self, states: Any) -> None:
        self.states = states


_GRAMMAR = (Path(__file__).with_name("grammar.lark")).read_text(encoding="utf-8")
_LOCK = threading.Lock()
_BUILDER = Builder()
_LARK: Lark | None = None
_PARSER: Any = None


def lark_parser() -> Lark:
    """lark's own LALR parser (contextual lexer, embedded transformer)."""
    global _LARK
    if _LARK is None:
        _LARK = Lark(_GRAMMAR, parser="lalr", lexer="contextual", transformer=_BUILDER,
                     start=["start", "formula_only"], maybe_placeholders=False)
    return _LARK


class LarkDriver:
    """lark's own driver behind the interface of :class:`FastLALR`."""

    def __init__(self, lk: Lark) -> None:
        self.lk = lk

    def parse(self, text: str, start: str = "start") -> Any:
        return self.lk.parse(text, start=start)


def lalr_parser() -> Any:
    """The parser, built on first use: fast driver, or lark's own if its internals moved."""
    global _PARSER
    if _PARSER is None:
        try:
            _PARSER = FastLALR(lark_parser())
        except (AttributeError, KeyError, TypeError):
            _PARSER = LarkDriver(lark_parser())
    return _PARSER


def start_state(start: str) -> int:
    """The LALR state a parse of rule ``start`` begins in (the error replay starts there)."""
    parser = lalr_parser()
    if isinstance(parser, FastLALR):
        return parser.starts[start]
    table = lark_parser().parser.parser.parser.parse_table  # type: ignore[attr-defined]
    return table.start_states[start]  # type: ignore[no-any-return]


def run_lalr(parser: Any, text: str, filename: str, lines: list[str], start: str) -> Any:
    """Parse ``text`` from rule ``start`` with ``parser``, building nodes for ``filename``.

    The one :class:`~mcsynth.logic.builder.Builder` is shared, so parses take
    turns; lark's ``UnexpectedInput`` and ``RecursionError`` go to the caller.
    """
    with _LOCK:
        _BUILDER.reset(filename, lines)
        try:
            return _BUILDER.finish(parser.parse(text, start))
        finally:
            _BUILDER.reset("<string>", [])
