"""``ppc-br2014``: conventional prescribed performance control (Bechlioulis-Rovithakis).

Kernel: ``manipctl.kernels.laws.ppc_br2014`` (equations there). Model-free; rho1 is the
scenario's funnel (the same FTPPF as ``ftnhc-ppc``), rho2 the exponential velocity funnel
stated by the gains. Undefined outside the funnel: requires_funnel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels import control as kcontrol
from .base import Controller


@dataclass(frozen=True)
class PpcGains:
    """alpha = -k1 T(e/rho1), tau = -k2 T((e' - alpha)/rho2),
    rho2(t) = (rho2_0 - rho2_inf) exp(-l2 t) + rho2_inf."""

    k1: float = 2.0
    k2: float = 300.0
    rho2_0: float = 10.0
    rho2_inf: float = 1.0
    l2: float = 1.0

    def __post_init__(self):
        for name in ("k1", "k2", "rho2_0", "rho2_inf", "l2"):
            require(getattr(self, name) > 0.0, name, "must be > 0", getattr(self, name))
        require(self.rho2_inf <= self.rho2_0, "rho2_inf", "must not exceed rho2_0",
                self.rho2_inf)

    def pack(self, n: int) -> np.ndarray:
        return np.array([self.k1, self.k2, self.rho2_0, self.rho2_inf, self.l2])


CONTROLLER = Controller(
    name="ppc-br2014",
    kind=kcontrol.PPC_BR2014,
    title="Prescribed performance control with error transformation (Bechlioulis-Rovithakis)",
    source=("C. P. Bechlioulis, G. A. Rovithakis, 'A low-complexity global approximation-free "
            "control scheme with prescribed performance for unknown pure feedback systems', "
            "Automatica 50(4), 2014; transformation from IEEE TAC 53(9), 2008"),
    equations=("xi1 = e/rho1, alpha = -k1 T(xi1), xi2 = (e' - alpha)/rho2, tau = -k2 T(xi2), "
               "T(x) = ln((1+x)/(1-x))"),
    gains=PpcGains,
    requires_funnel=True,
)
