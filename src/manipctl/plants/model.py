"""The immutable plant model that the kernels read.

A ``PlantModel`` is parameters only (no state): the packed header and parameter vector that
the kernels read (``plants.kernels.kind``: the plant-kind protocol), plus the names and limits
that reports and actuators need. Algorithms on it are plain functions (``manipctl.dynamics``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np


def _frozen(a, dtype) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True)
class PlantModel:
    name: str
    header: np.ndarray                 # int64 [kind, n, ...]
    params: np.ndarray                 # float64, layout owned by the kernel module
    workspace_shape: tuple[int, int]
    joint_names: tuple[str, ...]
    position_limits: np.ndarray | None = None   # (n, 2)
    velocity_limits: np.ndarray | None = None   # (n,)
    effort_limits: np.ndarray | None = None     # (n,)
    description: str = ""
    metadata: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "header", _frozen(self.header, np.int64))
        object.__setattr__(self, "params", _frozen(self.params, np.float64))
        from .kinds import name_of

        name_of(self.header)            # a kind outside plants.kinds.KINDS: an error here

    @property
    def kind(self) -> int:
        return int(self.header[0])

    @property
    def kind_name(self) -> str:
        from .kinds import name_of

        return name_of(self.header)

    @property
    def dof(self) -> int:
        return int(self.header[1])

    def bundle(self):
        """A ``kernels.bundles.Plant`` for a kernel call: writable copies of the header and
        the parameters, and a fresh workspace."""
        from ..kernels.bundles import Plant

        return Plant(np.array(self.header), np.array(self.params),
                     np.zeros(self.workspace_shape))


@dataclass(frozen=True)
class Arm:
    """An arm that a scenario selects with ``plant.model = name`` and describes in its own
    table ``[plant.<name>]``: ``table`` is that table's frozen dataclass (validated like
    every section), ``build(table, gravity)`` returns the (actual, nominal) ``PlantModel``
    pair, ``kind`` is the ``plants.kernels.kind.PlantKind`` its models run on, and ``mujoco``
    whether ``plant.engine = "mujoco"`` can load it. One entry in ``plants.kinds.ARMS``
    makes the arm a scenario model and its kind part of the engine (docs/plants.md)."""

    name: str
    table: type
    build: Callable[[Any, float], tuple[PlantModel, PlantModel]]
    kind: Any
    mujoco: bool = False
