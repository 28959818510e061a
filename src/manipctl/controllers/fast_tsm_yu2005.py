"""``fast-tsm-yu2005``: fast terminal sliding mode with a continuous reaching law (Yu, Yu,
Shirinzadeh and Man 2005).

S. Yu, X. Yu, B. Shirinzadeh, Z. Man, "Continuous finite-time control for robotic
manipulators with terminal sliding mode", Automatica 41(11):1957-1964, 2005. Only the abstract
was at hand: the reading used is stated here and in docs/laws/fast-tsm-yu2005.md (medium
confidence), without the paper's equation numbers. Per joint, with e = q - q_d:

    sbar = e' + C1 e + C2 sig^r(e),  0 < r < 1                   (the ideal fast TSM)
    beta(e) = sig^r(e)                 if sbar = 0 or |e| > mu
            = r1 e + r2 sgn(e) e^2     otherwise                   (switched near e = 0)
    r1 = (2 - r) mu^(r - 1),  r2 = (r - 1) mu^(r - 2)
    s    = e' + C1 e + C2 beta(e)                                  (the fast TSM)
    tau  = H0 [q''_d - C1 e' - C2 beta'(e) - K1 s - K2 sig^rho(s)] + C0 q' + G0,  0 < rho < 1

r1 and r2 make beta and its slope continuous at |e| = mu (beta = mu^r, beta' = r mu^(r-1)
on both sides). In the band beta' = r1 e' + 2 r2 |e| e' is finite, which removes the
singularity of d/dt sig^r(e) = r |e|^(r-1) e' at e = 0. On the nominal plant the law gives
the continuous finite-time reaching law s' = -K1 s - K2 sig^rho(s); with a lumped disturbance
|w| <= W, |s| settles within min(W/K1, (W/K2)^(1/rho)). On s = 0 (outside the band) the error
reaches zero in t_s = ln((C1 |e0|^(1-r) + C2)/C2) / (C1 (1 - r)).

Departures (of the reading): the reaching terms act inside H0[...] (the nominal closed loop
is then exactly the reaching law; whether the source puts them there could not be checked);
in floating point sbar = 0 practically never holds exactly, so the band |e| <= mu decides
(the source's intent: the quadratic acts off the ideal surface near e = 0). The source's
simulation gains were not found.

Design rule (``design_rule``): r = rho = 1/2; mu = 10 rho_T (a band small against the initial
error, wide against the funnel's final width); C1 = C2 so that the sliding phase from the
largest initial error takes T_s / 2; K2 so that the residual (W/K2)^(1/rho) of s keeps
(|s|/C2)^(1/r) at rho_T / 2, with W the uncertainty bound along the reference
(``design.reference_bound``); K1 = 4 / T_s (the linear part's time constant T_s / 4).

Layer: ``manipctl.controllers`` (a law module); imports ``controllers.base``,
``controllers.design``, ``config`` and the kernels. Used by the registry
(``controllers/__init__.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels.blocks import computed_torque, errors, power, sig
from ..kernels.jit import kernel
from . import design
from .base import Controller, Gains
from .space import Range, Space


@dataclass(frozen=True)
class FastTsmGains(Gains):
    """s = e' + C1 e + C2 beta(e), beta switched for |e| <= mu; reaching law
    -K1 s - K2 sig^rho(s)."""

    C1: float = 0.3238
    C2: float = 2.84
    r: float = 0.495
    mu: float = 0.01072
    K1: float = 0.1415
    K2: float = 8.557
    rho: float = 0.3148

    def __post_init__(self):
        for name in ("C1", "C2", "K1", "K2"):
            require(getattr(self, name) > 0.0, name, "must be > 0", getattr(self, name))
        require(0.0 < self.r < 1.0, "r", "must lie in (0, 1) (terminal exponent)", self.r)
        require(0.0 < self.rho < 1.0, "rho",
                "must lie in (0, 1) (finite-time reaching law)", self.rho)
        require(0.0 < self.mu < 1.0, "mu", "must lie in (0, 1) (a small band around e = 0)",
                self.mu)


G = FastTsmGains.layout()


@kernel
def beta(e, de, c1, c2, r, mu):
    """(beta(e), d/dt beta(e)) of the switched fast TSM (module docstring)."""
    sbar = de + c1 * e + c2 * sig(e, r)
    if sbar == 0.0 or abs(e) > mu:
        return sig(e, r), r * power(abs(e), r - 1.0) * de
    r1 = (2.0 - r) * power(mu, r - 1.0)
    r2 = (r - 1.0) * power(mu, r - 2.0)
    return r1 * e + r2 * np.sign(e) * e * e, r1 * de + 2.0 * r2 * abs(e) * de


@kernel
def fast_tsm_yu2005(g, inp, s, out, work):
    x1, x2, r_acc = work.v[0], work.v[1], work.v[2]
    errors(inp, x1, x2)
    c1, c2, r, mu = g[G.C1, 0], g[G.C2, 0], g[G.r, 0], g[G.mu, 0]
    for i in range(x1.size):
        b, db = beta(x1[i], x2[i], c1, c2, r, mu)
        sl = x2[i] + c1 * x1[i] + c2 * b
        r_acc[i] = (inp.ddqd[i] - c1 * x2[i] - c2 * db - g[G.K1, 0] * sl
                    - g[G.K2, 0] * sig(sl, g[G.rho, 0]))
    computed_torque(inp, r_acc, out.tau)


def sliding_time(c1: float, c2: float, r: float, e0: float) -> float:
    """t_s = ln((C1 |e0|^(1-r) + C2)/C2) / (C1 (1 - r)) on s = 0 from |e0|."""
    return float(np.log((c1 * e0 ** (1.0 - r) + c2) / c2) / (c1 * (1.0 - r)))


def reaching_time(k1: float, k2: float, rho: float, s0: float) -> float:
    """t_r = ln((K1 |s0|^(1-rho) + K2)/K2) / (K1 (1 - rho)) of s' = -K1 s - K2 sig^rho(s)."""
    return float(np.log((k1 * s0 ** (1.0 - rho) + k2) / k2) / (k1 * (1.0 - rho)))


