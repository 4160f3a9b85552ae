"""The engine interface: one :class:`Engine` protocol, one :class:`Result`.

Every engine (explicit, sat, smt, bdd) answers the same question -- is this
GR(1) spec realizable under the chosen initial-state semantics? -- and
returns the same :class:`Result`.  A strategy in a ``Result`` has always
been checked by :func:`mcsynth.strategy.verify.verify` before it is
returned; engines never skip that step.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

from mcsynth.logic.spec import Clause, GR1Spec
from mcsynth.strategy.mealy import Mealy

__all__ = ["Status", "InitSemantics", "Result", "Engine", "Progress"]


class Status(enum.Enum):
    REALIZABLE = "realizable"
    UNREALIZABLE = "unrealizable"
    UNKNOWN = "unknown"


class InitSemantics(enum.Enum):
    """How initial states are quantified (gr1c's ``-n`` switch, slugs' option).

    * ``ALL_ENV_EXIST_SYS_INIT`` (default; gr1c and slugs default): for every
      input valuation satisfying env_init there is an output valuation
      satisfying sys_init from which the system wins.
    * ``ALL_INIT``: every state satisfying env_init and sys_init is winning.
    * ``ONE_SIDE_INIT``: at most one of env_init / sys_init is nonempty; the
      nonempty one's states are quantified as in ``ALL_INIT``.
    * ``ROBOTICS`` (slugs' ``--sysInitRoboticsSemantics``): every state
      satisfying both env_init and sys_init must be winning (the robot's
      initial state is given by the world, not chosen).
    """

    ALL_ENV_EXIST_SYS_INIT = "ALL_ENV_EXIST_SYS_INIT"
    ALL_INIT = "ALL_INIT"
    ONE_SIDE_INIT = "ONE_SIDE_INIT"
    ROBOTICS = "ROBOTICS"


# progress(done, total, what): total may be None when unknown
Progress = Callable[[int, "int | None", str], None]


@dataclass
class Result:
    """An engine's answer.

    ``strategy`` is set (and verified) iff ``status`` is REALIZABLE and a
    strategy was asked for; ``counterstrategy`` and ``core`` may be set
    when UNREALIZABLE.  ``stats`` holds numbers such as ``states``,
    ``seconds``, ``strategy_states``.
    """

    status: Status
    engine: str
    strategy: Mealy | None = None
    counterstrategy: Any = None
    core: tuple[Clause, ...] | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    reason: str = ""

    @property
    def realizable(self) -> bool:
        return self.status is Status.REALIZABLE


class Engine(Protocol):
    """A GR(1) synthesis engine."""

    name: str

    def synthesize(self, spec: GR1Spec, *, init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                   strategy: bool = True, timeout: float | None = None,
                   progress: Progress | None = None) -> Result:
        """Decide realizability; with ``strategy`` also return a verified Mealy machine."""
        ...
