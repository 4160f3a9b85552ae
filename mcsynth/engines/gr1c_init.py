"""gr1c's default initial-state condition, as a spec transformation (``--init GR1C_DEFAULT``).

gr1c (``src/solve.c``, ``check_realizable``) decides its default mode,
``ALL_ENV_EXIST_SYS_INIT``, by comparing two sets of input valuations::

    exists y. (env_init & sys_init & W)   ==   exists y. (env_init & sys_init)

so an input valuation ``x`` counts only when some output valuation
satisfies both initial conditions with it.  mcsynth's
``ALL_ENV_EXIST_SYS_INIT`` (slugs' and omega's ``\\A \\E`` reading) counts
every ``x`` of env_init.  The two differ exactly where an env_init
valuation has no sys_init completion; on gr1c's own files (SYSINIT reads
outputs only) that means an unsatisfiable SYSINIT, which gr1c answers
*realizable* and slugs, omega and mcsynth's default *unrealizable*.

:func:`gr1c_default` gives the spec whose ``ALL_ENV_EXIST_SYS_INIT``
verdict is gr1c's: env_init strengthened by ``S(x) = exists y. (env_init &
sys_init)``, written as a formula over the inputs (constant when sys_init
reads no input).  Every engine and ``verify`` then run unchanged on it.
"""

from __future__ import annotations

import numpy as np

from mcsynth.errors import McsynthError
from mcsynth.formats._common import value_set
from mcsynth.logic.ast import FALSE, TRUE, Formula, conj, disj, names
from mcsynth.logic.evaluate import compile_formula
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["gr1c_default", "GR1C_DEFAULT"]

GR1C_DEFAULT = "GR1C_DEFAULT"

# valuations of the initial conditions' variables enumerated at most
_GRID = 1 << 22


def _support(spec: GR1Spec) -> Formula:
    """``S(x)`` over the inputs (see module docstring)."""
    clauses = list(spec.env_init) + list(spec.sys_init)
    read = {n for c in clauses for n, _ in names(c.formula)}
    scope = [v for v in spec.variables if v.name in read]
    size = int(np.prod([v.domain.size for v in scope], dtype=np.float64)) if scope else 1
    if size > _GRID:
        raise McsynthError(f"GR1C_DEFAULT: the initial conditions read {size} valuations; "
                           f"at most {_GRID} are enumerated")
    mesh = np.indices([v.domain.size for v in scope]).reshape(len(scope), -1) if scope else \
        np.zeros((0, 1), dtype=np.int64)
    cols = {v.name: mesh[i] + v.domain.lo for i, v in enumerate(scope)}
    vmap = {v.name: v for v in spec.variables}
    ok = np.ones(mesh.shape[1], dtype=bool)
    for c in clauses:
        ok &= np.broadcast_to(np.asarray(compile_formula(c.formula, vmap)(cols), dtype=bool),
                              ok.shape)
    ins = [v for v in scope if v.is_input]
    if not ins:
        return TRUE if ok.any() else FALSE
    rows = np.unique(np.stack([cols[v.name][ok] for v in ins], axis=1), axis=0)
    if len(ins) == 1:
        return value_set(ins[0], False, rows[:, 0].tolist())
    return disj([conj([value_set(v, False, [int(r[i])]) for i, v in enumerate(ins)])
                 for r in rows])


def gr1c_default(spec: GR1Spec) -> GR1Spec:
    """The spec whose ``ALL_ENV_EXIST_SYS_INIT`` verdict is gr1c's default one.

    ``spec`` itself when every env_init valuation has a sys_init completion.
    """
    s = _support(spec)
    if s == TRUE:
        return spec
    extra = Clause(s, None, "gr1c: inputs with a sys_init completion")
    return spec.with_sections(env_init=tuple(spec.env_init) + (extra,))
