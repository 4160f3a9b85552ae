"""Strategies as JSON in gr1c's automaton layout (version 1), both ways.

The layout is gr1c's (``doc/formats.md``, ``gr1c -t json``): ``version`` 1,
``gr1c`` (producer), ``date``, ``extra``, ``ENV`` and ``SYS`` (ordered lists of
one-key objects ``{"x": "boolean"}`` or ``{"x": [lo, hi]}``) and ``nodes``: node
id (string) -> ``{"state", "mode", "rgrad", "initial", "trans"}``, the state
listing the values of ENV then SYS, Booleans as 0/1.  That is exactly the
:class:`~mcsynth.strategy.mealy.Mealy` IR, so TuLiP and gr1c users can load
our strategies and we can load theirs.

An *instance file* (:func:`encode_instance`) is the header alone, its
``mcsynth.meta.instance`` naming a template strategy file beside it: a
robot's machine when it is the shared machine of several robots cut to its
own start cells and targets (:mod:`mcsynth.strategy.instance`);
:func:`read_strategy` rebuilds it.

What gr1c cannot express goes into one extra top-level key, ``"mcsynth"``,
that gr1c's readers ignore: enum value names (an enum of n values is
declared ``[0, n-1]`` and stored by index) and free-form metadata.
A malformed file is a :class:`~mcsynth.errors.SpecError` naming the node and
field at fault (JSON syntax errors carry their line and column).
"""

from __future__ import annotations

import datetime as _dt
import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any, Sequence, Union

import numpy as np

from mcsynth import __version__
from mcsynth.errors import Loc, SpecError, read_source
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.strategy.mealy import Mealy

from mcsynth.formats._common import atomic_write

__all__ = ["mealy_to_json", "dumps_strategy", "encode_strategy", "encode_instance",
           "loads_strategy", "read_strategy",
           "write_strategy", "joined_slices", "format_rows", "word_table"]


def _domain_json(d: Domain) -> Any:
    if d.is_bool:
        return "boolean"
    return [d.lo, d.hi]


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (str, int, float, bool)) or x is None:
        return x
    try:
        return x.item()  # numpy scalars
    except AttributeError:
        return str(x)


def _header(m: Mealy, extra: str) -> dict[str, Any]:
    """Every top-level key of the gr1c automaton object but ``nodes``."""
    out: dict[str, Any] = {
        "version": 1,
        "gr1c": f"mcsynth {__version__}",
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "extra": extra,
        "ENV": [{v.name: _domain_json(v.domain)} for v in m.inputs],
        "SYS": [{v.name: _domain_json(v.domain)} for v in m.outputs],
    }
    enums = {v.name: list(v.domain.values) for v in m.variables if v.domain.is_enum}
    meta = _jsonable(m.meta) if m.meta else {}
    if enums or meta:
        out["mcsynth"] = {"enums": enums, "meta": meta}
    return out


def mealy_to_json(m: Mealy, extra: str = "") -> dict[str, Any]:
    """The gr1c automaton object of ``m`` (node ids are the node indices)."""
    initial = set(int(i) for i in m.initial)
    rgrad = m.rgrad
    nodes: dict[str, Any] = {}
    for i in range(m.n_nodes):
        nodes[str(i)] = {
            "state": [int(x) for x in m.state[i]],
            "mode": int(m.mode[i]),
            "rgrad": int(rgrad[i]) if rgrad is not None else -1,
            "initial": i in initial,
            "trans": [int(j) for j in m.successors(i)],
        }
    out = _header(m, extra)
    mc = out.pop("mcsynth", None)
    out["nodes"] = nodes
    if mc is not None:
        out["mcsynth"] = mc
    return out


def dumps_strategy(m: Mealy, extra: str = "") -> str:
    """JSON text of ``m`` (gr1c layout); one node per line keeps diffs readable.

    Each node line is the text ``json.dumps`` gives the node's object; see
    :func:`encode_strategy` for how the lines are made.
    """
    return encode_strategy(m, extra).decode("ascii")


# 8 (or 16) bytes a cell: numpy moves such items as machine words, odd sizes byte by byte
_CELL = 8


