"""gr1c ``.spc`` files: reader and writer.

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
to the careful reader (:class:`_Parser`), which reports every error; so
errors and their carets are the careful reader's by construction, and tests
check that both paths build equal modules with equal locations.

The writer formats a node shared by many clauses once (by identity; an atom
also by value) and pauses the garbage collector while it builds the text, as
the native printer does (:mod:`mcsynth.logic.printer`).
"""

from __future__ import annotations

import gc
import re
from bisect import bisect_right
from itertools import accumulate
from pathlib import Path
from typing import Callable

from mcsynth.errors import Loc, SpecError, read_source
from mcsynth.logic.ast import CMP_OPS, MAX_DEPTH, Const, Formula, Name, Op, nesting_depth
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.printer import gc_paused
from mcsynth.logic.spec import Assertion, Clause, Contract, GR1Spec, Module
from mcsynth.logic.typecheck import RawClause, build_contract
from mcsynth.text import comment_line

from mcsynth.formats._common import (
    Pragmas, Token, TokenStream, expand_atom, parse_pragma, pragma_lines, tokenize, value_set,
)

__all__ = ["parse_gr1c", "read_gr1c", "write_gr1c", "GR1C_NAME"]

GR1C_NAME = re.compile(r"[a-zA-Z][a-zA-Z0-9_.]*\Z")

_SECTIONS = ("ENVINIT", "ENVTRANS", "ENVGOAL", "SYSINIT", "SYSTRANS", "SYSGOAL", "ENV", "SYS")
_TOKENS = [
    ("section", r"^(?:" + "|".join(_SECTIONS) + r"):"),
    ("comment", r"#[^\n]*"),
    ("ws", r"[ \t\r\n]+"),
    ("op", r"\[\]<>|\[\]|<->|->|<>|<=|>=|!="),
    ("num", r"[0-9]+(?:\.[0-9]+)?"),
    ("ident", r"[a-zA-Z][a-zA-Z0-9_.]*"),
    ("char", r"[()&|!=';,<>\[\]:]"),
]


def read_gr1c(path: str | Path) -> Module:
    """Read a gr1c ``.spc`` file into a one-contract :class:`Module`."""
    p = Path(path)
    text = read_source(p, "gr1c file")
    return parse_gr1c(text, str(p))


# compiled with the module: compiled on first use it cost a read ~0.2 ms
_NOT_NAME = re.compile(r"[^A-Za-z0-9_]")


def _contract_name(filename: str) -> str:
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


class _Parser:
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
            if t.kind != "section" and t.text in _SECTIONS and ts.at(":"):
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
        clauses = [RawClause(side, kind, _decode(f, by_name), loc)  # type: ignore[arg-type]
                   for side, kind, f, loc in raw]
        name = self.prag.contract or _contract_name(self.filename)
        first = Loc(self.filename, 1, 1, self.lines[0] if self.lines else "")
        contract = build_contract(name, variables, clauses, first)
        return Module((contract,), (), self.filename)


def _decode(f: Formula, vars_: dict[str, Variable]) -> Formula:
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
    return Op(f.op, tuple(_decode(a, vars_) for a in f.args), f.loc)


def _with_loc(f: Formula, loc: Loc | None) -> Formula:
    if isinstance(f, Const):
        return Const(f.value, loc)
    if isinstance(f, Name):
        return Name(f.name, f.primed, loc)
    return Op(f.op, f.args, loc)


def _cmp(op: str, a: int, b: int) -> bool:
    return {"=": a == b, "!=": a != b, "<": a < b, "<=": a <= b,
            ">": a > b, ">=": a >= b}[op]


def parse_gr1c(text: str, filename: str = "<string>") -> Module:
    """Parse gr1c ``.spc`` text (see module docstring).

    The fast path (:func:`_fast_parse`) reads text that parses; at its first
    doubt the careful :class:`_Parser` reads the text again and reports the
    error.  Neither leaves reference cycles, so the collector is paused (as
    gc_paused does, without the generator: a bench cell times this call).
    """
    was = gc.isenabled()
    gc.disable()
    try:
        try:
            return _fast_parse(text, filename)
        except _Decline:
            pass
        except Exception:  # pragma: no cover - a fast-path bug: the careful path decides
            pass
        try:
            return _Parser(text, filename).parse()
        except RecursionError:
            raise SpecError(f"formula nested too deeply (at most {MAX_DEPTH} levels)",
                            Loc(filename, 1, 1, text[:text.find("\n")])) from None
    finally:
        if was:
            gc.enable()


