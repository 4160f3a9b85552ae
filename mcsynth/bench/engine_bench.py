"""Benchmark of the explicit engine on the paper's single-robot contract.

:func:`robot_spec` builds the robot contract C_R of Spellini et al. (CODES+ISSS
2019, Sec. 4.2) for one robot on an ``n x n`` grid without obstacles:
inputs are the four proximity sensors, the position and the target cell,
the output is the command.  The environment moves the robot as the current
command says (one clause ``position = p & command = c -> position' = q`` per
cell and command, as the paper writes them), keeps the target, and sets
the sensors from the grid boundary; the robot starts with ``stay``, only
commands a move its sensor allows, stays on the target, and must reach the
target infinitely often.

:func:`bench_engine` synthesizes and verifies it for each size and reports
the game size, the construction and fixpoint rates (states per second) and
the strategy size before and after minimization; the benchmark command
writes these rows to ``results/``.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

from mcsynth.engines.base import InitSemantics
from mcsynth.logic.ast import Const, Formula, Name, Op, conj, eq
from mcsynth.logic.domains import BOOL, Domain, Variable
from mcsynth.logic.spec import Clause, GR1Spec

__all__ = ["robot_spec", "bench_engine", "COMMANDS"]

COMMANDS = ("stay", "up", "down", "left", "right")
_SENSORS = ("sensor_up", "sensor_down", "sensor_left", "sensor_right")


def _iff(a: Formula, b: Formula) -> Formula:
    return Op("<->", (a, b))


def _sensor_truth(n: int, d: str, pos: Formula) -> Formula:
    """Whether the cell next to ``pos`` in direction ``d`` exists (the grid is free)."""
    side = {"sensor_up": Op(">=", (pos, Const(n))),
            "sensor_down": Op("<", (pos, Const(n * (n - 1)))),
            "sensor_left": Op("!=", (Op("%", (pos, Const(n))), Const(0))),
            "sensor_right": Op("!=", (Op("%", (pos, Const(n))), Const(n - 1)))}
    return side[d]


def robot_spec(n: int, *, target: int | None = None) -> GR1Spec:
    """The single-robot contract on an ``n x n`` grid (see module docstring).

    ``target`` fixes the target cell; by default the environment picks any
    cell at the start and keeps it.
    """
    cells = n * n
    pos_d = Domain.int_range(0, cells - 1)
    cmd_d = Domain.enum(COMMANDS)
    sensors = tuple(Variable(s, BOOL, "env") for s in _SENSORS)
    variables = sensors + (Variable("position", pos_d, "env"), Variable("target", pos_d, "env"),
                           Variable("command", cmd_d, "sys"))
    pos, pos1 = Name("position"), Name("position", True)
    cmd, cmd1 = Name("command"), Name("command", True)
    env_init = [Clause(_iff(Name(s), _sensor_truth(n, s, pos)), name=f"init_{s}")
                for s in _SENSORS]
    if target is not None:
        env_init.append(Clause(eq(Name("target"), Const(target)), name="target"))
    env_safety = [Clause(_iff(Name(s, True), _sensor_truth(n, s, pos1)), name=s)
                  for s in _SENSORS]
    env_safety.append(Clause(eq(Name("target", True), Name("target")), name="target_kept"))
    step = {"stay": (0, 0), "up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1)}
    for p in range(cells):
        r, c = divmod(p, n)
        for name, (dr, dc) in step.items():
            rr, cc = r + dr, c + dc
            q = rr * n + cc if 0 <= rr < n and 0 <= cc < n else p
            env_safety.append(Clause(Op("->", (conj([eq(pos, Const(p)), eq(cmd, Const(name))]),
                                               eq(pos1, Const(q))))))
    sys_safety = [Clause(Op("->", (eq(cmd1, Const(c)), Name(s, True))), name=f"{c}_allowed")
                  for c, s in zip(COMMANDS[1:], _SENSORS)]
    sys_safety.append(Clause(Op("->", (eq(pos, Name("target")), eq(cmd1, Const("stay")))),
                             name="stay_on_target"))
    return GR1Spec(
        variables=variables,
        env_init=tuple(env_init),
        sys_init=(Clause(eq(cmd, Const("stay")), name="start_still"),),
        env_safety=tuple(env_safety),
        sys_safety=tuple(sys_safety),
        sys_justice=(Clause(eq(pos, Name("target")), name="reach_target"),),
        name=f"robot_{n}x{n}")


def bench_engine(sizes: Sequence[int] = (5, 10, 20), *, fixed_target: bool = True,
                 repeat: int = 3, init: InitSemantics = InitSemantics.ALL_ENV_EXIST_SYS_INIT,
                 verify: bool = True) -> list[dict[str, Any]]:
    """One row per grid size: best-of-``repeat`` times of synthesis + verification.

    ``fixed_target`` fixes the target at the far corner (one robot contract
    per target, as the flow uses it); otherwise every target is in one game.
    ``verify=False`` times the engine alone (``verify_seconds`` is then None).
    """
    from mcsynth.synthesis.explicit import synthesize
    rows = []
    for n in sizes:
        spec = robot_spec(n, target=(n * n - 1) if fixed_target else None)
        best: dict[str, Any] | None = None
        for _ in range(repeat):
            t0 = time.perf_counter()
            r = synthesize(spec, init=init, verify=verify)
            wall = time.perf_counter() - t0
            if best is None or wall < best["seconds"]:
                st = r.stats
                best = {
                    "grid": f"{n}x{n}", "target": "fixed" if fixed_target else "any",
                    "status": r.status.value, "seconds": wall,
                    "states": st.get("states"), "env_moves": st.get("env_moves"),
                    "edges": st.get("edges"),
                    "construction_seconds": st.get("construction_seconds"),
                    "construction_states_per_second": st.get("construction_states_per_second"),
                    "fixpoint_seconds": st.get("fixpoint_seconds"),
                    "fixpoint_states_per_second": st.get("fixpoint_states_per_second"),
                    "verify_seconds": st.get("verify_seconds"),
                    "strategy_states_before": st.get("strategy_states_before"),
                    "strategy_states": st.get("strategy_states"),
                }
        assert best is not None
        rows.append(best)
    return rows
