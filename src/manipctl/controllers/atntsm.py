"""``atntsm``: arctan-smoothed NTSM, OUR stand-in for the letter's 'ATNTSM [34]'.

The letter does not print [34]'s law. This is Feng, Yu and Man's NTSM with sgn(s) replaced
by (2/pi) arctan(s/epsilon) (baselines.md section 3); the gains are ours (tuned by the rule
of ``manipctl tune``). Kernel: ``manipctl.kernels.laws.ntsm_feng2002``, switching mode 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels import control as kcontrol
from .base import Controller
from .ntsm_feng2002 import FENG, SurfaceGains


@dataclass(frozen=True)
class AtntsmGains(SurfaceGains):
    """``SurfaceGains`` with epsilon, the arctan width."""

    epsilon: float = 0.0005

    def __post_init__(self):
        super().__post_init__()
        require(self.epsilon > 0.0, "epsilon", "must be > 0", self.epsilon)

    def pack(self, n: int) -> np.ndarray:
        return self._pack(self.epsilon, 1)


CONTROLLER = Controller(
    name="atntsm",
    kind=kcontrol.ATNTSM,
    title="Arctan-smoothed non-singular terminal sliding mode (stand-in, built on Feng et al.)",
    source=FENG + "; sgn replaced by (2/pi) arctan(s/epsilon) (our stand-in, gains ours)",
    equations=("as ntsm-feng2002 with sw(s) = (2/pi) arctan(s/epsilon)"),
    gains=AtntsmGains,
    requires_funnel=False,
    stand_in_for="ATNTSM [34] (not the original law: [34] is not available)",
)
