"""``hinf-chen1994``: the nonlinear H-infinity tracking law of Chen, Lee and Feng (1994).

Kernel: ``manipctl.kernels.laws.hinf_chen1994`` (equations there). A published law of the
FTHC family, asymptotic rather than finite-time; with scalar weights T11 cancels from the
torque, so the gains that matter are r (r < gamma^2) and the surface slope q2/q1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels import control as kcontrol
from .base import Controller


@dataclass(frozen=True)
class HinfChenGains:
    """R = r I, Q1 = q1 I, Q2 = q2 I, attenuation level gamma (r < gamma^2)."""

    r: float = 0.05
    q1: float = 1.0
    q2: float = 5.0
    gamma: float = 0.8

    def __post_init__(self):
        for name in ("r", "q1", "q2", "gamma"):
            require(getattr(self, name) > 0.0, name, "must be > 0", getattr(self, name))
        require(self.r < self.gamma**2, "r",
                f"must be < gamma^2 = {self.gamma**2:g} (R^-1 - gamma^-2 I > 0)", self.r)

    def pack(self, n: int) -> np.ndarray:
        return np.array([self.r, self.q1, self.q2, self.gamma])


CONTROLLER = Controller(
    name="hinf-chen1994",
    kind=kcontrol.HINF_CHEN1994,
    title="Nonlinear H-infinity tracking control (Chen, Lee and Feng 1994)",
    source=("B.-S. Chen, T.-S. Lee, J.-H. Feng, 'A nonlinear H-infinity control design in "
            "robotic systems under parameter perturbation and external disturbance', "
            "Int. J. Control 59(2):439-461, 1994"),
    equations=("s = T11 e' + T12 e, u* = -R^-1 s, tau = H0[q''_d - T11^-1 T12 e' - "
               "T11^-1 H0^-1 (C0 s - u*)] + C0 q' + G0 (scalar weights)"),
    gains=HinfChenGains,
    requires_funnel=False,
    stand_in_for="FTHC [28] (a published H-infinity law of that family)",
)
