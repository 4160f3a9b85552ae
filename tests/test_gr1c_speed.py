"""The gr1c fast reader's shortcuts against what they stand for.

The fast reader (:func:`mcsynth.formats.gr1c_fast_reader.fast_parse`) builds nodes,
Locs and Clauses without their constructors, reads a word and its operator
as one scan item, checks types and the GR(1) prime/output rules itself
instead of calling ``build_contract``, and leaves no reference cycle for the
collector.  Each shortcut must be invisible: the instance dicts are the
constructors', every spec the careful path rejects is declined and fails
with the careful path's exact message and location, and what it accepts is
the careful path's module (``assert_same`` compares every node and Loc).
``load_module`` stats a file once and still says what it said.
"""

from __future__ import annotations

import gc
from pathlib import Path
from typing import Any

import pytest

from conftest import CORPUS
from mcsynth.errors import Loc, SpecError
from mcsynth.formats.gr1c import parse_gr1c
from mcsynth.formats.gr1c_fast_reader import fast_parse
from mcsynth.formats.gr1c_syntax import contract_name
from mcsynth.formats.load import load_module
from mcsynth.logic.ast import Const, Name, Op, walk
from mcsynth.logic.spec import Clause, Module
from test_gr1c_fast import assert_same, careful, takes

GRID_WORLDS = [p for p in sorted((CORPUS / "gr1c").glob("*gridworld*.spc"))
               if "dreach" not in p.name]


def _rebuilt(n: Any) -> Any:
    """The node (or Loc, or Clause) as its constructor builds it."""
    if isinstance(n, Loc):
        return Loc(n.file, n.line, n.col, n.source_line)
    if isinstance(n, Name):
        return Name(n.name, n.primed, n.loc)
    if isinstance(n, Const):
        return Const(n.value, n.loc)
    if isinstance(n, Op):
        return Op(n.op, n.args, n.loc)
    assert isinstance(n, Clause)
    return Clause(n.formula, n.loc, n.name)


def _objects(m: Module) -> list[Any]:
    c = m.contracts[0]
    out: list[Any] = []
    for side in (c.assumptions, c.guarantees):
        for _, cl in side.clauses():
            out += [cl, cl.loc]
            for n in walk(cl.formula):
                out += [n, n.loc]
    return [x for x in out if x is not None]


@pytest.mark.skipif(not GRID_WORLDS, reason="peer corpus not present")
@pytest.mark.parametrize("path", GRID_WORLDS, ids=lambda p: p.name)
def test_fast_nodes_locs_and_clauses_are_the_constructors(path: Path) -> None:
    text = path.read_text()
    m = fast_parse(text, str(path))
    objs = _objects(m)
    assert len(objs) > 100
    for x in objs:
        # the same fields, and nothing else in the instance dict (Op's
        # cached hash aside, which the constructor does not write either)
        assert vars(x) == vars(_rebuilt(x)), x
        assert type(x) is type(_rebuilt(x))


def test_fast_parse_leaves_no_cycle_for_the_collector() -> None:
    text = "ENV: x;\nSYS: y [0,3];\nSYSINIT: y = 0 & !x;\nSYSTRANS: [](x -> (y' = 1 | y' = 2));\n"
    was = gc.isenabled()
    gc.disable()
    try:
        gc.collect()
        m = fast_parse(text, "c.spc")
        assert gc.collect() == 0
        assert m.contracts[0].name == "c"
    finally:
        if was:
            gc.enable()


# ---------------------------------------------------------------- scan items

_BASE = "ENV: x;\nSYS: y [0,3] b;\n"


@pytest.mark.parametrize("body", [
    "SYSINIT: b\n& !x;",                                  # an operator glued over a line break
    "SYSINIT: b &\n  (!x);",
    "SYSINIT: ( y = 2 ) | (\ty\n= 3 );",                  # blanks inside a parenthesized atom
    "SYSTRANS: [](y' =\n 1 | x ' -> b');",               # a prime after blanks, an atom over lines
    "SYSTRANS: [](!!(!y'>=2) | !y' < 1 | (!!b'));",
    "SYSTRANS: [](y'<=3&y'>0|x<->b);",
    "SYSGOAL: []<>(y = 9) & []<>(y != 7) & []<>!(b);",     # decoded outside the domain
    "ENVTRANS: [](x' <-> y = 1);",
])
def test_glued_and_spaced_words_read_as_the_careful_path(body: str) -> None:
    text = _BASE + body + "\n"
    assert assert_same(text)[0] == "ok"
    assert takes(text)


