"""Finite domains and typed variables.

Values are *encoded* as integers everywhere inside mcsynth so that formulas
evaluate on numpy arrays: a Boolean is 0/1, a bounded integer is its own
value (``lo..hi``), an enum value is its index in the declaration.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from mcsynth.errors import Loc

__all__ = ["Domain", "Variable", "Owner", "BOOL"]

Owner = Literal["env", "sys"]


@dataclass(frozen=True)
class Domain:
    """A finite domain: ``bool``, ``lo..hi`` or an enum ``{a, b, c}``."""

    kind: Literal["bool", "int", "enum"]
    lo: int = 0
    hi: int = 1
    values: tuple[str, ...] = ()

    @staticmethod
    def boolean() -> "Domain":
        return BOOL

    @staticmethod
    def int_range(lo: int, hi: int) -> "Domain":
        if lo > hi:
            raise ValueError(f"empty integer range {lo}..{hi}")
        return Domain("int", lo, hi)

    @staticmethod
    def enum(values: tuple[str, ...] | list[str]) -> "Domain":
        vals = tuple(values)
        if not vals:
            raise ValueError("an enum needs at least one value")
        if len(set(vals)) != len(vals):
            raise ValueError(f"duplicate enum values in {{{', '.join(vals)}}}")
        return Domain("enum", 0, len(vals) - 1, vals)

    @property
    def size(self) -> int:
        return self.hi - self.lo + 1

    @property
    def bits(self) -> int:
        """Bits of a binary code for ``value - lo`` (a one-value domain needs none)."""
        return max(self.size - 1, 0).bit_length()

    @property
    def is_bool(self) -> bool:
        return self.kind == "bool"

    @property
    def is_int(self) -> bool:
        return self.kind == "int"

    @property
    def is_enum(self) -> bool:
        return self.kind == "enum"

    def codes(self) -> range:
        """All encoded values, in order."""
        return range(self.lo, self.hi + 1)

    def encode(self, value: bool | int | str) -> int:
        """The integer code of a user-level value; ValueError if outside."""
        if self.kind == "bool":
            if isinstance(value, bool) or value in (0, 1):
                return int(value)
            raise ValueError(f"{value!r} is not a Boolean")
        if self.kind == "int":
            if isinstance(value, int) and not isinstance(value, bool) and self.lo <= value <= self.hi:
                return value
            raise ValueError(f"{value!r} is outside {self.lo}..{self.hi}")
        if isinstance(value, str) and value in self.values:
            return self.values.index(value)
        raise ValueError(f"{value!r} is not one of {{{', '.join(self.values)}}}")

    def decode(self, code: int) -> bool | int | str:
        """The user-level value of an integer code."""
        code = int(code)
        if self.kind == "bool":
            return bool(code)
        if self.kind == "int":
            return code
        return self.values[code]

    def __str__(self) -> str:
        if self.kind == "bool":
            return "bool"
        if self.kind == "int":
            return f"{self.lo}..{self.hi}"
        return "{" + ", ".join(self.values) + "}"


BOOL = Domain("bool", 0, 1)


@dataclass(frozen=True)
class Variable:
    """A variable: its name, domain and owner (``env`` input or ``sys`` output)."""

    name: str
    domain: Domain
    owner: Owner
    loc: Loc | None = field(default=None, compare=False, repr=False)

    @property
    def is_input(self) -> bool:
        return self.owner == "env"

    @property
    def is_output(self) -> bool:
        return self.owner == "sys"
