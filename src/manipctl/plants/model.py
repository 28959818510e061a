"""The immutable plant model that the kernels read, and the record of a scenario's arm.

A ``PlantModel`` is parameters only (no state): the packed header ``[kind, n, ...]`` and
parameter vector that the kernels read (``plants.kernels.kind``: the plant-kind protocol),
plus the names and limits that reports and actuators need. Algorithms on it are plain
functions (``plants.dynamics``). An ``Arm`` is what a scenario selects with
``plant.model``: its table, its builder and its plant kind.

Imports numpy and ``manipctl.kernels.bundles`` only, nothing of the plants: every builder
imports it, and the one list ``plants.kinds`` imports the builders (so the list, not this
module, knows which kind numbers exist: ``plants.kinds.kind_of`` checks a header). Used by
the builders, the list, and every layer above that holds a model.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .kernels.kind import PlantKind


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

    @property
    def kind(self) -> int:
        return int(self.header[0])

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
    """An arm that a scenario selects with ``plant.model = name``.

    ``table`` is the frozen dataclass of its own table ``[plant.<name>]`` (validated like
    every section), or None when its parameters are [plant]'s own keys (the letter's
    two-link arm: ``actual`` and ``nominal``); ``build(plant, kind)`` returns the (actual,
    nominal) ``PlantModel`` pair of the parsed [plant] section (``plant.arm`` is the
    parsed table) with ``kind``, the number the list gives the arm's kind, in ``header[0]``;
    ``kind`` is the ``PlantKind`` its models run on; ``mujoco`` whether ``plant.engine =
    "mujoco"`` can load it. One entry in ``plants.kinds.ARMS`` makes the arm a scenario
    model and its kind part of the engine (docs/plants.md)."""

    name: str
    table: type | None
    build: Callable[[Any, int], tuple[PlantModel, PlantModel]]
    kind: PlantKind
    mujoco: bool = False
