"""``nftsm-yu2005``: non-singular fast terminal sliding mode with a continuous reaching law.

Kernel: ``manipctl.kernels.laws.nftsm_yu2005`` (equations there; the exact form is ours,
after Yu, Yu, Shirinzadeh and Man 2005).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels import control as kcontrol
from .base import Controller


@dataclass(frozen=True)
class NftsmGains:
    """s = e + k1 sig^g1(e) + k2 sig^g2(e'); reaching law -K1 s - K2 sig^r(s)."""

    k1: float = 1.0
    k2: float = 0.1
    g1: float = 2.0
    g2: float = 1.5
    K1: float = 1.0
    K2: float = 20.0
    r: float = 0.5

    def __post_init__(self):
        for name in ("k1", "k2", "K1", "K2"):
            require(getattr(self, name) > 0.0, name, "must be > 0", getattr(self, name))
        require(1.0 < self.g2 < 2.0, "g2", "must lie in (1, 2)", self.g2)
        require(self.g1 > self.g2, "g1", f"must exceed g2 = {self.g2:g}", self.g1)
        require(0.0 < self.r < 1.0, "r", "must lie in (0, 1)", self.r)

    def pack(self, n: int) -> np.ndarray:
        return np.array([self.k1, self.k2, self.g1, self.g2, self.K1, self.K2, self.r])


CONTROLLER = Controller(
    name="nftsm-yu2005",
    kind=kcontrol.NFTSM_YU2005,
    title="Non-singular fast terminal sliding mode, continuous reaching law (Yu et al. form)",
    source=("S. Yu, X. Yu, B. Shirinzadeh, Z. Man, 'Continuous finite-time control for "
            "robotic manipulators with terminal sliding mode', Automatica 41(11):1957-1964, "
            "2005 (form as stated in our kernel; only a reproduction was readable)"),
    equations=("s = e + k1 sig^g1(e) + k2 sig^g2(e'), tau = H0[q''_d - (k2 g2)^-1 "
               "sig^(2-g2)(e')(1 + k1 g1 |e|^(g1-1)) - K1 s - K2 sig^r(s)] + C0 q' + G0"),
    gains=NftsmGains,
    requires_funnel=False,
)
