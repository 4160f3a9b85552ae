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

from __future__ import annotations

import importlib
from typing import Any

# the package's names, by the module that defines them: imported on first use, so that
# importing one module of the package (the grid, the pictures' child) does not import
# the contract generators too
_HOME = {
    "all_contracts": "contracts", "environment_contract": "contracts",
    "mission_contract": "contracts", "robot_contract": "contracts",
    "system_contract": "contracts", "COMMANDS": "grid", "DIRECTIONS": "grid", "Grid": "grid",
    "Robot": "scenario", "Scenario": "scenario", "Target": "scenario",
    "load_scenario": "scenario", "parse_scenario": "scenario",
}

__all__ = ["COMMANDS", "DIRECTIONS", "Grid", "Robot", "Scenario", "Target",
           "load_scenario", "parse_scenario", "robot_contract", "environment_contract",
           "mission_contract", "system_contract", "all_contracts"]


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'mcsynth.robots' has no attribute {name!r}")
    return getattr(importlib.import_module(f"mcsynth.robots.{home}"), name)
