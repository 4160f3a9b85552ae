"""C_S, the holistic system contract of a scenario (the paper's Table 1 baseline).

C_S (Spellini et al., CODES+ISSS 2019, section 4.1) is every robot, the
occupancy grid, the timer and the mission in one game.  Its environment
side -- start cells, occupancy, sensors, the map's movement -- is written
as C_E's is (:mod:`mcsynth.robots.environment`): one clause per cell for
``free_p``, per robot and direction or command for the sensors and the
movement, per robot pair for "no two robots in one cell", so it grows
linearly with cells x robots; the robots' guarantees and the mission are
C_R's and C_M's pieces (:mod:`mcsynth.robots.contracts`).
"""

from __future__ import annotations

from mcsynth.logic.domains import Domain
from mcsynth.logic.spec import Contract
from mcsynth.robots.contracts import (
    COMMAND_DOMAIN, _Builder, _declare_mission_outputs, _declare_robot_inputs, _gc_paused,
    _initial_positions, _mission_guarantees, _robot_guarantees, _same, _steps_bound,
    _timer_assumptions, contract_name, horizon, var,
)
from mcsynth.robots.environment import (
    declare_free, distinct_positions, occupancy_clauses, sensor_definitions, static_movement,
)
from mcsynth.robots.scenario import Scenario

__all__ = ["system_contract"]


@_gc_paused
def system_contract(scenario: Scenario, *, steps_bound: int | None = None,
                    name: str | None = None) -> Contract:
    """C_S (section 4.1): every robot, the occupancy grid, timer and mission in one game.

    Inputs: every robot's sensors and position, ``free_p`` for every cell,
    the ``timer``.  Outputs: every robot's ``command``, ``steps`` and
    ``target`` (the holistic system allocates the targets itself), the
    ``done_t`` flags and chain owners.  Assumptions: distinct start cells,
    occupancy and sensors from the positions (initially and at every step),
    the movement of the paper, time advancing.  Guarantees: no two robots
    in one cell, every robot's guarantees of C_R, and the mission of C_M.
    """
    s = scenario
    H = horizon(s)
    bound = _steps_bound(s) if steps_bound is None else steps_bound
    b = _Builder()
    for r in s.robot_names:
        _declare_robot_inputs(b, s, r, with_target=False)
    declare_free(b, s, "env")
    if H:
        b.add_var("timer", Domain.int_range(0, H), "env")
    for r in s.robot_names:
        b.add_var(var("command", r), COMMAND_DOMAIN, "sys")
        b.add_var(var("steps", r), Domain.int_range(0, bound), "sys")
    _declare_mission_outputs(b, s)
    _initial_positions(b, s, "assume")
    distinct_positions(b, s, "assume", "init")
    occupancy_clauses(b, s, "assume", initial=True)
    sensor_definitions(b, s, "assume", primed=False)
    sensor_definitions(b, s, "assume", primed=True)
    for r in s.robot_names:
        static_movement(b, s, r, "assume")
    if H:
        _timer_assumptions(b, s, H)
    distinct_positions(b, s, "guarantee", "safety")
    for r in s.robot_names:
        _robot_guarantees(b, s, r, bound)
    _mission_guarantees(b, s, H)
    for r in s.robot_names:
        b.where = s.loc(f"robot:{r}")
        b.guarantee("justice", _same(var("position", r), var("target", r), s.allowed_targets(r)),
                    f"reach_target_{r}")
    return b.build(name or contract_name("S"))
