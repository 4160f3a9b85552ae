"""Identifier sanitizing and literal escaping for generated ROS code.

Everything a scenario names (robots, targets, variables) reaches generated
C++, Python, XML and CMake only through this module, so that a hostile name
such as ``r1"; system("x"); //`` can never become code: identifiers are
reduced to ``[A-Za-z_][A-Za-z0-9_]*`` (with keywords and collisions avoided),
text for comments loses everything that could end a comment, and strings are
emitted as fully escaped literals (ASCII only, octal/hex escapes for the rest).
"""

from __future__ import annotations

import re

__all__ = [
    "c_identifier",
    "unique_identifiers",
    "c_string",
    "py_string",
    "comment_text",
    "xml_text",
    "ros_name",
    "CPP_KEYWORDS",
]

CPP_KEYWORDS = frozenset("""
alignas alignof and and_eq asm auto bitand bitor bool break case catch char char8_t char16_t
char32_t class compl concept const consteval constexpr constinit const_cast continue co_await
co_return co_yield decltype default delete do double dynamic_cast else enum explicit export
extern false float for friend goto if inline int long mutable namespace new noexcept not not_eq
nullptr operator or or_eq private protected public register reinterpret_cast requires return
short signed sizeof static static_assert static_cast struct switch template this thread_local
throw true try typedef typeid typename union unsigned using virtual void volatile wchar_t while
xor xor_eq
False None True as assert async await def del elif except finally from global import in is
lambda nonlocal pass raise with yield print exec
""".split())

_BAD = re.compile(r"[^A-Za-z0-9_]+")


def c_identifier(name: str, prefix: str = "id") -> str:
    """A C/C++/Python identifier derived from ``name``.

    Runs of other characters become one ``_``; a leading digit, an empty
    result, a reserved-looking ``_X``/``__`` start or a keyword gets
    ``prefix`` + ``_`` in front.  Deterministic, so regenerating is stable.
    """
    ident = _BAD.sub("_", name).strip("_")
    if (not ident or ident[0].isdigit() or ident in CPP_KEYWORDS
            or ident.startswith("_")):
        ident = f"{prefix}_{ident}" if ident else prefix
    # identifiers with a double underscore are reserved in C++
    ident = re.sub(r"__+", "_", ident)
    return ident


def unique_identifiers(names: list[str] | tuple[str, ...], prefix: str = "id") -> list[str]:
    """:func:`c_identifier` of each name, made pairwise distinct by a numeric suffix."""
    seen: set[str] = set()
    out: list[str] = []
    for n in names:
        base = c_identifier(n, prefix)
        ident, k = base, 2
        while ident in seen:
            ident = f"{base}_{k}"
            k += 1
        seen.add(ident)
        out.append(ident)
    return out


def c_string(text: str) -> str:
    """A C++ string literal (with quotes) whose value is the UTF-8 of ``text``.

    Every byte outside printable ASCII, and the quote, backslash and ``?``
    (trigraphs), is written as a three-digit octal escape, so the literal
    can neither end early nor continue a line.
    """
    out = ['"']
    for b in text.encode("utf-8"):
        ch = chr(b)
        if 0x20 <= b < 0x7F and ch not in '"\\?':
            out.append(ch)
        else:
            out.append(f"\\{b:03o}")
    out.append('"')
    return "".join(out)


def py_string(text: str) -> str:
    """A Python string literal (ASCII only) whose value is ``text``."""
    return ascii(text)


def comment_text(text: str, limit: int = 80) -> str:
    """``text`` made safe inside any line comment or block comment (C++, Python, XML, CMake).

    Keeps letters, digits and a few harmless punctuation characters;
    everything else (newlines, ``*/``, ``--``, quotes, ``#``...) becomes ``_``.
    """
    safe = re.sub(r"[^A-Za-z0-9 _.,:+=()\[\]]", "_", text)[:limit]
    return safe


def xml_text(text: str) -> str:
    """``text`` escaped for XML character data and attribute values."""
    return (text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;").replace("'", "&apos;"))


def ros_name(name: str, prefix: str = "n") -> str:
    """A legal ROS graph resource name (``[a-zA-Z][a-zA-Z0-9_]*``) derived from ``name``."""
    ident = c_identifier(name, prefix)
    if not ident[0].isalpha():
        ident = f"{prefix}{ident}"
    return ident
