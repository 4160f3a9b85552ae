"""The ``sat`` engine: GR(1) synthesis with PySAT (CaDiCaL by default, or Glucose).

Three SAT techniques, one engine:

* ``method="graph"`` (the default, a complete decision procedure): the
  reachable game graph is enumerated by incremental projected AllSAT
  (:mod:`mcsynth.engines.satsucc`) -- no brute-force product of domains --
  and the explicit engine's GR(1) fixpoint, strategy extraction and
  minimization (:func:`mcsynth.synthesis.explicit.solve_game`) run on it
  unchanged;
* ``method="bounded"``: bounded synthesis (:mod:`mcsynth.engines.bounded_synthesis`),
  the smallest Mealy machine with at most ``max_states`` states; it proves
  realizability only, and answers UNKNOWN when the bound is reached;
* bounded-horizon games (reach a goal within ``k`` rounds) are a separate
  question, :func:`mcsynth.engines.bounded.solve_bounded`, re-exported here.

Every strategy goes through :func:`mcsynth.strategy.verify.verify`.
The ``smt`` engine (:mod:`mcsynth.synthesis.smt`) is the same on Z3.
"""

from __future__ import annotations

import time

from mcsynth.engines.base import InitSemantics, Progress, Result, Status
from mcsynth.engines.bounded import solve_bounded
from mcsynth.engines.explicit import init_roots
from mcsynth.engines.support import Deadline, check_domains, require
from mcsynth.errors import McsynthError, TimeoutExpired
from mcsynth.logic.spec import GR1Spec

__all__ = ["SatEngine", "ENGINE", "synthesize_via_graph", "solve_bounded"]


def synthesize_via_graph(spec: GR1Spec, engine: str, backend: str, *,
                         init: InitSemantics, strategy: bool, timeout: float | None,
                         progress: Progress | None) -> Result:
    """Solver-enumerated game graph + the explicit fixpoint (see module docstring)."""
    from mcsynth.engines.satsucc import build_game_sat
    from mcsynth.synthesis.explicit import solve_game
    t0 = time.perf_counter()
    check_domains(spec, engine)
    deadline = Deadline(timeout, f"{engine} synthesis")
    try:
        game = build_game_sat(spec, init_roots=init_roots(spec, init), backend=backend,
                              deadline=deadline, progress=progress)
    except TimeoutExpired as e:
        return Result(Status.UNKNOWN, engine, reason=e.message,
                      stats={"seconds": time.perf_counter() - t0, "timeout": timeout})
    return solve_game(spec, game, engine=engine, init=init, strategy=strategy,
                      t0=deadline.start, timeout=timeout, progress=progress)


class SatEngine:
    """PySAT-based GR(1) synthesis (see module docstring)."""

    name = "sat"

    def __init__(self, method: str = "graph", solver: str = "cadical153",
                 max_states: int = 8) -> None:
        if method not in ("graph", "bounded"):
            raise McsynthError(f'unknown sat method "{method}"; the methods are: graph, bounded')
        self.method = method
        self.solver = solver
        self.max_states = max_states

    def synthesize(self, spec: GR1Spec, *,
                   init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                   strategy: bool = True, timeout: float | None = None,
                   progress: Progress | None = None) -> Result:
        require("pysat", self.name)
        backend = "sat" if self.solver == "cadical153" else f"sat:{self.solver}"
        if self.method == "bounded":
            from mcsynth.engines.bounded_synthesis import bounded_synthesis
            return bounded_synthesis(spec, self.max_states, init=init, backend=backend,
                                     timeout=timeout, progress=progress, engine=self.name)
        return synthesize_via_graph(spec, self.name, backend, init=init, strategy=strategy,
                                    timeout=timeout, progress=progress)


ENGINE = SatEngine()

