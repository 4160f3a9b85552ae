"""The fast reader of gr1c ``.spc`` files: one regex scan, for text that parses.

:func:`fast_parse` builds exactly the :class:`~mcsynth.logic.spec.Module`
that the careful :class:`~mcsynth.formats.gr1c_reader.Reader` builds, or
raises :class:`Decline` at its first doubt, so that the careful reader
decides and reports the error.

The careful reader pays, per token, a NamedTuple, a Loc dataclass and
several TokenStream calls, then rebuilds every node in decode, and
build_contract checks every node again.  The fast reader scans the whole
text with one regex (findall, in C), keeps parallel lists of token texts
and offsets, makes a Loc only where a node or clause keeps one (line by
bisection in a line-start table), and decodes ``VAR op NUMBER`` atoms as it
builds them.  It accepts only what Reader accepts, builds the same nodes
with the same locations (tests compare both paths node by node), and raises
Decline at anything else: an unknown character, a syntax error, a name
used before its declaration, a malformed pragma, deep nesting (the careful
reader's recursion limit stays its own), or anything build_contract would
reject or rewrite.

Literals and atoms written as one piece -- ``x'``, ``!x'``, ``(!x')``,
``Y_c' = 3``, ``(X_0_r = 0)`` -- are single scan items ("words"): grid
worlds are mostly such words, and a word's parts sit at fixed offsets
inside it.  A word is classified once per distinct text (a grid world has a
few hundred distinct words among thousands), so building its nodes is a
dict lookup and the constructors.

Type checking is done as the nodes are built, so build_contract is not
called: every formula this reader builds is Boolean when its bare names are
Boolean variables (an integer or enum name alone declines), atoms compare
a declared variable with a number decoded into its domain, and operators
are Boolean; what is left of build_contract's checks are the GR(1) rules
on primes and outputs, kept as bit flags per clause (see _check_env_side
and classify in mcsynth.logic.typecheck, which the careful path runs).
"""

from __future__ import annotations

import re
from bisect import bisect_right
from itertools import accumulate

from mcsynth.errors import Loc, SpecError
from mcsynth.logic.ast import CMP_OPS, Const, Formula, Name, Op
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import Assertion, Clause, Contract, Module

from mcsynth.formats._common import Pragmas, parse_pragma
from mcsynth.formats.gr1c_syntax import SECTIONS, contract_name, decode

__all__ = ["Decline", "fast_parse"]


class Decline(Exception):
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
_SECTION_SET = frozenset(s + ":" for s in SECTIONS)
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


def fast_parse(text: str, filename: str) -> Module:
    """:class:`Module` of ``text`` exactly as :class:`Reader` builds it, or :class:`Decline`."""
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
                    raise Decline from None
        # a comment becomes blanks of its length: offsets stay those of `text`
        scan = _COMMENT.sub(_blank, text)
    lead = len(scan) - len(scan.lstrip(_BLANKS))
    pieces = _FAST_TOKEN.findall(scan, lead)
    # findall skips what no pattern matches: then the lengths do not add up
    S = list(accumulate(map(len, pieces), initial=lead))
    if S[-1] != len(scan):
        raise Decline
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
            raise Decline
        opn, bangs, w, prime, b1, op, b2, num, close = m.groups()
        if (opn is None) != (close is None):
            raise Decline
        d_bang = len(opn) if opn else 0
        nb = len(bangs)
        primed = prime is not None
        info: tuple  # type: ignore[type-arg]
        if w == "True" or w == "False":
            if primed or op is not None:
                raise Decline
            info = (_CONST, nb, d_bang, w == "True")
        else:
            v = vinfo.get(w)
            if v is None:
                raise Decline
            kind, got, bits, pbits = v
            if op is None:
                if opn is None and not primed:
                    # a prime or a comparison may follow after blanks
                    info = (_OPEN if kind == "b" else _SPACED, nb, d_bang, w, False, bits)
                elif kind != "b":
                    raise Decline          # an integer or enum is not a formula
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
            raise Decline
        info = (info[0], info[1], info[2] + len(t) - len(rest)) + info[3:]
        gwords[t] = info
        return info

    def atom(name: Name, op: str, k: int, num_at: int, op_at: int) -> Formula:
        # VAR op NUMBER, read in the variable's true domain
        got = vinfo[name.name][1]
        if got is not None and (k <= got[1] or (op != "=" and op != "!=")):
            return Op(op, (name, Const(k + got[0], loc(num_at))), loc(op_at))
        return decode(Op(op, (name, Const(k, loc(num_at))), loc(op_at)), by_name)

    def bangs(f: Formula, nb: int, at: int, depth: int) -> Formula:
        # the "!"s glued before a word, at offsets at .. at + nb - 1
        if depth + nb > _MAX_NEST:
            raise Decline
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
                raise Decline
            f, _, q = formula(q, None, depth + 1)
            if T[q] != ")":
                raise Decline
            return f, q + 1
        if k == _BANG:
            if depth >= _MAX_NEST:
                raise Decline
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
                raise Decline
            f = atom(name, op, int(num), S[q + 1], S[q])
            q += 2
        elif v[0] != "b":
            raise Decline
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
                            raise Decline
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
                    raise Decline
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
            raise Decline
        sec = t[:-1]
        side = "assume" if sec[0] == "E" else "guarantee"
        p += 1
        if sec == "ENV" or sec == "SYS":
            owner = "env" if sec == "ENV" else "sys"
            while T[p] != ";":
                nm = T[p]
                if nm in by_name or not _NAME_RE.match(nm):
                    raise Decline
                k = p
                p += 1
                dom: Domain = BOOL
                ranged = T[p] == "["
                if ranged:
                    lo_t, comma, hi_t, close = T[p + 1:p + 5]
                    if (comma != "," or close != "]" or lo_t[0] not in _DIGITS
                            or hi_t[0] not in _DIGITS or int(lo_t) != 0):
                        raise Decline
                    hi = int(hi_t)
                    dom = Domain.int_range(0, hi)
                    p += 5
                want = prag.domain_for(nm)
                if want is not None:
                    if not ranged or want.size != dom.size:
                        raise Decline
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
                raise Decline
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
                raise Decline
            p += 1
            for part in (parts if parts is not None else [f]):
                out.append(clause(part, part.loc or loc(S[start])))
            continue
        while True:
            if T[p] != wrapper:
                raise Decline
            start = p + 1
            seen = 0
            f, _, p = formula(start, wrapper, 0)
            if seen & forbidden:
                raise Decline
            out.append(clause(f, loc(S[start])))
            if T[p] == "&" and T[p + 1] == wrapper:
                p += 1
                continue
            if T[p] != ";":
                raise Decline
            p += 1
            break
    if not variables:
        raise Decline
    for v in variables:
        # build_contract's check_names: an enum value may not be a variable's name
        if v.domain.is_enum and any(x in by_name for x in v.domain.values):
            raise Decline
    # the careful reader's first line is text.splitlines()[0], a prefix of lines[0]
    first = Loc(filename, 1, 1, (lines[0].splitlines() or [""])[0])
    name = prag.contract or contract_name(filename)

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