# ---------------------------------------------------------------- fast reader
#
# The careful reader above pays, per token, a NamedTuple, a Loc dataclass and
# several TokenStream calls, then rebuilds every node in _decode, and
# build_contract checks every node again.  The fast reader scans the whole
# text with one regex (findall, in C), keeps parallel lists of token texts
# and offsets, makes a Loc only where a node or clause keeps one (line by
# bisection in a line-start table), and decodes ``VAR op NUMBER`` atoms as it
# builds them.  It accepts only what _Parser accepts, builds the same nodes
# with the same locations (tests compare both paths node by node), and raises
# _Decline at anything else: an unknown character, a syntax error, a name
# used before its declaration, a malformed pragma, deep nesting (the careful
# reader's recursion limit stays its own), or anything build_contract would
# reject or rewrite.
#
# Literals and atoms written as one piece -- ``x'``, ``!x'``, ``(!x')``,
# ``Y_c' = 3``, ``(X_0_r = 0)`` -- are single scan items ("words"): grid
# worlds are mostly such words, and a word's parts sit at fixed offsets
# inside it.  A word is classified once per distinct text (a grid world has a
# few hundred distinct words among thousands), so building its nodes is a
# dict lookup and the constructors.
#
# Type checking is done as the nodes are built, so build_contract is not
# called: every formula this reader builds is Boolean when its bare names are
# Boolean variables (an integer or enum name alone declines), atoms compare
# a declared variable with a number decoded into its domain, and operators
# are Boolean; what is left of build_contract's checks are the GR(1) rules
# on primes and outputs, kept as bit flags per clause (see _check_env_side
# and classify in mcsynth.logic.typecheck, which the careful path runs).


class _Decline(Exception):
    """The fast reader is not sure: the careful reader decides."""


_IDENT = r"[a-zA-Z][a-zA-Z0-9_.]*+"
_BL = r"[ \t\r\n]*+"
_CMP = r"(?:<=|>=|!=|=|<(?!>)|>)"
# a word: "!"s and a name, its prime glued, perhaps a comparison with a number
# ("<" that starts "<>" is no comparison), perhaps all in parentheses; or a
# name and a colon (a section header, told apart after the scan: ":" occurs
# nowhere else in valid text)
_WORD_RE = (rf"(?:!*+{_IDENT}(?::|'?(?:{_BL}{_CMP}{_BL}[0-9]++)?)"
            rf"|\({_BL}!*+{_IDENT}'?(?:{_BL}{_CMP}{_BL}[0-9]++)?{_BL}\))")
# one scan item and the blanks after it: a word, with the "&" or "|" before it
# if there is one (half the items of a grid world are such operators), or
# another token
_FAST_TOKEN = re.compile(       # possessive: no item needs backtracking into
    rf"(?:[&|]{_BL}{_WORD_RE}|{_WORD_RE}"   # not "(?:[&|]...)?": sre's optional group is slower
    r"|[()&|';,=]|\[\]<>|\[\]|<->|->|<>|<=|>=|!=|[!<>\[\]]|[0-9]++)[ \t\r\n]*+")
# the parts of a word: "(" and blanks, "!"s, name, prime, blanks, comparison,
# blanks, number, blanks and ")"
_WORD = re.compile(rf"(\({_BL})?(!*)({_IDENT})(')?(?:({_BL})(<=|>=|!=|=|<|>)({_BL})([0-9]+))?"
                   rf"({_BL}\))?\Z")
_NAME_RE = re.compile(r"[a-zA-Z][a-zA-Z0-9_.]*\Z")
_BLANKS = " \t\r\n"
_COMMENT = re.compile(r"#[^\n]*")
_SECTION_SET = frozenset(s + ":" for s in _SECTIONS)
_DIGITS = frozenset("0123456789")
_END = "\x00"          # past the last token (no token is this text)
# nesting of "(" and "!" beyond which the careful reader decides (its recursion)
_MAX_NEST = 60
_NEW = object.__new__
# what a word is (the first field of its classification)
_LIT, _ATOM, _OPEN, _DECODE, _CONST, _SPACED, _PAREN, _BANG = range(8)
# what a clause mentions, as in typecheck's fast checker: a primed name, an
# output, a primed output
_PRIMED, _SYS, _PRIMED_SYS = 1, 2, 4
# per section kind, what it may not mention: (guarantee, assumption)
_FORBIDDEN = {"init": (_PRIMED, _PRIMED | _SYS), "safety": (0, _PRIMED_SYS),
              "justice": (_PRIMED, _PRIMED)}