# ---------------------------------------------------------------- typing and GR(1) rules

# what build_contract rejects: the fast path declines, the message is the careful one
REJECTED = [
    ("SYSINIT: y;", "expected a Boolean formula, got an integer"),  # an integer alone
    ("SYSTRANS: [](b | y');", 'operator "|" needs Boolean operands'),
    ("SYSINIT: b';", "next value b' in an init clause"),
    ("SYSGOAL: []<>(y' = 1);", "next value y' in a justice clause"),
    ("ENVINIT: b;", 'an initial assumption may only mention inputs; "b" is an output'),
    ("ENVTRANS: [](x -> b');", 'cannot constrain the next value of output "b"'),
    ("ENVGOAL: []<>(x');", "next value x' in a justice clause"),
]


@pytest.mark.parametrize("body,words", REJECTED, ids=[r[0] for r in REJECTED])
def test_what_build_contract_rejects_is_declined_with_its_message(body: str, words: str) -> None:
    text = _BASE + body + "\n"
    assert not takes(text)
    got = assert_same(text)
    assert got[0] == "error" and words in got[1]
    with pytest.raises(SpecError) as e:
        parse_gr1c(text, "spec.spc")
    want = careful_error(text)
    assert (e.value.message, e.value.loc) == want


def careful_error(text: str) -> tuple[str, Loc | None]:
    try:
        careful(text, "spec.spc")
    except SpecError as e:
        return e.message, e.loc
    raise AssertionError("the careful path accepted it")


def test_broken_specs_keep_their_exact_messages() -> None:
    cases = {
        _BASE + "SYSINIT: y = ;\n":
            ('gr1c compares a variable with a number only ("y = 3"); found ";"', 3, 14),
        _BASE + "SYSTRANS: [](b -> );\n": ('expected a formula, found ")"', 3, 19),
        _BASE + "SYSINIT: z;\n":
            ('undeclared variable "z", the declared variables are: b, x, y', 3, 10),
        _BASE + "SYSGOAL: <>b;\n":
            ("SYSGOAL uses <> (eventually): this is a reachability game for gr1c's `rg` tool, "
             "not a GR(1) specification; write []<> for a GR(1) goal", 3, 10),
        "SYS: y [1,3];\n":
            ("lower bound of y must be 0 in gr1c, got [1,3] (write [0,2] and shift the values)",
             1, 9),
    }
    for text, (message, line, col) in cases.items():
        try:
            parse_gr1c(text, "spec.spc")
        except SpecError as e:
            got = (e.message, e.loc.line if e.loc else None, e.loc.col if e.loc else None)
        else:
            got = ("accepted", 0, 0)
        assert got == (message, line, col), text
        assert got == (careful_error(text)[0], line, col)
    # gr1c reads a literal outside the domain as a constant comparison, on both paths
    text = _BASE + "SYSINIT: y = 5;\n"
    assert takes(text) and assert_same(text)[0] == "ok"
    assert parse_gr1c(text).contracts[0].guarantees.init[0].formula == Const(False)


# ---------------------------------------------------------------- files

def test_load_module_says_what_it_said(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="no such file"):
        load_module(tmp_path / "missing.spc")
    d = tmp_path / "d.spc"
    d.mkdir()
    with pytest.raises(SpecError, match="it is a directory"):
        load_module(d)
    with pytest.raises(SpecError, match="cannot tell the format of"):
        load_module(tmp_path / "x.txt")
    f = tmp_path / "door.spc"
    f.write_text("ENV: a;\nSYS: b;\nSYSTRANS: [](a -> b');\n")
    m = load_module(str(f))
    assert m.contracts[0].name == "door" and m.filename == str(f)
    assert m.contracts[0].guarantees.safety[0].loc == Loc(str(f), 3, 13)   # the "(" after "[]"


@pytest.mark.parametrize("name", [
    "a.spc", "dir/a.b.spc", "/x/y/.hidden", "/x/.h.spc", "foo.", "a/", "a/.", "a/..", "",
    ".", "..", "<string>", "x/9lives.spc", "a//b.spc", "./c.spc", "we ird.spc", "t.", ".a.",
])
def test_contract_name_is_the_path_stem_rule(name: str) -> None:
    import re
    stem = Path(name).stem if name and not name.startswith("<") else "spec"
    want = re.sub(r"[^A-Za-z0-9_]", "_", stem) or "spec"
    want = want if not want[0].isdigit() else "c_" + want
    assert contract_name(name) == want
