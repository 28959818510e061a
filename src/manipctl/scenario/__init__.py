"""Scenarios: declarative experiments (TOML), their components and validation.

Layer: ``manipctl.scenario``, above ``controllers`` and ``plants``, below ``engine``: a
re-export of ``scenario.scenario`` and ``scenario.components``. Used by the simulation layer,
output, studies, verification, envs, paper and cli.
"""

from .components import TYPES as COMPONENT_TYPES
from .scenario import Scenario, apply_overrides, from_table, load, read_table, shipped

__all__ = ["COMPONENT_TYPES", "Scenario", "apply_overrides", "from_table", "load", "read_table",
           "shipped"]