def encode_strategy(m: Mealy, extra: str = "") -> bytes | bytearray:
    """The bytes of :func:`dumps_strategy` (ASCII: JSON escapes the rest), for a file.

    The lines are not made one by one (robots on large maps have 10^5-10^6
    nodes and 10^6-10^7 transitions): the file is laid out as one array of
    fixed-width cells of NUL-padded text.  The header comes first, then per
    node one *head* of ``k`` cells (the line up to ``"trans": [``, after
    the ``]},\\n`` that closes the previous line) and one cell per
    successor (its number right-aligned, then ``, ``, which the node's last
    successor lacks), then the closing text.  The heads are one byte matrix
    filled column by column, the successor cells are rows of a table of
    ``0..n-1`` gathered by the transition targets, and a boolean mask puts
    both in their places.  ``bytes.translate`` deletes every NUL in one pass
    (``replace`` would go NUL by NUL); the cells live in a bytearray, which
    translates in place of a copy to bytes (the result is a bytearray then).
    """
    head = (json.dumps(_header(m, extra), indent=1)[:-2] + ',\n "nodes": {\n').encode("ascii")
    n = m.n_nodes
    if n == 0:
        return head + b"\n }\n}\n"
    ptr = np.asarray(m.trans_ptr, dtype=np.int64)
    to = np.asarray(m.trans_to, dtype=np.int64)
    cells, cw = _successor_cells(to, n, ptr)
    unit = np.dtype((np.void, cw))
    heads = _heads(m, cw)
    k = heads.shape[1] // cw
    pre = _text_cells(head, cw)
    post = _text_cells(b"]}\n }\n}\n", cw)
    # cell order: the header, node i's k head cells and then its successors, the end
    lens = np.empty(2 * n, dtype=np.int64)
    lens[0::2] = k
    lens[1::2] = np.diff(ptr)
    is_head = np.repeat(np.tile(np.array([True, False]), n), lens)
    buf = bytearray((pre.shape[0] + is_head.shape[0] + post.shape[0]) * cw)
    out = np.frombuffer(buf, dtype=unit)
    body = out[pre.shape[0]:out.shape[0] - post.shape[0]]
    out[:pre.shape[0]] = pre.view(unit).reshape(-1)
    out[out.shape[0] - post.shape[0]:] = post.view(unit).reshape(-1)
    body[is_head] = heads.view(unit).reshape(-1)
    body[~is_head] = cells
    del out, body          # the buffer may not be resized while numpy views it
    return buf.translate(None, b"\0")


