"""The careful reader of gr1c ``.spc`` files: every check, every error at file:line:col.

:class:`Reader` tokenizes the text into located tokens, reads the sections
and formulas by recursive descent with gr1c's precedences, decodes the
atoms and hands the clauses to :func:`mcsynth.logic.typecheck.build_contract`.
It checks what gr1c checks and reports it with the exact location, so it is
the path that decides every text the fast reader
(:mod:`mcsynth.formats.gr1c_fast_reader`) declines: the errors of
:func:`mcsynth.formats.gr1c.parse_gr1c` are this reader's by construction.
"""

from __future__ import annotations

import re

from mcsynth.errors import Loc, SpecError
from mcsynth.logic.ast import CMP_OPS, MAX_DEPTH, Const, Formula, Name, Op, nesting_depth
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import Module
from mcsynth.logic.typecheck import RawClause, build_contract

from mcsynth.formats._common import Pragmas, Token, TokenStream, parse_pragma, tokenize
from mcsynth.formats.gr1c_syntax import SECTIONS, contract_name, decode

__all__ = ["Reader"]


_TOKENS = [
    ("section", r"^(?:" + "|".join(SECTIONS) + r"):"),
    ("comment", r"#[^\n]*"),
    ("ws", r"[ \t\r\n]+"),
    ("op", r"\[\]<>|\[\]|<->|->|<>|<=|>=|!="),
    ("num", r"[0-9]+(?:\.[0-9]+)?"),
    ("ident", r"[a-zA-Z][a-zA-Z0-9_.]*"),
    ("char", r"[()&|!=';,<>\[\]:]"),
]


