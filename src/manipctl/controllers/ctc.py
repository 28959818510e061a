"""``ctc``: computed torque on the nominal model. Kernel: ``manipctl.kernels.laws.ctc``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels import control as kcontrol
from .base import Controller


@dataclass(frozen=True)
class CtcGains:
    """Kp = kp I, Kd = kd I."""

    kp: float = 16.0
    kd: float = 8.0

    def __post_init__(self):
        require(self.kp > 0.0, "kp", "must be > 0", self.kp)
        require(self.kd > 0.0, "kd", "must be > 0", self.kd)

    def pack(self, n: int) -> np.ndarray:
        return np.array([self.kp, self.kd])


CONTROLLER = Controller(
    name="ctc",
    kind=kcontrol.CTC,
    title="Computed torque (textbook baseline)",
    source=("M. W. Spong, S. Hutchinson, M. Vidyasagar, 'Robot Modeling and Control', "
            "Wiley, 2006, section 8.3"),
    equations="tau = H0 (q''_d - Kd e' - Kp e) + C0 q' + G0",
    gains=CtcGains,
    requires_funnel=False,
)
