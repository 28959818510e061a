"""``ftnhc-ppc``: the letter's controller, eqs. (12)-(15) with the FTPPF (10).

Kernel: ``manipctl.kernels.laws.ftnhc_ppc``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..config import require
from ..kernels import control as kcontrol
from .base import Controller


@dataclass(frozen=True)
class FtnhcGains:
    """Gains of eqs. (12)-(15); defaults are Section IV's. ``USE_PPF`` (packed last) says
    whether the law uses the prescribed-performance gain eta; the ablation turns it off."""

    USE_PPF: ClassVar[bool] = True

    alpha: float = 0.95
    w1: float = 1.0
    w2: float = 1.0
    gamma: float = 0.8
    beta: float = 0.001
    k0: float = 3.0
    k1: float = 0.7
    k2: float = 0.7

    def __post_init__(self):
        require(0.0 < self.alpha < 1.0, "alpha", "must lie in (0, 1)", self.alpha)
        for name in ("w1", "w2", "gamma", "beta", "k1", "k2"):
            value = getattr(self, name)
            require(value > 0.0, name, "must be > 0", value)
        require(self.k0 > 0.5 + self.w2**2 / 2, "k0",
                f"must exceed 1/2 + w2^2/2 = {0.5 + self.w2**2 / 2:g} (Theorem 1)", self.k0)
        require(self.k0 - 0.5 >= self.w1**2 / 2, "k0",
                f"must satisfy k0 - 1/2 >= w1^2/2 = {self.w1**2 / 2:g} (proof, eq. 22)",
                self.k0)

    @property
    def c(self) -> float:
        """The damping coefficient of (15): 1/(2 gamma^2) + w2^2/2 + 1/2."""
        return 1.0 / (2.0 * self.gamma**2) + self.w2**2 / 2 + 0.5

    def pack(self, n: int) -> np.ndarray:
        return np.array([self.alpha, self.w1, self.w2, self.gamma, self.beta,
                         self.k0, self.k1, self.k2, 1.0 if self.USE_PPF else 0.0])

    def state_size(self, n: int) -> int:
        return n


CONTROLLER = Controller(
    name="ftnhc-ppc",
    kind=kcontrol.FTNHC_PPC,
    title="Finite-time nonlinear H-infinity backstepping with prescribed performance",
    source=("the letter: 'Finite-time nonlinear H-infinity control of robot manipulators "
            "with prescribed performance'"),
    equations="virtual control (12)-(13), control law (15) (notes, section 1), FTPPF (10)",
    gains=FtnhcGains,
    requires_funnel=True,
)
