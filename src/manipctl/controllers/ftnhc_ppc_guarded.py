"""``ftnhc-ppc-guarded``: the letter's law with a bounded adaptive gain (opt-in variant).

The letter's eta' = sigma = 1/(rho - |x1|) grows without bound: about 1/rho_T per second
once rho = rho_T (docs/reading/letter.md, section 3). The position loop then has the
gain k0 + eta, and a controller sampled at period T_s is unstable once (k0 + eta + c) T_s
exceeds about 2. This variant keeps everything of (12)-(15) except the adaptation law, which
saturates smoothly:

    eta_i' = sigma_i (1 - eta_i / eta_max)_+ ,   gain used in phi: k0 + min(eta_i, eta_max)

so 0 <= eta_i < eta_max (also under forward Euler while T_s sigma_i < 1; the clamp covers the
rest). phi' is the exact derivative of the phi actually used: its -eta' x1 term uses the
saturated eta', not sigma. Choose eta_max below about 1/T_s - k0 - c for a controller sampled
at period T_s (the position loop's gain times T_s stays below 1, half the forward-Euler
limit, which leaves room for a one-sample delay).

What it gives up: the letter's funnel argument rests on eta growing without bound as
|x1| -> rho; with eta capped, the funnel is kept only while the lumped disturbance is small
enough for the gain k0 + eta_max: the guarantee becomes practical (a bounded error of order
|w| / (c (k0 + eta_max))), not prescribed for every disturbance.

Layer: ``manipctl.controllers`` (a law module); imports ``controllers.base``,
``controllers.design``, the blocks of ``ftnhc_ppc``, ``config`` and the kernels. Used by the
registry (``controllers/__init__.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config import require
from ..kernels.blocks import errors
from ..kernels.jit import kernel
from .base import Controller
from .ftnhc_ppc import (
    FtnhcGains,
    backstepping,
    funnel_rate,
    letter_l2,
    letter_metrics,
    virtual_control,
)


@dataclass(frozen=True)
class GuardedGains(FtnhcGains):
    """The letter's gains plus the cap of the adaptive gain."""

    eta_max: float = 1000.0

    def __post_init__(self):
        super().__post_init__()
        require(self.eta_max > 0.0, "eta_max", "must be > 0", self.eta_max)


G = GuardedGains.layout()


@kernel
def ftnhc_ppc_guarded(g, inp, s, out, work):
    v = work.v
    x1, x2, phi, phi_dot, r, eta, rate, sigma = v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7]
    eta_max = g[G.eta_max, 0]
    errors(inp, x1, x2)
    funnel_rate(x1, inp.rho, sigma)
    for i in range(x1.size):
        eta[i] = min(max(s[i], 0.0), eta_max)
        rate[i] = sigma[i] * max(0.0, 1.0 - s[i] / eta_max)
        out.ds[i] = rate[i]
    virtual_control(g, x1, x2, eta, rate, True, phi, phi_dot)
    backstepping(g, inp, x2, phi, phi_dot, r, out.tau, out.signals[0])


def design_rule(scenario) -> dict:
    """eta_max = 1/T_c - k0 - c for the sampling period T_c (1/control.rate_hz, else 1 ms)
    and the scenario's other gains (the letter's): the module docstring's bound. A
    continuous scenario gets the period of the comparison's sampled-data column."""
    from .design import round_sig

    g = scenario.gains("ftnhc-ppc-guarded")
    period = 1.0 / scenario.control.rate_hz if scenario.control.rate_hz else 1e-3
    return {"eta_max": round_sig(1.0 / period - g.k0 - g.c)}


CONTROLLER = Controller(
    name="ftnhc-ppc-guarded",
    law=ftnhc_ppc_guarded,
    gains=GuardedGains,
    title="The letter's law with a bounded adaptive gain (sampled-data guard)",
    source="this project: the letter's (12)-(15) with eta' = sigma (1 - eta/eta_max)_+",
    equations="(12)-(15), FTPPF (10); adaptation law replaced by a smooth saturation",
    state=("eta",),
    adaptive_gain="eta",
    signals=("xi",),
    uses_funnel=True,
    design_rule=design_rule,
    # no search space: the letter's gains with eta_max from the sampling period (the design
    # rule); tuning it would make it another law than the guard it is
    gains_origin="default: the letter's gains and eta_max = 1000 (ours)",
    metrics=letter_metrics,
    performance=letter_l2,
)
