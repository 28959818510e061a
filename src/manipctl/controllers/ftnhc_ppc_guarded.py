"""``ftnhc-ppc-guarded``: the letter's law with a bounded adaptive gain (opt-in).

Rule: eta_i' = sigma_i (1 - eta_i/eta_max)_+ and the virtual control (12) uses
k0 + min(eta_i, eta_max) (kernel: ``manipctl.kernels.laws.ftnhc_ppc_guarded``). Everything
else is the letter's (12)-(15). Choose eta_max below about 1/T_s - k0 - c for a controller
sampled at period T_s (the position loop's gain times T_s stays below 1, half the forward
Euler limit, which leaves room for a one-sample delay).

What it gives up: the letter's funnel argument rests on eta growing without bound as
|x1| -> rho; with eta capped, the funnel is kept only while the lumped disturbance is small
enough for the gain k0 + eta_max, i.e. the guarantee becomes practical (bounded error of
order |w| / (c (k0 + eta_max))), not prescribed for every disturbance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels import control as kcontrol
from .base import Controller
from .ftnhc_ppc import FtnhcGains


@dataclass(frozen=True)
class GuardedGains(FtnhcGains):
    """The letter's gains plus the cap of the adaptive gain."""

    eta_max: float = 1000.0

    def __post_init__(self):
        super().__post_init__()
        require(self.eta_max > 0.0, "eta_max", "must be > 0", self.eta_max)

    def pack(self, n: int) -> np.ndarray:
        return np.append(super().pack(n), self.eta_max)


CONTROLLER = Controller(
    name="ftnhc-ppc-guarded",
    kind=kcontrol.FTNHC_PPC_GUARDED,
    title="The letter's law with a bounded adaptive gain (sampled-data guard)",
    source="this project: the letter's (12)-(15) with eta' = sigma (1 - eta/eta_max)_+",
    equations="(12)-(15), FTPPF (10); adaptation law replaced by a smooth saturation",
    gains=GuardedGains,
    requires_funnel=True,
)