def design_rule(scenario) -> dict:
    st = design.setting(scenario)
    r = rho = 0.5
    mu = 10.0 * st.rho_T
    e0 = np.abs(st.e0)
    # C1 = C2 = c: t_s = ln(|e0|^(1-r) + 1) / (c (1 - r)) = T_s / 2
    c = float(np.log(e0.max() ** (1.0 - r) + 1.0) / ((1.0 - r) * 0.5 * st.T_s))
    w = design.reference_bound(scenario)
    k2 = w / (c * (0.5 * st.rho_T) ** r) ** rho
    k1 = 4.0 / st.T_s
    rs = design.round_sig
    return {"C1": rs(c), "C2": rs(c), "r": r, "mu": rs(mu), "K1": rs(k1), "K2": rs(k2),
            "rho": rho}


CONTROLLER = Controller(
    name="fast-tsm-yu2005",
    law=fast_tsm_yu2005,
    gains=FastTsmGains,
    title="Fast terminal sliding mode, continuous reaching law (Yu, Yu, Shirinzadeh, Man 2005)",
    source=("S. Yu, X. Yu, B. Shirinzadeh, Z. Man, 'Continuous finite-time control for "
            "robotic manipulators with terminal sliding mode', Automatica 41(11):1957-1964, "
            "2005 (abstract only at hand: the reading is stated in the docstring)"),
    equations=("s = e' + C1 e + C2 beta(e), beta = sig^r(e) for |e| > mu, "
               "r1 e + r2 sgn(e) e^2 within; tau = H0[q''_d - C1 e' - C2 beta'(e) - K1 s - "
               "K2 sig^rho(s)] + C0 q' + G0"),
    space=Space(ranges={"C1": Range(0.1, 30.0, log=True), "C2": Range(0.1, 30.0, log=True),
                        "r": Range(0.1, 0.95), "mu": Range(1e-4, 0.5, log=True),
                        "K1": Range(0.1, 100.0, log=True), "K2": Range(0.1, 500.0, log=True),
                        "rho": Range(0.1, 0.95)}),
    design_rule=design_rule,
    gains_origin="tuned: NSGA-II front + CMA-ES seed 0, 10 of 300 feasible",
)
