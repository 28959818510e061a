"""``nftsm-yang2011``: non-singular fast terminal sliding mode (the surface of Yang and Yang
2011) with a continuous reaching law.

L. Yang, J. Yang, "Nonsingular fast terminal sliding-mode control for nonlinear dynamical
systems", Int. J. Robust Nonlinear Control 21(16):1865-1879, 2011. The paper's text was not at
hand: the reading used is stated here and in docs/laws/nftsm-yang2011.md, without the paper's
equation numbers. (Until issue 11 this law was shipped as ``nftsm-yu2005``; its surface is
Yang and Yang's, not Yu et al.'s, which is ``fast-tsm-yu2005``.) With e = q - q_d:

    s   = e + k1 sig^g1(e) + k2 sig^g2(e'),        1 < g2 < 2,  g1 > g2    (the NFTSM)
    tau = H0 [q''_d - (1/(k2 g2)) sig^(2-g2)(e') o (1 + k1 g1 |e|^(g1-1))  (equivalent control)
              - K1 s - K2 sig^r(s)] + C0 q' + G0,  0 < r < 1              (reaching law)

On the nominal plant  s' = -k2 g2 |e'|^(g2-1) o (K1 s + K2 sig^r(s)). All powers of |e| and
|e'| are positive (2 - g2 in (0, 1), g1 - 1 > 0): non-singular. On s = 0,
e' = -sig^(1/g2)((e + k1 sig^g1(e)) / k2), which reaches e = 0 from |e0| in
t = k2^(1/g2) int_0^|e0| (x + k1 x^g1)^(-1/g2) dx.

Departure: the reaching law -K1 s - K2 sig^r(s) is a continuous finite-time reaching law of
the fast-TSM literature, chosen by this project; as read here the source covers the
uncertainty with a switching term.

Design rule (``design_rule``): g1 = 2, g2 = 3/2, k1 = 1, r = 1/2; k2 so that the sliding phase
from the largest initial error takes T_s / 2; K2 so that the residual (W/K2)^(1/r) of s (and so
of e near the target, where s is about e) is rho_T / 2, with W the uncertainty bound along the
reference (``design.reference_bound``); K1 = 4 / T_s (the linear part's time constant
T_s / 4, ignoring the factor k2 g2 |e'|^(g2-1)).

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
from .space import Range, Ratio, Space


@dataclass(frozen=True)
class NftsmGains(Gains):
    """s = e + k1 sig^g1(e) + k2 sig^g2(e'); reaching law -K1 s - K2 sig^r(s)."""

    k1: float = 0.292
    k2: float = 0.1251
    g1: float = 3.854
    g2: float = 1.755
    K1: float = 1.243
    K2: float = 17.84
    r: float = 0.2809

    def __post_init__(self):
        for name in ("k1", "k2", "K1", "K2"):
            require(getattr(self, name) > 0.0, name, "must be > 0", getattr(self, name))
        require(1.0 < self.g2 < 2.0, "g2", "must lie in (1, 2) (non-singular)", self.g2)
        require(self.g1 > self.g2, "g1", f"must exceed g2 = {self.g2:g}", self.g1)
        require(0.0 < self.r < 1.0, "r", "must lie in (0, 1) (finite-time reaching law)",
                self.r)


G = NftsmGains.layout()


@kernel
def nftsm_yang2011(g, inp, s, out, work):
    x1, x2, r_acc = work.v[0], work.v[1], work.v[2]
    errors(inp, x1, x2)
    k1, k2, g1, g2 = g[G.k1, 0], g[G.k2, 0], g[G.g1, 0], g[G.g2, 0]
    for i in range(x1.size):
        sl = x1[i] + k1 * sig(x1[i], g1) + k2 * sig(x2[i], g2)
        eq = sig(x2[i], 2.0 - g2) * (1.0 + k1 * g1 * power(abs(x1[i]), g1 - 1.0)) / (k2 * g2)
        r_acc[i] = inp.ddqd[i] - eq - g[G.K1, 0] * sl - g[G.K2, 0] * sig(sl, g[G.r, 0])
    computed_torque(inp, r_acc, out.tau)


def sliding_time(k1: float, k2: float, g1: float, g2: float, e0: float) -> float:
    """Time from |e0| to 0 on s = 0 (module docstring), by Gauss-Legendre quadrature after
    the substitution x = e0 u^(g2/(g2-1)), which removes the integrable singularity at 0."""
    p = g2 / (g2 - 1.0)
    u, w = np.polynomial.legendre.leggauss(200)
    u = 0.5 * (u + 1.0)
    x = e0 * u**p
    integrand = (x + k1 * x**g1) ** (-1.0 / g2) * e0 * p * u ** (p - 1.0)
    return float(k2 ** (1.0 / g2) * 0.5 * np.sum(w * integrand))


def design_rule(scenario) -> dict:
    st = design.setting(scenario)
    k1, g1, g2, r = 1.0, 2.0, 1.5, 0.5
    e0 = float(np.max(np.abs(st.e0)))
    # sliding_time scales as k2^(1/g2): k2 = (T_s/2 / t(k2 = 1))^g2
    k2 = (0.5 * st.T_s / sliding_time(k1, 1.0, g1, g2, e0)) ** g2
    w = design.reference_bound(scenario)
    big_k2 = w / (0.5 * st.rho_T) ** r
    big_k1 = 4.0 / st.T_s
    rs = design.round_sig
    return {"k1": k1, "k2": rs(k2), "g1": g1, "g2": g2, "K1": rs(big_k1), "K2": rs(big_k2),
            "r": r}


CONTROLLER = Controller(
    name="nftsm-yang2011",
    law=nftsm_yang2011,
    gains=NftsmGains,
    title="Non-singular fast terminal sliding mode (Yang and Yang 2011 surface), continuous "
          "reaching law",
    source=("L. Yang, J. Yang, 'Nonsingular fast terminal sliding-mode control for nonlinear "
            "dynamical systems', Int. J. Robust Nonlinear Control 21(16):1865-1879, 2011 "
            "(surface; the continuous reaching law is this project's choice)"),
    equations=("s = e + k1 sig^g1(e) + k2 sig^g2(e'), tau = H0[q''_d - (k2 g2)^-1 "
               "sig^(2-g2)(e')(1 + k1 g1 |e|^(g1-1)) - K1 s - K2 sig^r(s)] + C0 q' + G0"),
    space=Space(ranges={"k1": Range(0.05, 20.0, log=True), "k2": Range(0.002, 10.0, log=True),
                        "g1": Range(1.06, 5.8), "g2": Range(1.05, 1.95),
                        "K1": Range(0.05, 100.0, log=True), "K2": Range(0.5, 1000.0, log=True),
                        "r": Range(0.1, 0.95)},
                ratios=(Ratio("g1", "g2", 1.0, 3.0),)),          # g1 > g2
    design_rule=design_rule,
    gains_origin="tuned: NSGA-II front + CMA-ES seed 0, 3 of 300 feasible",
)