class Reader:
    """The careful reader of one text: ``Reader(text, filename).parse()`` gives its Module."""
    def __init__(self, text: str, filename: str) -> None:
        self.filename = filename
        self.lines = text.splitlines()
        toks = tokenize(text, filename, _TOKENS, skip=("ws",), flags=re.M)
        self.prag = Pragmas()
        kept: list[Token] = []
        for t in toks:
            if t.kind == "comment":
                parse_pragma(t.text, self.prag, t.loc)
            else:
                kept.append(t)
        last = len(self.lines)
        self.ts = TokenStream(kept, Loc(filename, max(last, 1), len(self.lines[-1]) + 1
                                        if self.lines else 1,
                                        self.lines[-1] if self.lines else ""))

    # ------------------------------------------------------------ sections
    def parse(self) -> Module:
        ts = self.ts
        decls: list[tuple[str, Token, tuple[int, int] | None]] = []  # owner, name token, range
        raw: list[tuple[str, str, Formula, Loc]] = []   # side, kind, formula, loc
        seen_init: dict[str, Token] = {}
        while not ts.done():
            t = ts.take()
            if t.kind != "section" and t.text in SECTIONS and ts.at(":"):
                raise SpecError(f"the section header {t.text}: must start at the beginning of "
                                f"a line (gr1c)", t.loc)
            if t.kind != "section":
                raise SpecError(f'expected a section (ENV:, SYS:, ENVINIT:, ENVTRANS:, ENVGOAL:, '
                                f'SYSINIT:, SYSTRANS:, SYSGOAL:) at the start of a line, found '
                                f'"{t.text}"', t.loc)
            sec = t.text[:-1]
            side = "assume" if sec.startswith("ENV") else "guarantee"
            if sec in ("ENV", "SYS"):
                decls.extend(self._decls("env" if sec == "ENV" else "sys"))
            elif sec.endswith("INIT"):
                if sec in seen_init:
                    raise SpecError(f"duplicate {sec} section (the first is at line "
                                    f"{seen_init[sec].loc.line})", t.loc)
                seen_init[sec] = t
                if ts.at(";"):
                    ts.take()
                    continue
                start = ts.peek().loc
                f, parts = self._top(())
                self._end(sec)
                for part in (parts if parts is not None else [f]):
                    raw.append((side, "init", part, part.loc or start))
            elif sec.endswith("TRANS"):
                self._conjuncts(sec, "[]", side, "safety", raw)
            else:
                self._conjuncts(sec, "[]<>", side, "justice", raw)
        return self._build(decls, raw)

    def _end(self, sec: str) -> None:
        t = self.ts.peek()
        if t.kind == "section":
            raise SpecError(f'missing ";" at the end of the {sec} section', t.loc)
        self.ts.expect(";", f'"&" or ";" ending the {sec} section')

    def _decls(self, owner: str) -> list[tuple[str, Token, tuple[int, int] | None]]:
        ts = self.ts
        out: list[tuple[str, Token, tuple[int, int] | None]] = []
        while not ts.at(";"):
            t = ts.take()
            if t.kind == "eof":
                raise SpecError('missing ";" after the variable declarations', t.loc)
            if t.kind == "section":
                raise SpecError('missing ";" after the variable declarations', t.loc)
            if t.kind != "ident":
                raise SpecError(f'invalid variable name "{t.text}" (gr1c names are a letter '
                                f'followed by letters, digits, "_" or ".")', t.loc)
            rng: tuple[int, int] | None = None
            if ts.at("["):
                br = ts.peek()
                glued = br.loc.line == t.loc.line and br.loc.col == t.loc.col + len(t.text)
                rng = self._range(t, glued)
            out.append((owner, t, rng))
        ts.take()
        return out

    def _range(self, name: Token, glued: bool) -> tuple[int, int]:
        ts = self.ts
        open_ = ts.take()
        nums: list[Token] = []
        try:
            nums.append(self._num(ts.take()))
            ts.expect(",", '"," between the bounds')
            nums.append(self._num(ts.take()))
            ts.expect("]", '"]" closing the range')
        except SpecError as e:
            if glued:
                raise SpecError(f'invalid variable name "{name.text}{open_.text}" (gr1c names '
                                f'are a letter followed by letters, digits, "_" or ".")',
                                name.loc) from None
            raise e
        lo, hi = int(nums[0].text), int(nums[1].text)
        if lo != 0:
            raise SpecError(f"lower bound of {name.text} must be 0 in gr1c, got [{lo},{hi}] "
                            f"(write [0,{hi - lo}] and shift the values)", nums[0].loc)
        return lo, hi

    def _num(self, t: Token) -> Token:
        if t.kind != "num":
            found = "end of input" if t.kind == "eof" else f'"{t.text}"'
            raise SpecError(f"expected a non-negative integer, found {found}", t.loc)
        if "." in t.text:
            raise SpecError(f"expected an integer, found {t.text}", t.loc)
        return t

    def _conjuncts(self, sec: str, wrapper: str, side: str, kind: str,
                   raw: list[tuple[str, str, Formula, Loc]]) -> None:
        ts = self.ts
        if ts.at(";"):
            ts.take()
            return
        while True:
            t = ts.peek()
            if t.text == "<>" or (wrapper == "[]<>" and t.text == "[]" and ts.peek(1).text == "<>"):
                raise SpecError(
                    f"{sec} uses <> (eventually): this is a reachability game for gr1c's `rg` "
                    f"tool, not a GR(1) specification; write []<> for a GR(1) goal", t.loc)
            if t.kind == "section":
                raise SpecError(f'missing ";" at the end of the {sec} section', t.loc)
            if t.text != wrapper:
                shape = "[](...)" if wrapper == "[]" else "[]<>(...)"
                found = "end of input" if t.kind == "eof" else f'"{t.text}"'
                raise SpecError(f"{sec} must be a conjunction of {wrapper} formulas, like "
                                f"{shape} & {shape}; found {found}", t.loc)
            ts.take()
            start = ts.peek().loc
            f, _ = self._top((wrapper,))
            raw.append((side, kind, f, start))
            if ts.at("&") and ts.peek(1).text == wrapper:
                ts.take()
                continue
            if wrapper == "[]<>" and ts.at("&") and ts.peek(1).text in ("<>", "[]"):
                ts.take()
                continue
            self._end(sec)
            return

    # ------------------------------------------------------------ formulas
    def _top(self, stops: tuple[str, ...]) -> tuple[Formula, list[Formula] | None]:
        """A formula; and, if it is an unparenthesized ``&`` chain, its operands."""
        left, parts = self._imp(stops)
        while self.ts.at("<->"):
            t = self.ts.take()
            right, _ = self._imp(stops)
            left, parts = Op("<->", (left, right), t.loc), None
        return left, parts

    def _imp(self, stops: tuple[str, ...]) -> tuple[Formula, list[Formula] | None]:
        left, parts = self._chain(stops)
        while self.ts.at("->"):
            t = self.ts.take()
            right, _ = self._chain(stops)
            left, parts = Op("->", (left, right), t.loc), None
        return left, parts

    def _chain(self, stops: tuple[str, ...]) -> tuple[Formula, list[Formula] | None]:
        ts = self.ts
        first = self._unary()
        parts: list[Formula] | None = [first]
        # the operands of the run of one operator being read, built into one
        # n-ary node when the operator changes or the chain ends (extending a
        # tuple per operand would make an n-term chain cost n^2)
        args: list[Formula] = [first]
        cur_op: str | None = None
        loc = None
        while ts.at("&", "|"):
            if ts.at("&") and ts.peek(1).text in stops + (("<>",) if stops else ()):
                break
            t = ts.take()
            rhs = self._unary()
            if t.text != cur_op:
                if cur_op is not None:
                    args = [Op(cur_op, tuple(args), loc)]
                cur_op, loc = t.text, t.loc
            args.append(rhs)
            if t.text == "&" and parts is not None:
                parts.append(rhs)
            else:
                parts = None
        cur = first if cur_op is None else Op(cur_op, tuple(args), loc)
        return cur, parts

    def _unary(self) -> Formula:
        ts = self.ts
        t = ts.peek()
        if t.text == "!":
            ts.take()
            return Op("!", (self._unary(),), t.loc)
        if t.text == "(":
            ts.take()
            f, _ = self._top(())
            ts.expect(")", '")"')
            return f
        if t.kind == "ident":
            ts.take()
            if t.text in ("True", "False"):
                return Const(t.text == "True", t.loc)
            primed = False
            if ts.at("'"):
                ts.take()
                primed = True
            name = Name(t.text, primed, t.loc)
            if ts.peek().text in CMP_OPS:
                op = ts.take()
                num = ts.peek()
                if num.kind != "num":
                    raise SpecError(f'gr1c compares a variable with a number only ("{t.text} '
                                    f'{op.text} 3"); found "{num.text or "end of input"}"',
                                    num.loc)
                self._num(ts.take())
                return Op(op.text, (name, Const(int(num.text), num.loc)), op.loc)
            return name
        if t.kind == "section":
            raise SpecError('missing ";" at the end of the previous section', t.loc)
        found = "end of input" if t.kind == "eof" else f'"{t.text}"'
        raise SpecError(f"expected a formula, found {found}", t.loc)

    # ------------------------------------------------------------ checking
    def _build(self, decls: list[tuple[str, Token, tuple[int, int] | None]],
               raw: list[tuple[str, str, Formula, Loc]]) -> Module:
        if not decls:
            first = Loc(self.filename, 1, 1, self.lines[0] if self.lines else "")
            raise SpecError("no variables declared: a gr1c spec needs at least one ENV: or "
                            "SYS: variable", first)
        variables: list[Variable] = []
        for owner, tok, rng in decls:
            dom: Domain = BOOL if rng is None else Domain.int_range(*rng)
            want = self.prag.domain_for(tok.text)
            if want is not None:
                if rng is None or want.size != rng[1] + 1:
                    raise SpecError(f"the #@mcsynth pragma gives {tok.text} the domain {want} "
                                    f"({want.size} values) but it is declared "
                                    f"{'Boolean' if rng is None else f'[0,{rng[1]}]'}", tok.loc)
                dom = want
            variables.append(Variable(tok.text, dom, owner, tok.loc))  # type: ignore[arg-type]
        by_name = {v.name: v for v in variables}
        for _side, _kind, f, loc in raw:
            # the loops above nest "->" chains without recursion; what follows recurses
            d = nesting_depth(f)
            if d > MAX_DEPTH:
                raise SpecError(f"formula nested too deeply ({d} levels; at most {MAX_DEPTH})",
                                loc)
        clauses = [RawClause(side, kind, decode(f, by_name), loc)  # type: ignore[arg-type]
                   for side, kind, f, loc in raw]
        name = self.prag.contract or contract_name(self.filename)
        first = Loc(self.filename, 1, 1, self.lines[0] if self.lines else "")
        contract = build_contract(name, variables, clauses, first)
        return Module((contract,), (), self.filename)
