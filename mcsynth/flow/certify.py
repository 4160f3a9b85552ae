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
from mcsynth.logic.spec import Contract

__all__ = ["certify", "robot_contract", "CHECKERS"]

CHECKERS = ("spin",)


def robot_contract(result: FlowResult, robot: str) -> Contract:
    """The C_R of ``robot`` in ``result``: ``C_R_<robot>``, or a variant's ``C_R<variant>_<robot>``
    (the robust contracts are ``C_Rrobust_<robot>``)."""
    found = [c for n, c in result.contracts.items()
             if n.startswith("C_R") and "_" in n[3:] and n[3:].split("_", 1)[1] == robot]
    if len(found) != 1:
        raise McsynthError(f"no single robot contract C_R..._{robot} for robot {robot}")
    return found[0]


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
        c = robot_contract(result, r)
        name = c.name
        v = check_with_spin(m, c.to_spec(), timeout=timeout)
        row = v.to_json()
        row.update(contract=name, checker=checker, total_seconds=sum(v.seconds.values()))
        out[r] = row
    result.certificates.update(out)
    result.seconds["certify"] = time.perf_counter() - t0
    return out
