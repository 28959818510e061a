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


def check_surface(g) -> None:
    """The rules of Feng et al. shared by the NTSM variants: p, q odd, 1 < p/q < 2 (the
    non-singular surface), b, k > 0, the uncertainty bound b0 + b1 |q| + b2 |q'|^2 >= 0."""
    require(g.p > 0 and g.p % 2 == 1, "p", "must be a positive odd integer", g.p)
    require(g.q > 0 and g.q % 2 == 1, "q", "must be a positive odd integer", g.q)
    require(1.0 < g.p / g.q < 2.0, "p", "p/q must lie in (1, 2) (non-singular)", g.p / g.q)
    require(g.b > 0.0, "b", "must be > 0", g.b)
    require(g.k > 0.0, "k", "must be > 0", g.k)
    for name in ("b0", "b1", "b2"):
        require(getattr(g, name) >= 0.0, name, "must be >= 0", getattr(g, name))


@dataclass(frozen=True)
class NtsmGains:
    """s = e + (1/b) sig^(p/q)(e'); switching gain k + b0 + b1 |q| + b2 |q'|^2.

    phi: boundary-layer width (0: the discontinuous sgn of the source).
    """

    p: int = 5
    q: int = 3
    b: float = 8.0
    k: float = 12.0
    b0: float = 1.0
    b1: float = 0.0
    b2: float = 0.0
    phi: float = 0.0005

    MODE = 0

    def __post_init__(self):
        check_surface(self)
        require(self.phi >= 0.0, "phi", "must be >= 0", self.phi)

    def pack(self, n: int) -> np.ndarray:
        return np.array([self.p, self.q, self.b, self.k, self.b0, self.b1, self.b2,
                         self.phi, self.MODE], dtype=np.float64)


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
