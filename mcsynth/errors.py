"""Errors that mcsynth reports to its users.

Every error a user can cause is an :class:`McsynthError`; the CLI turns it
into one line (``file:line:col: message``), the offending source line and a
caret, and exit code 1.  Anything else escaping the library is a bug.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Loc", "McsynthError", "SpecError", "ScenarioError", "TimeoutExpired",
           "read_source", "decode_loc", "excerpt", "shorten", "McsynthWarning"]


# longest excerpt of a source line shown above a caret: a longer line is cut to a
# window around the caret, with "..." where text was left out, so an error on a
# 2 MB one-line file is still a short message
_CARET_WIDTH = 200
_ELLIPSIS = "..."


@dataclass(frozen=True, order=True)
class Loc:
    """A position in a source file: 1-based line and column."""

    file: str
    line: int
    col: int
    # the text of the source line, kept so an error can show it with a caret
    source_line: str | None = field(default=None, compare=False, repr=False)

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"


class McsynthError(Exception):
    """Base of every error caused by bad input or a failed precondition."""

    def __init__(self, message: str, loc: Loc | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.loc = loc

    def one_line(self) -> str:
        """``file:line:col: message`` (or just the message without a location)."""
        message = shorten(self.message)
        if self.loc is None:
            return message
        return f"{self.loc}: {message}"

    def caret(self) -> str | None:
        """The source line and a caret under the column, if known."""
        loc = self.loc
        if loc is None:
            return None
        text = loc.source_line
        if text is None:
            try:
                lines = Path(loc.file).read_text(encoding="utf-8").splitlines()
                text = lines[loc.line - 1] if 0 < loc.line <= len(lines) else None
            except (OSError, UnicodeDecodeError):
                text = None
        if text is None:
            return None
        text = text.rstrip("\r\n").expandtabs(1)
        # a binary file's line must not send control sequences to the terminal
        text = "".join(ch if ch.isprintable() else "?" for ch in text)
        text, col = excerpt(text, loc.col)
        return f"{text}\n{' ' * (col - 1)}^"

    def __str__(self) -> str:
        return self.one_line()


def shorten(message: str, word: int = 120, total: int = 1000) -> str:
    """``message`` with every run of more than ``word`` non-blank characters (a 2 MB
    token quoted from the input) cut in its middle, and the whole cut after ``total``
    characters; "..." marks each cut.  Short messages come back unchanged."""
    if len(message) <= word:
        return message
    keep = word - len(_ELLIPSIS)
    head, tail = keep * 3 // 4, keep - keep * 3 // 4

    def cut(m: re.Match[str]) -> str:
        w = m.group(0)
        return w[:head] + _ELLIPSIS + w[len(w) - tail:]
    out = re.sub(r"\S{%d,}" % (word + 1), cut, message)
    return out if len(out) <= total else out[:total - len(_ELLIPSIS)] + _ELLIPSIS


def excerpt(text: str, col: int, width: int = _CARET_WIDTH) -> tuple[str, int]:
    """At most about ``width`` characters of ``text`` around column ``col`` (1-based),
    and the caret's column in that excerpt; cut ends are marked with "..."."""
    col = min(max(col, 1), len(text) + 1)
    if len(text) <= width:
        return text, col
    start = max(0, min(col - 1 - width // 2, len(text) - width))
    stop = start + width
    head = _ELLIPSIS if start > 0 else ""
    tail = _ELLIPSIS if stop < len(text) else ""
    return head + text[start:stop] + tail, col - start + len(head)


class McsynthWarning(UserWarning):
    """A warning for mcsynth's users (issued with :func:`warnings.warn`): the CLI
    prints it as one line, ``mcsynth: warning: message``."""


class SpecError(McsynthError):
    """A specification or contract file is malformed or ill-typed."""


class ScenarioError(McsynthError):
    """A scenario file (map, robots, targets) is malformed or inconsistent."""


class TimeoutExpired(McsynthError):
    """The ``--timeout`` budget ran out before an answer was found."""


def decode_loc(filename: str, data: bytes, err: UnicodeDecodeError) -> Loc:
    """The line and column of the first byte that is not UTF-8 (columns count characters)."""
    start = data.rfind(b"\n", 0, err.start) + 1
    line = data.count(b"\n", 0, err.start) + 1
    col = len(data[start:err.start].decode("utf-8", errors="replace")) + 1
    end = data.find(b"\n", err.start)
    text = data[start:end if end >= 0 else len(data)].decode("utf-8", errors="replace")
    return Loc(filename, line, col, text)


def read_source(path: str | Path, what: str = "file",
                error: type[McsynthError] = SpecError) -> str:
    """The UTF-8 text of ``path``, or an ``error`` a user can act on.

    A missing file, a directory or an unreadable file is one line without a
    position; bytes that are not UTF-8 are reported at their line and column.
    """
    p = Path(path)
    name = str(path)
    if p.is_dir():
        raise error(f"cannot read {what} {name}: it is a directory")
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise error(f"cannot read {what} {name}: no such file") from None
    except OSError as e:
        raise error(f"cannot read {what} {name}: {e.strerror or e}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{what} is not UTF-8 text (byte 0x{data[e.start]:02x}: {e.reason})",
                    decode_loc(name, data, e)) from None
