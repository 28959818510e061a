"""The immutable plant model that the kernels read.

A ``PlantModel`` is parameters only (no state): the packed header and parameter vector that
``manipctl.kernels.plant`` dispatches on, plus the names and limits that reports and
actuators need. Algorithms on it are plain functions (``manipctl.dynamics``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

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

    @property
    def kind(self) -> int:
        return int(self.header[0])

    @property
    def dof(self) -> int:
        return int(self.header[1])

    def kernel_arrays(self):
        """Writable copies (header, params, workspace) for a kernel call."""
        return (np.array(self.header), np.array(self.params),
                np.zeros(self.workspace_shape))
