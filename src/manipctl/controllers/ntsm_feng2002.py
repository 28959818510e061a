"""``ntsm-feng2002``: non-singular terminal sliding mode control (Feng, Yu and Man 2002).

Kernel: ``manipctl.kernels.laws.ntsm_feng2002`` (equations there), switching mode 0:
sgn(s), or the boundary layer sat(s/phi) when ``phi > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels import control as kcontrol
from .base import Controller

FENG = ("Y. Feng, X. Yu, Z. Man, 'Non-singular terminal sliding mode control of rigid "
        "manipulators', Automatica 38(12):2159-2167, 2002")


@dataclass(frozen=True)
class SurfaceGains:
    """The NTSM surface and switching gains shared by ``ntsm-feng2002`` and ``atntsm``:
    s = e + (1/b) sig^(p/q)(e'), switching gain k + b0 + b1 |q| + b2 |q'|^2, with p, q odd
    and 1 < p/q < 2 (the non-singular surface), b, k > 0 and b0, b1, b2 >= 0."""

    p: int = 5
    q: int = 3
    b: float = 8.0
    k: float = 12.0
    b0: float = 1.0
    b1: float = 0.0
    b2: float = 0.0

    def __post_init__(self):
        require(self.p > 0 and self.p % 2 == 1, "p", "must be a positive odd integer", self.p)
        require(self.q > 0 and self.q % 2 == 1, "q", "must be a positive odd integer", self.q)
        require(1.0 < self.p / self.q < 2.0, "p", "p/q must lie in (1, 2) (non-singular)",
                self.p / self.q)
        require(self.b > 0.0, "b", "must be > 0", self.b)
        require(self.k > 0.0, "k", "must be > 0", self.k)
        for name in ("b0", "b1", "b2"):
            require(getattr(self, name) >= 0.0, name, "must be >= 0", getattr(self, name))

    def _pack(self, width: float, mode: int) -> np.ndarray:
        """The kernel's layout: p, q, b, k, b0, b1, b2, switching width, switching mode."""
        return np.array([self.p, self.q, self.b, self.k, self.b0, self.b1, self.b2,
                         width, mode], dtype=np.float64)


@dataclass(frozen=True)
class NtsmGains(SurfaceGains):
    """``SurfaceGains`` with phi, the boundary-layer width (0: the source's sgn)."""

    phi: float = 0.0005

    def __post_init__(self):
        super().__post_init__()
        require(self.phi >= 0.0, "phi", "must be >= 0", self.phi)

    def pack(self, n: int) -> np.ndarray:
        return self._pack(self.phi, 0)


CONTROLLER = Controller(
    name="ntsm-feng2002",
    kind=kcontrol.NTSM_FENG2002,
    title="Non-singular terminal sliding mode control (Feng, Yu and Man 2002)",
    source=FENG,
    equations=("s = e + (1/b) sig^(p/q)(e'), tau = H0[q''_d - b (q/p) sig^(2-p/q)(e')] "
               "+ C0 q' + G0 - (k + rho) H0 sw(s), sw = sgn or sat(s/phi)"),
    gains=NtsmGains,
    requires_funnel=False,
)
