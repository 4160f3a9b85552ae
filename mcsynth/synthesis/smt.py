"""The ``smt`` engine (Z3): the ``sat`` engine's methods with integers kept as integers.

The game graph is enumerated by Z3 (projected AllSAT over
:class:`mcsynth.engines.smt.Z3Encoder`, :mod:`mcsynth.engines.satsucc`) and
solved by the explicit fixpoint (:func:`mcsynth.synthesis.sat.synthesize_via_graph`);
``method="bounded"`` runs bounded synthesis on Z3 instead.  Bounded-horizon
games are :func:`mcsynth.engines.bounded.solve_bounded` with ``backend="smt"``.
"""

from __future__ import annotations

from mcsynth.engines.base import InitSemantics, Progress, Result
from mcsynth.engines.support import require
from mcsynth.errors import McsynthError
from mcsynth.logic.spec import GR1Spec
from mcsynth.synthesis.sat import synthesize_via_graph

__all__ = ["SmtEngine", "ENGINE"]


class SmtEngine:
    """Z3-based GR(1) synthesis (see module docstring)."""

    name = "smt"

    def __init__(self, method: str = "graph", max_states: int = 8) -> None:
        if method not in ("graph", "bounded"):
            raise McsynthError(f'unknown smt method "{method}"; the methods are: graph, bounded')
        self.method = method
        self.max_states = max_states

    def synthesize(self, spec: GR1Spec, *,
                   init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                   strategy: bool = True, timeout: float | None = None,
                   progress: Progress | None = None) -> Result:
        require("z3", self.name)
        if self.method == "bounded":
            from mcsynth.engines.bounded_synthesis import bounded_synthesis
            return bounded_synthesis(spec, self.max_states, init=init, backend="smt",
                                     timeout=timeout, progress=progress, engine=self.name)
        return synthesize_via_graph(spec, self.name, "smt", init=init, strategy=strategy,
                                    timeout=timeout, progress=progress)


ENGINE = SmtEngine()
