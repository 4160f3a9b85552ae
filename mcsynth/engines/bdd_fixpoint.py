"""The GR(1) winning region on BDDs: the three-nested fixpoint of Piterman, Pnueli and Sa'ar.

As written by Bloem, Jobstmann, Piterman, Pnueli and Sa'ar, *Synthesis of
Reactive(1) Designs*, JCSS 78(3) 2012, eq. (3)::

    Z = nu Z. /\\_j mu Y. \\/_i nu X. (Js_j & cpre(Z)) | cpre(Y) | (!Je_i & cpre(X))

With ``keep`` the intermediate ``Y_j^r`` and ``X_j^{r,i}`` of the last
outer iteration are kept ("memoized", JCSS 2012 Sec. 5) so that the
strategy of :mod:`mcsynth.engines.bdd_strategy` can be read off them;
without it (realizability only) only the ``X`` of the previous outer
iteration are held, as the warm start below needs them.

The outer fixpoint descends: every ``Y`` it yields contains its own
``cpre`` (``cpre(Y)`` is part of each ``X``), so the ``X`` iterations,
started from ``Z``, stay inside it.  Two consequences.  First, the ``X``
of one outer iteration bound those of the next (rank by rank, all sets
shrink with ``Z``), so each ``nu X`` starts from its previous value
instead of from ``Z`` -- a sound warm start.  Second, every intermediate
``Z`` over-approximates the winning region, and the initial conditions
ask for a set that grows with ``Z``: so once ``still_ok(Z)`` fails, the
spec is unrealizable and the fixpoint stops there (``Fixpoint.early``) -- gr1c and slugs answer
unrealizable specs early the same way.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from mcsynth.engines.base import Progress
from mcsynth.engines.bdd_game import SymbolicGame
from mcsynth.engines.support import Deadline

__all__ = ["Fixpoint", "solve_gr1"]


@dataclass
class Fixpoint:
    """``Z``, ``Y[j][r]`` and ``X[j][r][i]`` of the last outer iteration."""

    z: Any
    ys: list[list[Any]] = field(default_factory=list)
    xs: list[list[list[Any]]] = field(default_factory=list)
    iterations: int = 0
    early: bool = False     # stopped once ``still_ok`` failed: ``z`` over-approximates


def solve_gr1(g: SymbolicGame, deadline: Deadline, progress: Progress | None = None, *,
              keep: bool = True, still_ok: Callable[[Any], bool] | None = None) -> Fixpoint:
    """The fixpoint of JCSS 2012 eq. (3) (see module docstring)."""
    bdd = g.bdd
    z = g.dom
    it = 0
    # X[j][r][i] of the previous outer iteration, the converged ones last: upper bounds
    warm: list[list[list[Any]]] | None = None
    while True:
        it += 1
        z_old = z
        ys: list[list[Any]] = []
        xs: list[list[list[Any]]] = []
        seen: list[list[list[Any]]] = []
        for j, js in enumerate(g.js):
            start_goal = js & g.cpre(z)
            y = bdd.false
            ylist: list[Any] = []
            xlist: list[list[Any]] = []
            bounds = warm[j] if warm is not None else None
            while True:
                deadline.check()
                start = start_goal | g.cpre(y)
                y_new = bdd.false
                xr: list[Any] = []
                r = len(xlist)
                for i, je in enumerate(g.je):
                    x = z if bounds is None else bounds[min(r, len(bounds) - 1)][i] & z
                    nje = ~je
                    while True:
                        deadline.check()
                        x_new = start | (nje & g.cpre(x))
                        if x_new == x:
                            break
                        x = x_new
                    xr.append(x)
                    y_new = y_new | x
                if y_new == y:
                    break
                y = y_new
                xlist.append(xr)
                if keep:
                    ylist.append(y)
            seen.append(xlist + [xr])
            ys.append(ylist)
            xs.append(xlist if keep else [])
            z = y
            if still_ok is not None and not still_ok(z):
                return Fixpoint(z, iterations=it, early=True)
        warm = seen
        if progress is not None:
            progress(it, None, "bdd fixpoint iterations")
        if z == z_old:
            return Fixpoint(z, ys, xs, it)
