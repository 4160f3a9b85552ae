"""Whether the one-player lasso search (:mod:`mcsynth.engines.oneplayer`) is worth trying.

A syntactic test, asked by :func:`mcsynth.synthesis.explicit.synthesize` on
every call and by the consistency checker, kept apart from the search so
that answering it does not import the SAT encoder and bit-blaster the
search is built on (tens of milliseconds in a fresh process, for a
question most specs answer no to).
"""

from __future__ import annotations

from mcsynth.engines.base import InitSemantics
from mcsynth.logic.spec import GR1Spec

__all__ = ["worth_trying", "state_bits", "MIN_STATE_BITS"]

# explicit enumeration is cheap below this many bits of state: the search is not tried
MIN_STATE_BITS = 32


def state_bits(spec: GR1Spec) -> int:
    """Bits of one state of ``spec`` in the search's binary encoding."""
    return sum(v.domain.bits for v in spec.variables)


def worth_trying(spec: GR1Spec, init: InitSemantics) -> bool:
    """Whether the one-player search may pay off: gr1c's default semantics, a big state.

    Cheap and syntactic: deterministic environments are recognised only by
    the SAT query of :func:`mcsynth.engines.oneplayer.env_deterministic`,
    which costs a bit-blast of env_safety, so small games (whose
    enumeration takes milliseconds) skip the question altogether.
    """
    return (init is InitSemantics.ALL_ENV_EXIST_SYS_INIT and bool(spec.inputs)
            and state_bits(spec) >= MIN_STATE_BITS)
