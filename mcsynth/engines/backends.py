"""Solver backends by name: which :class:`~mcsynth.engines.encoding.Encoder` to build.

``sat`` (PySAT, CaDiCaL), ``sat:<solver name>`` or ``smt`` (Z3).  The Z3
encoder is imported only when asked for, so the SAT path never loads z3.
"""

from __future__ import annotations

from mcsynth.engines.encoding import Encoder
from mcsynth.engines.sat_encoder import SatEncoder
from mcsynth.errors import McsynthError
from mcsynth.logic.spec import GR1Spec

__all__ = ["make_encoder"]


def make_encoder(spec: GR1Spec, backend: str) -> Encoder:
    """``sat`` (PySAT, CaDiCaL), ``sat:<solver name>`` or ``smt`` (Z3)."""
    if backend == "smt":
        from mcsynth.engines.smt import Z3Encoder
        return Z3Encoder(spec)
    if backend == "sat" or backend.startswith("sat:"):
        return SatEncoder(spec, backend[4:] or "cadical153") if ":" in backend else SatEncoder(spec)
    raise McsynthError(f'unknown bounded-game backend "{backend}"; the backends are: sat, smt')
