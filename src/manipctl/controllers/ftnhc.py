"""``ftnhc``: the letter's law without the prescribed-performance gain (eta = sigma = 0).

The ablation of baselines.md section 1: a finite-time nonlinear H-infinity backstepping
law, the closest honest stand-in for the letter's 'FTHC [28]'. It isolates what the adaptive
gain buys. Same kernel as ``ftnhc-ppc`` with ``USE_PPF`` off (packed as 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..kernels import control as kcontrol
from .base import Controller
from .ftnhc_ppc import FtnhcGains


@dataclass(frozen=True)
class FtnhcAblationGains(FtnhcGains):
    USE_PPF: ClassVar[bool] = False

    def state_size(self, n: int) -> int:
        return 0


CONTROLLER = Controller(
    name="ftnhc",
    kind=kcontrol.FTNHC,
    title="Finite-time nonlinear H-infinity backstepping (the letter's law, eta = 0)",
    source="ablation of the letter's law (12)-(15) with the adaptive gain removed",
    equations="(12)-(15) with eta = sigma = 0",
    gains=FtnhcAblationGains,
    requires_funnel=False,
    stand_in_for="FTHC [28]",
)
