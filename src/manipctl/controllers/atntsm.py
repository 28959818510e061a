"""``atntsm``: arctan-smoothed NTSM, OUR stand-in for the letter's 'ATNTSM [34]'.

The letter prints neither [34]'s law nor its gains, and [34] was not available. This is
Feng, Yu and Man's NTSM (``ntsm_feng2002``: surface, equivalent control, bound
rho = b0 + b1 |q| + b2 |q'|^2) with the switching function

    sw(s) = (2/pi) arctan(s / epsilon)

in place of sgn(s). Near s = 0 the switching term is a linear feedback of local gain
(k + rho)(2/pi)/epsilon.

Departures: the whole law is a construction of this project, named as a stand-in and never as
[34]; those of ``ntsm-feng2002`` apply.

Design rule (``design_rule``): the NTSM's (``ntsm_feng2002.surface_rule``), with
epsilon = (2/pi) rho_T / 2, the width whose slope at s = 0 is that of the NTSM's boundary
layer sat(s/phi) with phi = rho_T / 2.

Layer: ``manipctl.controllers`` (a law module); imports ``controllers.base``,
``controllers.design``, ``ntsm_feng2002``, ``config`` and the kernels. Used by the registry
(``controllers/__init__.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels.jit import kernel
from . import design
from .base import Controller
from .ntsm_feng2002 import (
    FENG,
    SURFACE_FIXED,
    SURFACE_RANGES,
    SURFACE_RATIOS,
    SurfaceGains,
    surface_law,
    surface_rule,
)
from .space import Range, Space


@dataclass(frozen=True)
class AtntsmGains(SurfaceGains):
    """``SurfaceGains`` with epsilon, the arctan width; b, k: this law's own tuned
    defaults."""

    b: float = 10.58
    k: float = 4.643
    epsilon: float = 8.432e-05

    def __post_init__(self):
        super().__post_init__()
        require(self.epsilon > 0.0, "epsilon", "must be > 0", self.epsilon)


@kernel
def atntsm(g, inp, s, out, work):
    surface_law(g, inp, out, work, 1)


def design_rule(scenario) -> dict:
    width = 2.0 / np.pi * 0.5 * design.setting(scenario).rho_T
    return {**surface_rule(scenario), "epsilon": design.round_sig(width)}


CONTROLLER = Controller(
    name="atntsm",
    law=atntsm,
    gains=AtntsmGains,
    title="Arctan-smoothed non-singular terminal sliding mode (stand-in, built on Feng et al.)",
    source=FENG + "; sgn replaced by (2/pi) arctan(s/epsilon) (our stand-in, gains ours)",
    equations="as ntsm-feng2002 with sw(s) = (2/pi) arctan(s/epsilon)",
    stand_in_for="ATNTSM [34] (not the original law: [34] is not available)",
    family="ntsm-feng2002",            # Feng et al.'s law with arctan for sgn
    space=Space(ranges={**SURFACE_RANGES, "epsilon": Range(1e-5, 0.05, log=True)},
                fixed=SURFACE_FIXED, ratios=SURFACE_RATIOS),
    design_rule=design_rule,
    gains_origin="tuned: NSGA-II front + CMA-ES seed 0, 76 of 300 feasible",
)
