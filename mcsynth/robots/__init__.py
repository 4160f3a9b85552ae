"""Grid-world multi-robot scenarios and the paper's contracts C_S, C_R, C_E, C_M.

Spellini et al., "Compositional Design of Multi-Robot Systems Control
Software on ROS" (CODES+ISSS 2019), sections 2.5 and 4.  Modules:
``grid`` (cell geometry), ``scenario`` (TOML loader), ``contracts``
(contract generation: C_R, C_M and the shared pieces), ``environment``
and ``holistic`` (C_E and C_S, one clause per robot pair), ``system``
(the system file of relations),
``render`` (terminal drawing, JSON data), ``draw`` (the map pictures,
PNG and SVG, with paths, lanes, mission annotations and failure marks).
"""

from mcsynth.robots.contracts import (
    all_contracts, environment_contract, mission_contract, robot_contract, system_contract,
)
from mcsynth.robots.grid import COMMANDS, DIRECTIONS, Grid
from mcsynth.robots.scenario import Robot, Scenario, Target, load_scenario, parse_scenario

__all__ = ["COMMANDS", "DIRECTIONS", "Grid", "Robot", "Scenario", "Target",
           "load_scenario", "parse_scenario", "robot_contract", "environment_contract",
           "mission_contract", "system_contract", "all_contracts"]
