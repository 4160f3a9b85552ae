"""Checks of the command line's output paths and numbers.

``-`` means standard output where one text goes there (``synth -o -``,
``convert IN -``); an option that names a folder, or a binary file, refuses
it with a usage error instead of creating a file or folder named ``-``.  :class:`FloatRange` is
click's, but it also refuses ``nan`` (which compares false with any bound and
so passes click's own range check).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import click

__all__ = ["STDOUT", "not_stdout", "FloatRange"]

STDOUT = "-"


def not_stdout(what: str) -> Callable[[click.Context, click.Parameter, Any], Any]:
    """A click callback refusing ``-`` for an option that writes ``what`` (``"a folder"``)."""

    def check(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
        if value is not None and str(value) == STDOUT:
            raise click.BadParameter(
                f'"-" (standard output) cannot take {what}; give a path', ctx=ctx, param=param)
        return value
    return check


class FloatRange(click.FloatRange):
    """``click.FloatRange`` that also refuses ``nan``."""

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> Any:
        rv = super().convert(value, param, ctx)
        if isinstance(rv, float) and math.isnan(rv):
            self.fail(f"{value!r} is not a number", param, ctx)
        return rv
