"""Errors that mcsynth reports to its users.

Every error a user can cause is an :class:`McsynthError`; the CLI turns it
into one line (``file:line:col: message``), the offending source line and a
caret, and exit code 1.  Anything else escaping the library is a bug.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Loc", "McsynthError", "SpecError", "ScenarioError", "TimeoutExpired"]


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
        if self.loc is None:
            return self.message
        return f"{self.loc}: {self.message}"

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
        text = text.rstrip("\n").expandtabs(1)
        pad = " " * max(loc.col - 1, 0)
        return f"{text}\n{pad}^"

    def __str__(self) -> str:
        return self.one_line()


class SpecError(McsynthError):
    """A specification or contract file is malformed or ill-typed."""


class ScenarioError(McsynthError):
    """A scenario file (map, robots, targets) is malformed or inconsistent."""


class TimeoutExpired(McsynthError):
    """The ``--timeout`` budget ran out before an answer was found."""
