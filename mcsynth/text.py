"""Free text (scenario names, descriptions, file names) made safe for generated files.

A scenario's ``name`` and ``description`` and the paths of its files are
data: they end up in line comments of ``.mcs``, ``.spc`` and slugs files,
in Markdown reports and in terminal output, and must never become syntax
there.  A newline in a comment would start a line of spec text (a name
``"x\\ncontract Pwn ..."`` would add a contract to ``system.mcs``); in
Markdown it would start a heading or a table row, and ``<`` a raw HTML
tag.  Identifiers (robots, targets, contracts, variables) are checked
where they are read and again by the writers (:func:`check_identifier`);
codegen's own sanitizers for C++, Python and XML live in
:mod:`mcsynth.codegen.names`.
"""

from __future__ import annotations

import re

__all__ = ["CONTROL_RE", "one_line", "comment_line", "markdown_text", "IDENT_RE",
           "check_identifier", "file_slug"]

#: an identifier of every text format mcsynth writes (.mcs, gr1c, slugs)
IDENT_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

# control characters and every code point that str.splitlines, editors or
# terminals treat as a line break or an escape (C0, DEL, C1, U+2028/2029)
CONTROL_RE = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def _escape_control(m: re.Match[str]) -> str:
    ch = m.group()
    return {"\n": "\\n", "\r": "\\r", "\t": "\\t"}.get(ch, f"\\x{ord(ch):02x}"
                                                         if ord(ch) < 0x100 else
                                                         f"\\u{ord(ch):04x}")


def one_line(text: str, limit: int | None = 200) -> str:
    """``text`` on one line: control characters and line breaks written as escapes.

    Cut to ``limit`` characters (with ``...``; ``None``: never) so that a
    huge name cannot blow up a header.  Printable text, unicode letters
    included, is kept.
    """
    out = CONTROL_RE.sub(_escape_control, text)
    if limit is not None and len(out) > limit:
        out = out[:max(limit - 3, 0)] + "..."
    return out


def comment_line(text: str, limit: int = 200) -> str:
    """``text`` safe inside a ``#`` or ``//`` line comment: :func:`one_line`.

    A line comment ends only at a line break, which :func:`one_line` never
    leaves; the formats mcsynth writes have no block comments.
    """
    return one_line(text, limit)


# characters that Markdown (CommonMark and GitHub's tables) reads as syntax
_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]()#+\-.!|~>])")


def markdown_text(text: str, limit: int | None = 200) -> str:
    """``text`` as literal inline Markdown: one line, syntax backslash-escaped, no HTML.

    ``<`` and ``&`` become entities (no raw HTML, no entity tricks), every
    other character Markdown could read as syntax (emphasis, links, code,
    headings, table pipes) gets a backslash.
    """
    s = one_line(text, limit)
    s = s.replace("&", "&amp;").replace("<", "&lt;")
    return _MD_SPECIAL.sub(r"\\\1", s)


def check_identifier(name: object, what: str) -> str:
    """``name`` if it is an identifier (:data:`IDENT_RE`), else ``ValueError``.

    The writers call this for every name they write unquoted, so that a
    contract or variable built in code with a hostile name is refused
    rather than written as syntax.
    """
    if not isinstance(name, str) or not IDENT_RE.match(name):
        raise ValueError(f"{what} {one_line(repr(name), 80)} is not an identifier "
                         "(letters, digits, _, not starting with a digit)")
    return name


def file_slug(text: str, limit: int = 100) -> str:
    """``text`` as one safe path component: ``[A-Za-z0-9._-]`` only, no leading dot.

    For file names made from free text (a scenario's name): no ``/`` or
    ``..`` can leave the folder, and the result fits any file system.
    """
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", text).lstrip(".")[:limit]
    return slug or "unnamed"