def _text_cells(text: bytes, cw: int) -> np.ndarray:
    """``text`` as rows of ``cw`` bytes (the last one NUL-padded)."""
    rows = np.zeros((-(-len(text) // cw), cw), dtype=np.uint8)
    rows.reshape(-1)[:len(text)] = np.frombuffer(text, dtype=np.uint8)
    return rows


def _successor_cells(to: np.ndarray, n: int, ptr: np.ndarray) -> tuple[np.ndarray, int]:
    """One cell per transition (``"  12, "``-like, NUL-padded; bare after a node's last)."""
    if to.size == 0:
        return np.zeros(0, dtype=np.dtype((np.void, _CELL))), _CELL
    lo, top = int(to.min()), int(to.max())
    gather = lo >= 0 and top < max(n, to.size)
    if gather:
        # node ids: rows of the digit table of 0..top, gathered by the targets below
        rows, nd = _small_digits(top)
        digits = rows[:top + 1, rows.shape[1] - int(nd[top]):]
    else:
        digits = _digit_matrix(to)[0]
    cw = -(-(digits.shape[1] + 2) // _CELL) * _CELL
    table = np.zeros((digits.shape[0], cw), dtype=np.uint8)
    table[:, cw - 2 - digits.shape[1]:cw - 2] = digits
    table[:, cw - 2] = ord(",")
    table[:, cw - 1] = ord(" ")
    unit = np.dtype((np.void, cw))
    cells = table.view(unit).reshape(-1)
    if gather:
        cells = cells[to]
    last = ptr[1:][ptr[1:] > ptr[:-1]] - 1
    ends = table[to[last]] if gather else table[last]
    ends[:, cw - 2:] = 0
    cells[last] = ends.view(unit).reshape(-1)
    return cells, cw


def _heads(m: Mealy, cw: int) -> np.ndarray:
    """Each node's line up to ``"trans": [`` (after ``]},\\n``, but on the first),
    NUL-padded to a multiple of ``cw`` bytes."""
    n, k = m.n_nodes, len(m.variables)
    state = np.asarray(m.state, dtype=np.int64).reshape(n, k)
    rgrad = (np.asarray(m.rgrad, dtype=np.int64) if m.rgrad is not None
             else np.full(n, -1, dtype=np.int64))
    flag = np.zeros(n, dtype=np.intp)
    flag[np.asarray(m.initial, dtype=np.int64)] = 1
    # the state values, each followed by ", " (not the last): every column as wide as
    # the widest, since a NUL more or less is deleted anyway
    sd = _digit_matrix(state.reshape(-1))[0] if k else np.zeros((0, 0), dtype=np.uint8)
    sw = sd.shape[1] + 2
    values = np.zeros((n, k, sw), dtype=np.uint8)
    values[:, :, :-2] = sd.reshape(n, k, sw - 2)
    values[:, :, -2:] = np.frombuffer(b", ", dtype=np.uint8)
    parts: list[bytes | np.ndarray] = [
        b']},\n  "', _digit_matrix(np.arange(n, dtype=np.int64))[0], b'": {"state": [',
        values.reshape(n, k * sw)[:, :max(k * sw - 2, 0)], b'], "mode": ',
        _digit_matrix(np.asarray(m.mode, dtype=np.int64))[0], b', "rgrad": ',
        _digit_matrix(rgrad)[0], b', "initial": ',
        np.frombuffer(b"false\0true", dtype=np.uint8).reshape(2, 5)[flag], b', "trans": [']
    blocks: list[np.ndarray] = [np.frombuffer(p, dtype=np.uint8)[None, :]
                                if isinstance(p, bytes) else p for p in parts]
    width = sum(b.shape[1] for b in blocks)
    out = np.zeros((n, -(-width // cw) * cw), dtype=np.uint8)
    col = 0
    for b in blocks:
        out[:, col:col + b.shape[1]] = b
        col += b.shape[1]
    out[0, :4] = 0                         # the first line closes no line before it
    return out


def _digits(values: np.ndarray) -> np.ndarray:
    """Characters of ``str(x)`` for each int64 ``x`` (sign included)."""
    a = np.abs(values)
    out = np.ones(values.shape[0], dtype=np.int64) + (values < 0)
    bound = 10
    top = int(a.max(initial=0))
    while bound <= top:
        out += a >= bound
        bound *= 10
    return out


# the digit rows of 0..N-1, kept for the next call: node ids repeat across a
# strategy's transitions and across the strategies written together
_SMALL: list[tuple[np.ndarray, np.ndarray]] = []


def _small_digits(top: int) -> tuple[np.ndarray, np.ndarray]:
    if not _SMALL or _SMALL[0][0].shape[0] <= top:
        _SMALL[:] = [_digit_matrix(np.arange(max(top + 1, 1024), dtype=np.int64), table=False)]
    return _SMALL[0]


def _digit_matrix(v: np.ndarray, table: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Each int64 of ``v`` as a row of ASCII bytes, right-aligned, padded with NUL bytes.

    Returns the rows and each number's length.  The text of the numbers is
    the rows' bytes with the NULs dropped (``bytes.replace``, in C).
    """
    if table and v.shape[0] >= 4096:
        lo, top = int(v.min()), int(v.max())
        if lo >= 0 and top < v.shape[0]:
            # many small non-negative numbers: gather the rows of a table of 0..top
            rows, nd = _small_digits(top)
            width = int(nd[:top + 1].max())
            # np.take of whole rows of a contiguous table: 10x a fancy index with a slice
            sub = np.ascontiguousarray(rows[:top + 1, rows.shape[1] - width:])
            return np.take(sub, v, axis=0), np.take(nd, v)
    nd = _digits(v)
    width = int(nd.max(initial=1))
    rows = np.empty((v.shape[0], width), dtype=np.uint8)
    q = np.abs(v)
    if width <= 9:
        q = q.astype(np.uint32)            # 32-bit division is the cheaper one
    for p in range(width):
        rows[:, width - 1 - p] = ord("0") + q % 10
        q //= 10
    rows[np.arange(width)[None, :] < (width - nd)[:, None]] = 0
    neg = np.nonzero(v < 0)[0]
    rows[neg, width - nd[neg]] = ord("-")
    return rows, nd


Part = Union[str, np.ndarray, tuple[np.ndarray, np.ndarray]]


def word_table(words: Sequence[str]) -> np.ndarray:
    """The UTF-8 bytes of ``words`` as the NUL-padded rows of one matrix (for :func:`format_rows`)."""
    data = [w.encode("utf-8") for w in words]
    table = np.zeros((len(data), max((len(d) for d in data), default=0)), dtype=np.uint8)
    for i, d in enumerate(data):
        table[i, :len(d)] = np.frombuffer(d, dtype=np.uint8)
    return table


def format_rows(parts: Sequence[Part]) -> str:
    """One line per row: the literal ``str`` parts, the int columns' numbers and words, in order.

    ``format_rows(["  n", src, " -> n", dst, ";\\n"])`` is
    ``"".join(f"  n{a} -> n{b};\\n" for a, b in zip(src, dst))``, built by
    numpy: every part is a block of columns of one byte matrix (numbers
    right-aligned, NUL-padded), read row by row with the NULs dropped.  A
    part ``(table, codes)`` puts row ``codes[i]`` of a :func:`word_table`
    in row ``i``.  No part may hold a NUL character.
    """
    n = 1
    for p in parts:
        if isinstance(p, tuple):
            n = p[1].shape[0]
            break
        if not isinstance(p, str):
            n = np.asarray(p).shape[0]
            break
    if n == 0:
        return ""
    blocks: list[np.ndarray] = []
    for p in parts:
        if isinstance(p, str):
            lit = np.frombuffer(p.encode("utf-8"), dtype=np.uint8)
            blocks.append(np.broadcast_to(lit, (n, lit.shape[0])))
        elif isinstance(p, tuple):
            blocks.append(np.take(p[0], np.asarray(p[1], dtype=np.intp), axis=0))
        else:
            blocks.append(_digit_matrix(np.asarray(p, dtype=np.int64))[0])
    return np.concatenate(blocks, axis=1).tobytes().translate(None, b"\0").decode("utf-8")


def joined_slices(values: np.ndarray, ptr: np.ndarray) -> list[str]:
    """``", ".join(map(str, values[ptr[i]:ptr[i + 1]]))`` for every ``i``, quickly.

    The whole array is printed once, by numpy (:func:`format_rows`: each
    number and its ``", "``); the digit counts give every number's offset
    in that text, and each segment is one slice of it.
    """
    if values.shape[0] == 0:
        return [""] * max(ptr.shape[0] - 1, 0)
    v = np.asarray(values, dtype=np.int64)
    digits, nd = _digit_matrix(v)
    sep = np.broadcast_to(np.frombuffer(b", ", dtype=np.uint8), (v.shape[0], 2))
    text = np.concatenate([digits, sep], axis=1).tobytes().translate(None, b"\0").decode("ascii")
    start = np.zeros(v.shape[0] + 1, dtype=np.int64)
    np.cumsum(nd + 2, out=start[1:])
    lo = start[ptr[:-1]]
    hi = np.maximum(start[ptr[1:]] - 2, lo)   # an empty segment: ""
    return [text[a:b] for a, b in zip(lo.tolist(), hi.tolist())]


def write_strategy(m: Mealy, path: str | Path, extra: str = "") -> None:
    """Write ``m`` as gr1c JSON, atomically."""
    atomic_write(path, dumps_strategy(m, extra))


def read_strategy(path: str | Path, variables: Sequence[Variable] | None = None, *,
                  cut: bool = True) -> Mealy:
    """Read a gr1c automaton JSON file (see :func:`loads_strategy`), or an instance file.

    An instance file (:func:`encode_instance`) has no ``nodes``: the machine is
    its template's (the file it names, in the same folder) cut to the
    robot's start cells and targets, its variables renamed
    (:func:`mcsynth.strategy.instance.from_record`).  With ``cut=False`` it
    is the template renamed, not cut (:func:`~mcsynth.strategy.instance.shared_view`:
    what code generation shares between robots).
    """
    p = Path(path)
    text = read_source(p, "strategy")
    rec = _instance_of(text)
    if rec is None:
        return loads_strategy(text, str(p), variables)
    from mcsynth.strategy.instance import from_record, shared_view
    _check_record(rec, str(p))
    tfile = p.parent / f"{rec['template']}.json"
    if not tfile.is_file():
        raise _err(str(p), f'its template "{tfile.name}" is missing from {p.parent}')
    obj = json.loads(text)
    template = _read_template(tfile)
    old, _new = rec["rename"]
    names = [v.name for v in template.inputs]
    if f"position{old}" not in names or f"target{old}" not in names:
        raise _err(str(p), f'its template "{tfile.name}" has no inputs position{old} and '
                   f'target{old} to instantiate')
    if not cut:
        return shared_view(template, rec)
    m = from_record(template, rec)
    got = m.inputs + m.outputs
    declared = [next(iter(d)) for d in obj.get("ENV", []) + obj.get("SYS", []) if isinstance(d, dict)]
    if declared and declared != [v.name for v in got]:
        raise _err(str(p), "its variables " + ", ".join(declared) + " are not those of its "
                   "template renamed: " + ", ".join(v.name for v in got))
    meta = obj.get("mcsynth", {}).get("meta", {})
    m = replace(m, meta=dict(meta) if isinstance(meta, dict) else dict(m.meta))
    if variables is None:
        return m
    want = list(variables)
    if [(v.name, v.owner, v.domain.size, v.domain.lo if v.domain.is_int else 0) for v in want] \
            != [(v.name, v.owner, v.domain.size, v.domain.lo if v.domain.is_int else 0)
                for v in got]:
        raise _err(str(p), "its variables " + ", ".join(v.name for v in got)
                   + " do not match the spec's " + ", ".join(v.name for v in want))
    return replace(m, inputs=tuple(v for v in want if v.owner == "env"),
                   outputs=tuple(v for v in want if v.owner == "sys"))


def _read_template(path: Path) -> Mealy:
    """A template file, read once per file version (the robots of a design share it)."""
    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    hit = _TEMPLATES.get(key)
    if hit is None:
        _TEMPLATES.clear()          # one template at a time: they are large
        hit = _TEMPLATES[key] = read_strategy(path)
    return hit


_TEMPLATES: dict[tuple[str, int, int], Mealy] = {}

_INSTANCE_KEY = re.compile(rb'"instance"\s*:')


def _instance_of(text: str) -> dict[str, Any] | None:
    """The instance record of an instance file, or None for a full strategy.

    Only a short text is parsed: a full strategy (which has ``nodes``) is
    left to :func:`loads_strategy`.
    """
    if len(text) > 1 << 20 or not _INSTANCE_KEY.search(text.encode("utf-8", "replace")):
        return None
    try:
        obj = json.loads(text)
    except json.JSONDecodeError:
        return None
    if not isinstance(obj, dict) or "nodes" in obj:
        return None
    ext = obj.get("mcsynth")
    meta = ext.get("meta") if isinstance(ext, dict) else None
    rec = meta.get("instance") if isinstance(meta, dict) else None
    if not isinstance(rec, dict):
        return None
    return rec


def _check_record(rec: dict[str, Any], filename: str) -> None:
    """An instance record names a template file beside it, a renaming and cell lists."""
    def cells(x: Any) -> bool:
        return isinstance(x, list) and all(isinstance(c, int) and not isinstance(c, bool)
                                           and 0 <= c for c in x)
    t, ren = rec.get("template"), rec.get("rename")
    if not (isinstance(t, str) and re.fullmatch(r"[A-Za-z0-9_.-]+", t) and not t.startswith(".")):
        raise _err(filename, 'instance: "template" must be the name of a strategy file beside it')
    if not (isinstance(ren, list) and len(ren) == 2 and all(isinstance(x, str) and x for x in ren)):
        raise _err(filename, 'instance: "rename" must be [old suffix, new suffix]')
    for k in ("position", "targets"):
        if not cells(rec.get(k)):
            raise _err(filename, f'instance: "{k}" must be a list of cell numbers')


def encode_instance(m: Mealy, extra: str = "") -> bytes:
    """An instance file of ``m``: its variables and meta, whose ``instance`` names the template.

    ``m.meta["instance"]`` is :func:`mcsynth.strategy.instance.instance_record`;
    :func:`read_strategy` rebuilds ``m`` from the template file beside it.
    """
    if not isinstance(m.meta.get("instance"), dict):
        raise ValueError("the machine is not an instance of a template (no meta 'instance')")
    return (json.dumps(_header(m, extra), indent=1) + "\n").encode("ascii")


def _err(filename: str, msg: str) -> SpecError:
    # located later by :func:`_locate`, which has the text
    return SpecError(f"malformed strategy: {msg}")


_NODE_MSG = re.compile(r"node (.+?)(?:: | must | has )")


def _locate(text: str, filename: str, msg: str) -> Loc:
    """The position of the JSON key an error of :func:`_err` is about (else 1:1)."""
    body = msg.removeprefix("malformed strategy: ")
    start = 0
    m = _NODE_MSG.match(body)
    if m:
        nodes = re.search(r'"nodes"\s*:', text)
        start = nodes.end() if nodes else 0
        key = m.group(1)
    elif body.startswith(("ENV", '"ENV"')):
        key = "ENV"
    elif body.startswith(("SYS", '"SYS"')):
        key = "SYS"
    elif body.startswith('"nodes"'):
        key = "nodes"
    else:
        key = ""
    hit = re.compile(re.escape(json.dumps(key)) + r"\s*:").search(text, start) if key else None
    pos = hit.start() if hit else 0
    line = text.count("\n", 0, pos) + 1
    line_start = text.rfind("\n", 0, pos) + 1
    end = text.find("\n", pos)
    return Loc(filename, line, pos - line_start + 1, text[line_start:end if end >= 0 else None])


def _parse_decls(obj: Any, side: str, filename: str, enums: dict[str, Any]) -> list[Variable]:
    if not isinstance(obj, list):
        raise _err(filename, f'"{side}" must be a list of {{"name": domain}} objects')
    out: list[Variable] = []
    for i, item in enumerate(obj):
        if not isinstance(item, dict) or len(item) != 1:
            raise _err(filename, f'{side}[{i}] must be a one-key object like {{"x": "boolean"}}')
        (name, dom), = item.items()
        d: Domain
        if dom == "boolean":
            d = BOOL
        elif (isinstance(dom, list) and len(dom) == 2
              and all(isinstance(x, int) and not isinstance(x, bool) for x in dom)
              and dom[0] <= dom[1]):
            if name in enums:
                vals = enums[name]
                if not (isinstance(vals, list) and len(vals) == dom[1] - dom[0] + 1
                        and all(isinstance(x, str) for x in vals)):
                    raise _err(filename, f'the enum values of "{name}" do not fit {dom}')
                d = Domain.enum(vals)
            else:
                d = Domain.int_range(dom[0], dom[1])
        else:
            raise _err(filename, f'{side}[{i}] ("{name}"): domain must be "boolean" or '
                       f'[lo, hi], got {json.dumps(dom)}')
        out.append(Variable(str(name), d, "env" if side == "ENV" else "sys"))
    return out


def loads_strategy(text: str, filename: str = "<string>",
                   variables: Sequence[Variable] | None = None) -> Mealy:
    """Parse gr1c automaton JSON into a :class:`Mealy`.

    ``variables`` (inputs then outputs of a spec), if given, must match the
    file's ENV and SYS names in order and size; the Mealy then carries the
    spec's own variables (with their enum names).
    """
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        lines = text.splitlines()
        src = lines[e.lineno - 1] if 0 < e.lineno <= len(lines) else None
        raise SpecError(f"malformed strategy JSON: {e.msg}",
                        Loc(filename, e.lineno, e.colno, src)) from None
    except RecursionError:
        raise SpecError("malformed strategy JSON: arrays or objects nested too deeply",
                        Loc(filename, 1, 1, text.split("\n", 1)[0])) from None
    try:
        return _from_json(obj, filename, variables)
    except SpecError as e:
        if e.loc is not None:
            raise
        raise SpecError(e.message, _locate(text, filename, e.message)) from None


def _from_json(obj: Any, filename: str, variables: Sequence[Variable] | None) -> Mealy:
    if not isinstance(obj, dict):
        raise _err(filename, "the top level must be a JSON object")
    for k in ("ENV", "SYS", "nodes"):
        if k not in obj:
            raise _err(filename, f'missing key "{k}"')
    if obj.get("version", 1) != 1:
        raise _err(filename, f"unsupported version {obj.get('version')!r} (expected 1)")
    ext_raw = obj.get("mcsynth")
    ext: dict[str, Any] = ext_raw if isinstance(ext_raw, dict) else {}
    enums_raw = ext.get("enums")
    enums: dict[str, Any] = enums_raw if isinstance(enums_raw, dict) else {}
    inputs = _parse_decls(obj["ENV"], "ENV", filename, enums)
    outputs = _parse_decls(obj["SYS"], "SYS", filename, enums)
    if variables is not None:
        want = list(variables)
        got = inputs + outputs
        if [(v.name, v.owner) for v in want] != [(v.name, v.owner) for v in got]:
            raise _err(filename, "its variables " + ", ".join(v.name for v in got)
                       + " do not match the spec's " + ", ".join(v.name for v in want))
        for a, b in zip(want, got):
            if a.domain.size != b.domain.size:
                raise _err(filename, f'"{a.name}" has domain {b.domain} in the strategy '
                           f'but {a.domain} in the spec')
        # gr1c numbers integers from 0: shift into the spec's own range
        shift = [a.domain.lo - b.domain.lo if a.domain.is_int else 0 for a, b in zip(want, got)]
        inputs = [v for v in want if v.owner == "env"]
        outputs = [v for v in want if v.owner == "sys"]
    else:
        shift = [0] * (len(inputs) + len(outputs))
    nodes = obj["nodes"]
    if not isinstance(nodes, dict):
        raise _err(filename, '"nodes" must be an object from node id to node')
    ids = list(nodes)
    allvars = inputs + outputs
    meta: dict[str, Any] = {"node_ids": ids}
    if isinstance(ext.get("meta"), dict):
        meta.update(ext["meta"])
    for k in ("gr1c", "date", "extra"):
        if k in obj:
            meta[k] = obj[k]
    try:
        fast = _fast_nodes(ids, nodes, allvars, shift)
    except OverflowError:
        fast = None         # a number past 64 bits: the node-by-node reader names it
    if fast is not None:
        state_a, mode_a, init_a, ptr_a, to_a, rg_a = fast
        return Mealy(tuple(inputs), tuple(outputs), state_a, mode_a, init_a, ptr_a, to_a,
                     rg_a, meta)
    index = {nid: i for i, nid in enumerate(ids)}
    states: list[list[int]] = []
    modes: list[int] = []
    initial: list[int] = []
    succ: list[list[int]] = []
    rgrad: list[int] = []
    for nid in ids:
        node = nodes[nid]
        where = f"node {nid}"
        if not isinstance(node, dict):
            raise _err(filename, f"{where} must be an object")
        for k in ("state", "trans"):
            if k not in node:
                raise _err(filename, f'{where} has no "{k}"')
        state = node["state"]
        if not isinstance(state, list) or len(state) != len(allvars):
            raise _err(filename, f"{where}: state must list {len(allvars)} values "
                       f"(ENV then SYS), got {json.dumps(state)}")
        row = []
        for v, x, sh in zip(allvars, state, shift):
            if isinstance(x, bool):
                x = int(x)
            if not isinstance(x, int):
                raise _err(filename, f"{where}: value {json.dumps(x)} of {v.name} is not an "
                           f"integer")
            code = x + sh
            if not v.domain.lo <= code <= v.domain.hi:
                raise _err(filename, f"{where}: value {x} of {v.name} is outside {v.domain}")
            row.append(code)
        states.append(row)
        mode = node.get("mode", 0)
        rg = node.get("rgrad", -1)
        if not isinstance(mode, int) or not isinstance(rg, int):
            raise _err(filename, f"{where}: mode and rgrad must be integers")
        if not (-2**63 <= mode < 2**63 and -2**63 <= rg < 2**63):
            raise _err(filename, f"{where}: mode and rgrad must fit in 64 bits")
        modes.append(mode)
        rgrad.append(rg)
        init = node.get("initial", False)
        if not isinstance(init, bool):
            raise _err(filename, f'{where}: "initial" must be true or false')
        if init:
            initial.append(index[nid])
        trans = node["trans"]
        if not isinstance(trans, list):
            raise _err(filename, f'{where}: "trans" must be a list of node ids')
        out = []
        for t in trans:
            key = str(t)
            if key not in index:
                raise _err(filename, f"{where}: transition to unknown node {json.dumps(t)}")
            out.append(index[key])
        succ.append(out)
    return Mealy.from_lists(tuple(inputs), tuple(outputs), states, modes, initial, succ,
                            rgrad, meta)


def _fast_nodes(ids: list[str], nodes: dict[str, Any], allvars: Sequence[Variable],
                shift: Sequence[int]) -> tuple[np.ndarray, ...] | None:
    """The node arrays of a well-formed file in one vectorized pass, or None.

    None sends the caller to the node-by-node reader, which names the node
    and field at fault; a file that passes here would pass there too.
    """
    vals = list(nodes.values())
    n, k = len(vals), len(allvars)
    if not all(type(v) is dict and "state" in v and "trans" in v for v in vals):
        return None
    try:
        state = np.array([v["state"] for v in vals], dtype=object)
    except ValueError:
        return None
    if state.shape != (n, k) or not all(type(x) is int or type(x) is bool
                                        for x in state.ravel().tolist()):
        return None
    codes = state.astype(np.int64) + np.asarray(shift, dtype=np.int64)
    lo = np.array([v.domain.lo for v in allvars], dtype=np.int64)
    hi = np.array([v.domain.hi for v in allvars], dtype=np.int64)
    if n and ((codes < lo) | (codes > hi)).any():
        return None
    modes = [v.get("mode", 0) for v in vals]
    rgrad = [v.get("rgrad", -1) for v in vals]
    init = [v.get("initial", False) for v in vals]
    trans = [v["trans"] for v in vals]
    if not (all(type(x) is int for x in modes) and all(type(x) is int for x in rgrad)
            and all(type(x) is bool for x in init) and all(type(t) is list for t in trans)):
        return None
    deg = np.fromiter((len(t) for t in trans), dtype=np.int64, count=n)
    flat = [x for t in trans for x in t]
    if ids == [str(i) for i in range(n)] and all(type(x) is int for x in flat):
        to = np.asarray(flat, dtype=np.int64)
        if to.size and (to.min() < 0 or to.max() >= n):
            return None
    else:
        index = {nid: i for i, nid in enumerate(ids)}
        got = [index.get(str(x), -1) for x in flat]
        to = np.asarray(got, dtype=np.int64)
        if to.size and to.min() < 0:
            return None
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(deg, out=ptr[1:])
    return (codes.reshape(n, k), np.asarray(modes, dtype=np.int64),
            np.flatnonzero(np.asarray(init, dtype=bool)).astype(np.int64), ptr, to,
            np.asarray(rgrad, dtype=np.int64))
