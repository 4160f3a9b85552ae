"""Certificates for the flow: each robot machine re-checked by SPIN against its C_R.

The flow's machines are verified by mcsynth's own model checker before the
design is written (:mod:`mcsynth.flow.pipeline`).  :func:`certify` asks a
tool from outside the project as well -- SPIN, through
:func:`mcsynth.checking.spin.check_with_spin` -- and stores each verdict in
``FlowResult.certificates``, from where the report writes it into
``validation.md`` and ``validation.json``.
"""

from __future__ import annotations

import time
from typing import Any

from mcsynth.checking.spin import check_with_spin
from mcsynth.errors import McsynthError
from mcsynth.flow.pipeline import FlowResult

__all__ = ["certify", "CHECKERS"]

CHECKERS = ("spin",)


def certify(result: FlowResult, checker: str = "spin",
            timeout: float | None = 600.0) -> dict[str, dict[str, Any]]:
    """SPIN's verdict on every robot machine of ``result`` against its C_R.

    The verdicts (:meth:`~mcsynth.checking.spin.SpinVerdict.to_json` plus the
    contract's and checker's names) are also stored in
    ``result.certificates``, keyed by robot.  ``timeout`` bounds each check.
    """
    if checker not in CHECKERS:
        raise McsynthError(f'unknown checker "{checker}"; the checkers are: ' + ", ".join(CHECKERS))
    t0 = time.perf_counter()
    out: dict[str, dict[str, Any]] = {}
    for r, m in result.machines.items():
        name = f"C_R_{r}"
        c = result.contracts.get(name)
        if c is None:
            raise McsynthError(f"no contract {name} for robot {r}")
        v = check_with_spin(m, c.to_spec(), timeout=timeout)
        row = v.to_json()
        row.update(contract=name, checker=checker, total_seconds=sum(v.seconds.values()))
        out[r] = row
    result.certificates.update(out)
    result.seconds["certify"] = time.perf_counter() - t0
    return out