def _blank(m: "re.Match[str]") -> str:
    return " " * len(m.group())


def _fast_parse(text: str, filename: str) -> Module:
    """:class:`Module` of ``text`` exactly as :class:`_Parser` builds it, or :class:`_Decline`."""
    lines = text.split("\n")
    starts = list(accumulate([len(ln) + 1 for ln in lines[:-1]], initial=0))
    # past every offset: starts[ln] ends line ln
    starts.append(len(text) + 1)
    prag = Pragmas()
    scan = text
    if "#" in text:
        if "#@" in text:
            for m in _COMMENT.finditer(text):
                try:
                    parse_pragma(m.group(), prag, Loc(filename, 1, 1, None))
                except SpecError:
                    raise _Decline from None
        # a comment becomes blanks of its length: offsets stay those of `text`
        scan = _COMMENT.sub(_blank, text)
    lead = len(scan) - len(scan.lstrip(_BLANKS))
    pieces = _FAST_TOKEN.findall(scan, lead)
    # findall skips what no pattern matches: then the lengths do not add up
    S = list(accumulate(map(len, pieces), initial=lead))
    if S[-1] != len(scan):
        raise _Decline
    T = list(map(str.rstrip, pieces))
    T += (_END,) * 5

    # the line of the last Loc made: (number, start, end, text).  Words come
    # in the order of the text, so most Locs are on the line of the one before,
    # and a comparison is cheaper than a bisection
    l_no, l_lo, l_hi, l_src = 1, 0, starts[1], lines[0]

    def loc(off: int) -> Loc:
        # the frozen dataclass's fields filled directly: its generated __init__
        # (one object.__setattr__ per field) would be a fifth of the parse
        nonlocal l_no, l_lo, l_hi, l_src
        if off >= l_hi or off < l_lo:
            l_no = bisect_right(starts, off)
            l_lo, l_hi, l_src = starts[l_no - 1], starts[l_no], lines[l_no - 1]
        lc = _NEW(Loc)
        d = lc.__dict__
        d["file"] = filename
        d["line"] = l_no
        d["col"] = off - l_lo + 1
        d["source_line"] = l_src
        return lc

    by_name: dict[str, Variable] = {}
    # every declared variable: (kind "b"/"i"/"e", (lo, hi - lo) for an
    # integer or None, its flags unprimed, its flags primed)
    vinfo: dict[str, tuple[str, tuple[int, int] | None, int, int]] = {}
    # word text -> its classification (see classify)
    words: dict[str, tuple] = {"(": (_PAREN,), "!": (_BANG,)}  # type: ignore[type-arg]
    word = words.get
    # the same for the items "& word" and "| word"
    gwords: dict[str, tuple] = {}  # type: ignore[type-arg]
    gword = gwords.get
    # the _PRIMED / _SYS / _PRIMED_SYS flags of the clause being read
    seen = 0

    def classify(t: str) -> tuple:  # type: ignore[type-arg]
        # a word, once per distinct text; names must be declared by now (a
        # declaration after a use declines), and stay declared.  Offsets are
        # from the word's first "!" (or its name), which is at d_bang
        m = _WORD.match(t)
        if m is None:
            raise _Decline
        opn, bangs, w, prime, b1, op, b2, num, close = m.groups()
        if (opn is None) != (close is None):
            raise _Decline
        d_bang = len(opn) if opn else 0
        nb = len(bangs)
        primed = prime is not None
        info: tuple  # type: ignore[type-arg]
        if w == "True" or w == "False":
            if primed or op is not None:
                raise _Decline
            info = (_CONST, nb, d_bang, w == "True")
        else:
            v = vinfo.get(w)
            if v is None:
                raise _Decline
            kind, got, bits, pbits = v
            if op is None:
                if opn is None and not primed:
                    # a prime or a comparison may follow after blanks
                    info = (_OPEN if kind == "b" else _SPACED, nb, d_bang, w, False, bits)
                elif kind != "b":
                    raise _Decline          # an integer or enum is not a formula
                else:
                    info = (_LIT, nb, d_bang, w, primed, pbits if primed else bits)
            else:
                r_op = nb + len(w) + primed + len(b1)
                r_num = r_op + len(op) + len(b2)
                k = int(num)
                if (got is not None and (k <= got[1] or (op != "=" and op != "!="))
                        and "\n" not in t[d_bang:]):
                    # the number in the variable's true domain
                    info = (_ATOM, nb, d_bang, w, primed, pbits if primed else bits, op, r_op,
                            k + got[0], r_num)
                else:
                    # decoded as it is built; an atom over several lines, too
                    # (its Locs need a line lookup each)
                    info = (_DECODE, nb, d_bang, w, primed, pbits if primed else bits, op,
                            r_op, k, r_num)
        words[t] = info
        return info

    def glued(t: str) -> tuple:  # type: ignore[type-arg]
        # "& word" or "| word": the word's classification, moved by the operator
        rest = t[1:].lstrip(_BLANKS)
        info = word(rest) or classify(rest)
        if info[0] == _PAREN or info[0] == _BANG:     # pragma: no cover - never a word
            raise _Decline
        info = (info[0], info[1], info[2] + len(t) - len(rest)) + info[3:]
        gwords[t] = info
        return info

    def atom(name: Name, op: str, k: int, num_at: int, op_at: int) -> Formula:
        # VAR op NUMBER, read in the variable's true domain
        got = vinfo[name.name][1]
        if got is not None and (k <= got[1] or (op != "=" and op != "!=")):
            return Op(op, (name, Const(k + got[0], loc(num_at))), loc(op_at))
        return _decode(Op(op, (name, Const(k, loc(num_at))), loc(op_at)), by_name)

    def bangs(f: Formula, nb: int, at: int, depth: int) -> Formula:
        # the "!"s glued before a word, at offsets at .. at + nb - 1
        if depth + nb > _MAX_NEST:
            raise _Decline
        while nb:
            nb -= 1
            f = Op("!", (f,), loc(at + nb))
        return f

    def unary(p: int, depth: int, info: tuple | None = None  # type: ignore[type-arg]
              ) -> tuple[Formula, int]:
        # an operand that formula() does not build itself
        nonlocal seen
        if info is None:
            t = T[p]
            info = word(t) or classify(t)
        k = info[0]
        q = p + 1
        f: Formula
        if k == _PAREN:
            if depth >= _MAX_NEST:
                raise _Decline
            f, _, q = formula(q, None, depth + 1)
            if T[q] != ")":
                raise _Decline
            return f, q + 1
        if k == _BANG:
            if depth >= _MAX_NEST:
                raise _Decline
            f, q = unary(q, depth + 1)
            return Op("!", (f,), loc(S[p])), q
        if k == _OPEN or k == _SPACED:
            nt = T[q]
            if k == _SPACED or nt == "'" or nt in CMP_OPS:
                return spaced(p, depth, info)
        off = S[p] + info[2]
        nb = info[1]
        if k == _CONST:
            f = Const(info[3], loc(off + nb))
        else:
            f = Name(info[3], info[4], loc(off + nb))
            if k == _ATOM:
                f = Op(info[6], (f, Const(info[8], loc(off + info[9]))), loc(off + info[7]))
            elif k == _DECODE:
                f = atom(f, info[6], info[8], off + info[9], off + info[7])
            if f.__class__ is not Const:
                seen |= info[5]
        if nb:
            f = bangs(f, nb, off, depth)
        return f, q

    def spaced(p: int, depth: int, info: tuple) -> tuple[Formula, int]:  # type: ignore[type-arg]
        # a name word followed by a prime or a comparison after blanks
        nonlocal seen
        nb = info[1]
        off = S[p] + info[2]
        w = info[3]
        q = p + 1
        primed = T[q] == "'"
        if primed:
            q += 1
        name = Name(w, primed, loc(off + nb))
        f: Formula = name
        op = T[q]
        v = vinfo[w]
        if op in CMP_OPS:
            num = T[q + 1]
            if num[0] not in _DIGITS:
                raise _Decline
            f = atom(name, op, int(num), S[q + 1], S[q])
            q += 2
        elif v[0] != "b":
            raise _Decline
        if f.__class__ is not Const:
            seen |= v[3] if primed else v[2]
        if nb:
            f = bangs(f, nb, off, depth)
        return f, q

    # formula() builds the words of its "&"/"|" chains itself, their nodes and
    # Locs without the constructors (the instance dicts written directly, as
    # the constructors in logic.ast do; a test checks the dicts are the
    # constructors'): a word is a few nodes, and the calls were a fifth of
    # the reading.  One line lookup serves all Locs of a word.
    def formula(p: int, stop: str | None, depth: int
                ) -> tuple[Formula, list[Formula] | None, int]:
        # the three binary levels in one loop: each pass reads an "&"/"|" chain,
        # then closes a pending "->" (tighter) and "<->"; all associate left
        nonlocal seen, l_no, l_lo, l_hi, l_src
        imp: Formula | None = None
        iff: Formula | None = None
        imp_at = iff_at = 0
        while True:
            args: list[Formula] = []
            op = ""             # the chain's operator so far, and where it is
            at = -1
            c = ""              # the operator before the next operand, and where
            c_at = -1
            changed = False
            info = None
            while True:
                if info is None:
                    t = T[p]
                    info = word(t) or classify(t)
                k = info[0]
                if k == _OPEN:
                    nt = T[p + 1]
                    if nt != "'" and nt not in CMP_OPS:
                        k = _LIT
                f: Formula
                if k == _LIT or k == _ATOM:
                    # from its first "!" (or its name) on, the word has no line break
                    off = S[p] + info[2]
                    if off >= l_hi or off < l_lo:
                        l_no = bisect_right(starts, off)
                        l_lo, l_hi, l_src = starts[l_no - 1], starts[l_no], lines[l_no - 1]
                    ln = l_no
                    src = l_src
                    col = off - l_lo + 1
                    nb = info[1]
                    lc = _NEW(Loc)
                    d = lc.__dict__
                    d["file"] = filename
                    d["line"] = ln
                    d["col"] = col + nb
                    d["source_line"] = src
                    f = _NEW(Name)
                    d = f.__dict__
                    d["name"] = info[3]
                    d["primed"] = info[4]
                    d["loc"] = lc
                    if k == _ATOM:
                        lc = _NEW(Loc)
                        d = lc.__dict__
                        d["file"] = filename
                        d["line"] = ln
                        d["col"] = col + info[9]
                        d["source_line"] = src
                        num = _NEW(Const)
                        d = num.__dict__
                        d["value"] = val = info[8]
                        d["loc"] = lc
                        d["_key"] = ("int", val)
                        lc = _NEW(Loc)
                        d = lc.__dict__
                        d["file"] = filename
                        d["line"] = ln
                        d["col"] = col + info[7]
                        d["source_line"] = src
                        g = _NEW(Op)
                        d = g.__dict__
                        d["op"] = info[6]
                        d["args"] = (f, num)
                        d["loc"] = lc
                        f = g
                    seen |= info[5]
                    if nb:
                        if depth + nb > _MAX_NEST:
                            raise _Decline
                        col += nb
                        while nb:
                            nb -= 1
                            col -= 1
                            lc = _NEW(Loc)
                            d = lc.__dict__
                            d["file"] = filename
                            d["line"] = ln
                            d["col"] = col
                            d["source_line"] = src
                            g = _NEW(Op)
                            d = g.__dict__
                            d["op"] = "!"
                            d["args"] = (f,)
                            d["loc"] = lc
                            f = g
                    p += 1
                else:
                    f, p = unary(p, depth, info)
                if c == op:         # the first operand, or the chain's operator again
                    args.append(f)
                else:
                    if op:
                        args = [Op(op, tuple(args), loc(S[at]))]
                        changed = True
                    args.append(f)
                    op, at = c, c_at
                t = T[p]
                c = t[0]
                if c != "&" and c != "|":
                    break
                c_at = p
                if len(t) == 1:
                    if c == "&" and stop is not None and (T[p + 1] == stop or T[p + 1] == "<>"):
                        break
                    p += 1
                    info = None
                else:
                    # the operator and the next operand's word are one item
                    info = gword(t) or glued(t)
            cur: Formula
            parts: list[Formula] | None
            if op:
                cur = Op(op, tuple(args), loc(S[at]))
                parts = args if op == "&" and not changed else None
            else:
                cur = args[0]
                parts = args
            if imp is not None:
                cur, parts = Op("->", (imp, cur), loc(S[imp_at])), None
            if t == "->" or t == "<->":
                # each pass nests the left side one level deeper: a long
                # chain goes to the careful reader, which reports the depth
                depth += 1
                if depth > _MAX_NEST:
                    raise _Decline
            if t == "->":
                imp, imp_at = cur, p
                p += 1
                continue
            imp = None
            if iff is not None:
                cur, parts = Op("<->", (iff, cur), loc(S[iff_at])), None
            if t == "<->":
                iff, iff_at = cur, p
                p += 1
                continue
            return cur, parts, p

    def clause(f: Formula, lc: Loc) -> Clause:
        # as Clause(f, lc) builds it, without its generated __init__ (one
        # object.__setattr__ per field)
        cl = _NEW(Clause)
        d = cl.__dict__
        d["formula"] = f
        d["loc"] = lc
        d["name"] = None
        return cl

    variables: list[Variable] = []
    sections: dict[tuple[str, str], list[Clause]] = {
        (s, k): [] for s in ("assume", "guarantee") for k in ("init", "safety", "justice")}
    seen_init: set[str] = set()
    p = 0
    while True:
        t = T[p]
        if t == _END:
            break
        if t not in _SECTION_SET or (S[p] and text[S[p] - 1] != "\n"):
            raise _Decline
        sec = t[:-1]
        side = "assume" if sec[0] == "E" else "guarantee"
        p += 1
        if sec == "ENV" or sec == "SYS":
            owner = "env" if sec == "ENV" else "sys"
            while T[p] != ";":
                nm = T[p]
                if nm in by_name or not _NAME_RE.match(nm):
                    raise _Decline
                k = p
                p += 1
                dom: Domain = BOOL
                ranged = T[p] == "["
                if ranged:
                    lo_t, comma, hi_t, close = T[p + 1:p + 5]
                    if (comma != "," or close != "]" or lo_t[0] not in _DIGITS
                            or hi_t[0] not in _DIGITS or int(lo_t) != 0):
                        raise _Decline
                    hi = int(hi_t)
                    dom = Domain.int_range(0, hi)
                    p += 5
                want = prag.domain_for(nm)
                if want is not None:
                    if not ranged or want.size != dom.size:
                        raise _Decline
                    dom = want
                v = Variable(nm, dom, owner, loc(S[k]))  # type: ignore[arg-type]
                variables.append(v)
                by_name[nm] = v
                sys_ = owner == "sys"
                vinfo[nm] = ("b" if dom.is_bool else "i" if dom.is_int else "e",
                             (dom.lo, dom.hi - dom.lo) if dom.is_int else None,
                             _SYS if sys_ else 0, _PRIMED | _SYS | _PRIMED_SYS if sys_ else _PRIMED)
            p += 1
            continue
        wrapper = ""
        kind = "init"
        if sec.endswith("INIT"):
            if sec in seen_init:
                raise _Decline
            seen_init.add(sec)
        elif sec.endswith("TRANS"):
            wrapper, kind = "[]", "safety"
        else:
            wrapper, kind = "[]<>", "justice"
        forbidden = _FORBIDDEN[kind][side == "assume"]
        out = sections[(side, kind)]
        if T[p] == ";":
            p += 1
            continue
        if not wrapper:
            start = p
            seen = 0
            f, parts, p = formula(p, None, 0)
            if T[p] != ";" or seen & forbidden:
                raise _Decline
            p += 1
            for part in (parts if parts is not None else [f]):
                out.append(clause(part, part.loc or loc(S[start])))
            continue
        while True:
            if T[p] != wrapper:
                raise _Decline
            start = p + 1
            seen = 0
            f, _, p = formula(start, wrapper, 0)
            if seen & forbidden:
                raise _Decline
            out.append(clause(f, loc(S[start])))
            if T[p] == "&" and T[p + 1] == wrapper:
                p += 1
                continue
            if T[p] != ";":
                raise _Decline
            p += 1
            break
    if not variables:
        raise _Decline
    for v in variables:
        # build_contract's check_names: an enum value may not be a variable's name
        if v.domain.is_enum and any(x in by_name for x in v.domain.values):
            raise _Decline
    # the careful reader's first line is text.splitlines()[0], a prefix of lines[0]
    first = Loc(filename, 1, 1, (lines[0].splitlines() or [""])[0])
    name = prag.contract or _contract_name(filename)

    def assertion(side: str) -> Assertion:
        return Assertion(tuple(sections[(side, "init")]), tuple(sections[(side, "safety")]),
                         tuple(sections[(side, "justice")]))

    contract = Contract(name, tuple(v for v in variables if v.owner == "env"),
                        tuple(v for v in variables if v.owner == "sys"),
                        assertion("assume"), assertion("guarantee"), first)
    # the reading functions refer to each other through their closures: drop
    # them, so the token lists go now and not at the next collection
    unary = formula = spaced = glued = None  # type: ignore[assignment]
    return Module((contract,), (), filename)


# ---------------------------------------------------------------- writer

_FLIP = {"=": "=", "!=": "!=", "<": ">", "<=": ">=", ">": "<", ">=": "<="}


class _Writer:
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
    w = _Writer(variables)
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

