"""``ppc-br2014``: low-complexity prescribed performance control (Bechlioulis-Rovithakis).

C. P. Bechlioulis, G. A. Rovithakis, "A low-complexity global approximation-free control
scheme with prescribed performance for unknown pure feedback systems", Automatica 50(4),
2014 (the error transformation: IEEE TAC 53(9), 2008). The paper's text was not at hand: the
reading used is the standard form of the scheme (docs/laws/ppc-br2014.md), without its
equation numbers. Model-free, per joint:

    xi1 = e / rho1(t),             alpha = -k1 T(xi1),    T(x) = ln((1 + x)/(1 - x))
    xi2 = (e' - alpha) / rho2(t),  tau   = -k2 T(xi2)
    rho2(t) = (rho2_0 - rho2_inf) exp(-l2 t) + rho2_inf

The scheme's theorem needs the initial state inside every funnel, |xi1(0)| < 1 and
|xi2(0)| < 1 (``conditions``), and then keeps both funnels for any k1, k2 > 0 in continuous
time: the gains shape only the size of the control and the motion inside the funnels. T is
undefined for |xi| >= 1: the law then returns NaN, which the loop reports as ``diverged``
(the law also uses the funnel, so |xi1| >= 1 stops the run as ``left_funnel`` first).

Departures: rho1 is the scenario's funnel (the letter's FTPPF, so both prescribed-performance
laws are judged on one specification), not an exponential one; the scheme is stated for a
single input (as read) and is applied joint by joint to the coupled arm, which relies on H^-1
being positive definite; the gains come from the engineering rules below, which the
continuous-time theorem does not need.

Design rules (``design_rule``; lambda(H0) over the configurations, T_c = 1/control.rate_hz or
1 ms, xi2_bar = 1/2):
  R1 k1: alpha(0) = e'(0) as closely as one gain allows (the k1 minimizing
     max_i |e_i'(0) + k1 T(xi1_i(0))|), so the velocity funnel starts with a small error;
  R2 rho2_0 = max(2 max|e'(0) - alpha(0)|, max|e'(0)|): it holds the initial velocity
     error twice over;
  R4 k2 = tau_ref / T(xi2_bar): the largest nominal torque along the reference at
     |xi2| = xi2_bar, raised if need be to the smallest k2 for which R3 can hold at t = 0
     (where rho2 = rho2_0 whatever l2);
  R5 rho2_inf = 2 k2 T_c / (0.5 lambda_min (1 - xi2_bar^2)): the sampled inner loop's
     gain a T_c at the final width stays at 1/2;
  R3 l2: the smallest rate for which the inner loop's rate a(t) = 2 k2 / (rho2(t) lambda_max)
     is at least N = 4 times the funnel's contraction rate |rho1'/rho1|(t) on [0, T_s).
Gains that break R3 (for example k2 = 300, rho2_0 = 10, rho2_inf = 1, l2 = 1: margin 0.46 at
t = 0.75 s on the paper scenario) lose the velocity funnel where rho1 contracts fastest, at an
instant that does not move with the step (``inner_loop_margin``).

Layer: ``manipctl.controllers`` (a law module); imports ``controllers.base``,
``controllers.design``, ``config``, ``errors`` and the kernels. Used by the registry and the
report (``inner_loop_margin``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..errors import ConfigError
from ..kernels.blocks import errors
from ..kernels.jit import kernel
from . import design
from .base import Controller, Gains
from .space import Range, Ratio, Space

#: R3's factor between the inner loop's rate and the funnel's contraction rate
INNER_LOOP_FACTOR = 4.0
#: R4/R5's working point of the transformed velocity error
XI2_BAR = 0.5
#: the sampling period of R5 for a continuous scenario (s)
DEFAULT_PERIOD = 1e-3


@dataclass(frozen=True)
class PpcGains(Gains):
    """alpha = -k1 T(e/rho1), tau = -k2 T((e' - alpha)/rho2),
    rho2(t) = (rho2_0 - rho2_inf) exp(-l2 t) + rho2_inf."""

    k1: float = 0.8
    k2: float = 100.0
    rho2_0: float = 1.0
    rho2_inf: float = 0.01
    l2: float = 10.0

    def __post_init__(self):
        for name in ("k1", "k2", "rho2_0", "rho2_inf", "l2"):
            require(getattr(self, name) > 0.0, name, "must be > 0", getattr(self, name))
        require(self.rho2_inf <= self.rho2_0, "rho2_inf", "must not exceed rho2_0",
                self.rho2_inf)

    def rho2(self, t):
        return (self.rho2_0 - self.rho2_inf) * np.exp(-self.l2 * np.asarray(t)) + self.rho2_inf


G = PpcGains.layout()


@kernel
def transform(x):
    if abs(x) >= 1.0:
        return np.nan
    return np.log((1.0 + x) / (1.0 - x))


@kernel
def ppc_br2014(g, inp, s, out, work):
    x1, x2 = work.v[0], work.v[1]
    errors(inp, x1, x2)
    rho2 = (g[G.rho2_0, 0] - g[G.rho2_inf, 0]) * np.exp(-g[G.l2, 0] * inp.t) + g[G.rho2_inf, 0]
    for i in range(x1.size):
        alpha = -g[G.k1, 0] * transform(x1[i] / inp.rho[i])
        out.tau[i] = -g[G.k2, 0] * transform((x2[i] - alpha) / rho2)


# ---------------------------------------------------------------------- design
def initial_velocity_error(setting, k1: float) -> np.ndarray:
    """e'(0) - alpha(0) per joint, alpha(0) = -k1 T(e(0)/rho1(0))."""
    return setting.de0 + k1 * design.transform(setting.e0 / setting.rho[0])


def conditions(scenario, gains) -> None:
    """The theorem's condition on the gains for this scenario: the initial velocity error
    inside the velocity funnel, |xi2(0)| < 1. A ConfigError naming the key otherwise."""
    v0 = float(np.max(np.abs(initial_velocity_error(design.setting(scenario), gains.k1))))
    if not v0 < gains.rho2_0:
        raise ConfigError(f"controllers.ppc-br2014.rho2_0: must exceed the initial velocity "
                          f"error max|e'(0) - alpha(0)| = {v0:.4g} with k1 = {gains.k1:g} "
                          f"(|xi2(0)| < 1, the scheme's condition) (got {gains.rho2_0!r})")


def inner_loop_margin(scenario, gains) -> tuple[float, float]:
    """(min over [0, T_s) of a(t) / |rho1'/rho1|(t), the instant of it): rule R3's ratio,
    a(t) = 2 k2 / (rho2(t) lambda_max(H0))."""
    st = design.setting(scenario)
    a = 2.0 * gains.k2 / (gains.rho2(st.t_funnel) * st.lambda_max)
    ratio = a / np.maximum(st.contraction, 1e-300)
    k = int(np.argmin(ratio))
    return float(ratio[k]), float(st.t_funnel[k])


def design_rule(scenario) -> dict:
    st = design.setting(scenario)
    period = 1.0 / scenario.control.rate_hz if scenario.control.rate_hz else DEFAULT_PERIOD
    t1 = design.transform(st.e0 / st.rho[0])
    # R1: minimize the convex max_i |e_i'(0) + k1 T_i| over k1 >= 0 (ternary search)
    lo, hi = 0.0, 1e3
    for _ in range(200):
        a, b = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        fa, fb = (np.max(np.abs(st.de0 + k * t1)) for k in (a, b))
        lo, hi = (lo, b) if fa <= fb else (a, hi)
    k1 = design.round_sig(max(0.5 * (lo + hi), 1e-3))
    v0 = float(np.max(np.abs(initial_velocity_error(st, k1))))
    rho2_0 = max(2.0 * v0, float(np.max(np.abs(st.de0))))                          # R2
    k2 = max(st.tau_ref_peak / float(design.transform(XI2_BAR)),                   # R4
             INNER_LOOP_FACTOR * st.lambda_max * st.contraction[0] * rho2_0 / 2.0)
    rho2_inf = 2.0 * k2 * period / (0.5 * st.lambda_min * (1.0 - XI2_BAR**2))      # R5
    rho2_inf = min(rho2_inf, rho2_0)
    limit = 2.0 * k2 / (INNER_LOOP_FACTOR * st.lambda_max * np.maximum(st.contraction, 1e-300))

    def rate_margin(l2):                                                           # R3
        rho2 = (rho2_0 - rho2_inf) * np.exp(-l2 * st.t_funnel) + rho2_inf
        return float(np.min(limit - rho2))
    l2 = design.bisect(rate_margin, 1e-3, 1e3)
    rs = design.round_sig
    return {"k1": k1, "k2": rs(k2), "rho2_0": rs(rho2_0), "rho2_inf": rs(rho2_inf),
            "l2": rs(l2 * 1.0001)}


CONTROLLER = Controller(
    name="ppc-br2014",
    law=ppc_br2014,
    gains=PpcGains,
    title="Prescribed performance control with error transformation (Bechlioulis-Rovithakis)",
    source=("C. P. Bechlioulis, G. A. Rovithakis, 'A low-complexity global approximation-free "
            "control scheme with prescribed performance for unknown pure feedback systems', "
            "Automatica 50(4), 2014; transformation from IEEE TAC 53(9), 2008"),
    equations=("xi1 = e/rho1, alpha = -k1 T(xi1), xi2 = (e' - alpha)/rho2, tau = -k2 T(xi2), "
               "T(x) = ln((1+x)/(1-x))"),
    uses_funnel=True,
    space=Space(ranges={"k1": Range(0.05, 20.0, log=True), "k2": Range(1.0, 3000.0, log=True),
                        "rho2_0": Range(0.1, 30.0, log=True),
                        "rho2_inf": Range(1e-3, 10.0, log=True),
                        "l2": Range(0.05, 200.0, log=True)},
                ratios=(Ratio("rho2_inf", "rho2_0", 0.0, 1.0),)),  # rho2_inf < rho2_0
    design_rule=design_rule,
    gains_origin="tuned: NSGA-II front + CMA-ES seed 0, 5 of 300 feasible",
)
