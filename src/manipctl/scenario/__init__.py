"""Scenarios: declarative experiments (TOML), their components and validation."""

from .components import TYPES as COMPONENT_TYPES
from .scenario import Scenario, apply_overrides, from_table, load, read_table, shipped

__all__ = ["COMPONENT_TYPES", "Scenario", "apply_overrides", "from_table", "load", "read_table",
           "shipped"]
