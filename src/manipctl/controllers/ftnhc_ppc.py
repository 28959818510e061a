"""``ftnhc-ppc``: the letter's finite-time nonlinear H-infinity law with prescribed
performance, eqs. (12)-(15) with the FTPPF (10).

Virtual control (12)-(13), control law (15) as read in docs/reading/letter.md, section 1:
    sigma_i = 1/(rho_i - |x1_i|),  eta_i' = sigma_i,  phibar = k1 sig^alpha(x1)
    phi  = -(eta + k0) o x1 - (x1 o phibar o phibar) / S,  S = sqrt(|x1 o phibar|^2 + beta^2)
    xi   = x2 - phi
    tau_n = C0 q' + G0 + H0 (-k2 sig^alpha(xi) + q''_d + phi' - c xi),
    c    = 1/(2 gamma^2) + w2^2/2 + 1/2
with phi' in closed form (docs/reading/letter.md, section 2). The blocks below
(``funnel_rate``, ``virtual_control``, ``backstepping``) also build the ablation ``ftnhc``
and the variant ``ftnhc-ppc-guarded``.

Law-specific metrics (``letter_metrics``): the letter's performance vector
z = [w1 x1; w2 xi] (eq. 21), its running L2 ratio against gamma, and the bound that Lemma 1
integrates to, int |z|^2 <= gamma^2 int |w|^2 + 2 V(0) + 2 beta t.

Layer: ``manipctl.controllers`` (a law module); imports ``controllers.base``, ``config``,
``metrics`` (foundation) and the kernels. Used by the registry, ``ftnhc`` and
``ftnhc_ppc_guarded``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels.blocks import computed_torque, errors, power, sig
from ..kernels.jit import kernel
from .base import Controller, Gains
from .space import Range, Space

LETTER = ("the letter: 'Finite-time nonlinear H-infinity control of robot manipulators "
          "with prescribed performance'")


@dataclass(frozen=True)
class FtnhcGains(Gains):
    """Gains of eqs. (12)-(15); the defaults are Section IV's."""

    alpha: float = 0.95
    w1: float = 1.0
    w2: float = 1.0
    gamma: float = 0.8
    beta: float = 0.001
    k0: float = 3.0
    k1: float = 0.7
    k2: float = 0.7

    def __post_init__(self):
        require(0.0 < self.alpha < 1.0, "alpha", "must lie in (0, 1)", self.alpha)
        for name in ("w1", "w2", "gamma", "beta", "k1", "k2"):
            value = getattr(self, name)
            require(value > 0.0, name, "must be > 0", value)
        # w * w, not w**2: a huge weight gives inf (refused) where ** raises OverflowError
        w1_sq, w2_sq = self.w1 * self.w1, self.w2 * self.w2
        require(self.k0 > 0.5 + w2_sq / 2, "k0",
                f"must exceed 1/2 + w2^2/2 = {0.5 + w2_sq / 2:g} (Theorem 1)", self.k0)
        require(self.k0 - 0.5 >= w1_sq / 2, "k0",
                f"must satisfy k0 - 1/2 >= w1^2/2 = {w1_sq / 2:g} (proof, eq. 22)", self.k0)

    @property
    def c(self) -> float:
        """The damping coefficient of (15): 1/(2 gamma^2) + w2^2/2 + 1/2."""
        gamma_sq = self.gamma * self.gamma      # products, not **: inf, never OverflowError
        return (0.5 / gamma_sq if gamma_sq > 0.0 else math.inf) + self.w2 * self.w2 / 2 + 0.5


G = FtnhcGains.layout()


@kernel
def funnel_rate(x1, rho, sigma):
    """sigma_i = 1/(rho_i - |x1_i|), the letter's eta_i'."""
    for i in range(x1.size):
        sigma[i] = 1.0 / (rho[i] - abs(x1[i]))


@kernel
def virtual_control(g, x1, x2, eta, eta_dot, use_eta, phi, phi_dot):
    """phi of eq. (12) and its closed-form time derivative, with x1' = x2 and the given eta'.

    With a_i = k1^2 x1_i |x1_i|^(2 alpha) and b_j^2 = k1^2 |x1_j|^(2 + 2 alpha):
        phi_i' = -eta_i' x1_i - (eta_i + k0) x2_i - a_i'/S + a_i S'/S^2,  S' = sum (b_j^2)'/(2S)
    Every power of |x1| is positive: no singularity at x1_i = 0 (Remark 3). Without the
    adaptive gain (``use_eta`` False: the ablation) eta and eta' are not read.
    """
    n = x1.size
    alpha, beta, k0, k1 = g[G.alpha, 0], g[G.beta, 0], g[G.k0, 0], g[G.k1, 0]
    k1sq = k1 * k1
    s2 = beta * beta
    ds2 = 0.0
    for j in range(n):
        ax = abs(x1[j])
        pw2 = power(ax, 2.0 * alpha)       # |x1|^(2 alpha), kept in phi_dot until used
        phi_dot[j] = pw2
        b2 = k1sq * ax * ax * pw2          # (x1_j phibar_j)^2
        s2 += b2
        # (b_j^2)' = k1^2 (2 + 2 alpha) |x1|^(1 + 2 alpha) sgn(x1) x2 = (2 + 2 alpha) b2 x2 / x1
        ds2 += k1sq * (2.0 + 2.0 * alpha) * x1[j] * pw2 * x2[j]
    s = np.sqrt(s2)
    inv_s = 1.0 / s
    s_dot = 0.5 * ds2 * inv_s
    for i in range(n):
        pw2 = phi_dot[i]
        a_i = k1sq * x1[i] * pw2                           # x1 phibar^2
        a_dot = k1sq * (2.0 * alpha + 1.0) * pw2 * x2[i]
        rate = eta_dot[i] if use_eta else 0.0
        gain = eta[i] + k0 if use_eta else k0
        phi[i] = -gain * x1[i] - a_i * inv_s
        phi_dot[i] = -rate * x1[i] - gain * x2[i] - a_dot * inv_s + a_i * s_dot * inv_s * inv_s


@kernel
def backstepping(g, inp, x2, phi, phi_dot, r, tau, xi):
    """Control law (15): tau = H0 (-k2 sig^alpha(xi) + q''_d + phi' - c xi) + C0 q' + G0 with
    xi = x2 - phi (into ``xi``) and c = 1/(2 gamma^2) + w2^2/2 + 1/2."""
    alpha, w2, gamma, k2 = g[G.alpha, 0], g[G.w2, 0], g[G.gamma, 0], g[G.k2, 0]
    c = 1.0 / (2.0 * gamma * gamma) + 0.5 * w2 * w2 + 0.5
    ar = inp.ddqd
    for i in range(x2.size):
        e = x2[i] - phi[i]
        xi[i] = e
        r[i] = -k2 * sig(e, alpha) + ar[i] + phi_dot[i] - c * e
    computed_torque(inp, r, tau)


@kernel
def ftnhc_ppc(g, inp, s, out, work):
    x1, x2, phi, phi_dot, r, sigma = (work.v[0], work.v[1], work.v[2], work.v[3], work.v[4],
                                      work.v[5])
    errors(inp, x1, x2)
    funnel_rate(x1, inp.rho, sigma)
    virtual_control(g, x1, x2, s, sigma, True, phi, phi_dot)
    for i in range(out.ds.size):
        out.ds[i] = sigma[i]
    backstepping(g, inp, x2, phi, phi_dot, r, out.tau, out.signals[0])


# ---------------------------------------------------------------------- metrics
def lemma1_bound(energy_w, gamma: float, v0: float, beta: float, t_elapsed) -> np.ndarray:
    """(gamma^2 + (2 V(0) + 2 beta t) / int |w|^2)^(1/2): the ratio Lemma 1 allows."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        return np.sqrt(gamma * gamma + (2.0 * v0 + 2.0 * beta * t_elapsed) / energy_w)


def _letter_terms(result) -> dict:
    from .. import metrics

    g = result.gains
    xi = result.law_signals["xi"]
    t, e = result.t, result.e
    wt = metrics.weights(t, result.final_time)
    z = np.hstack([g.w1 * e, g.w2 * xi])
    z_sq = np.sum(z * z, axis=1)
    energy_w = metrics.cumulative_energy(wt, result.w)
    v0 = 0.5 * float(np.sum(e[0] ** 2) + np.sum(xi[0] ** 2)) if t.size else 0.0
    return {"z_norm": np.sqrt(z_sq),
            "l2_ratio": metrics.l2_ratio(np.cumsum(wt * z_sq), energy_w),
            "l2_bound": lemma1_bound(energy_w, g.gamma, v0, g.beta, t + wt),
            "gamma": np.full(t.size, g.gamma), "z_sq": z_sq, "weights": wt}


def letter_l2(result) -> dict:
    """The series of the letter's performance vector z = [w1 x1; w2 xi] (eq. 21) on the
    record instants: |z|, the running L2 ratio, its Lemma-1 bound, and gamma."""
    terms = _letter_terms(result)
    return {key: terms[key] for key in ("z_norm", "l2_ratio", "l2_bound", "gamma")}


def letter_metrics(result) -> dict:
    """metrics.json "law" entry of the letter's laws: the L2 ratio of z = [w1 x1; w2 xi]
    against gamma, and the Lemma-1 bound (docs/reading/letter.md, section 7)."""
    from .. import metrics

    terms = _letter_terms(result)
    t, gamma = result.t, result.gains.gamma
    ratio, bound = terms["l2_ratio"], terms["l2_bound"]
    wt, z_sq = terms["weights"], terms["z_sq"]
    late = metrics.after(t, result.scenario.settle_time())
    finite = np.isfinite(ratio) & np.isfinite(bound)
    last = float(ratio[-1]) if ratio.size and np.isfinite(ratio[-1]) else None
    last_bound = float(bound[-1]) if bound.size and np.isfinite(bound[-1]) else None
    return {
        "performance_vector": "z = [w1 x1; w2 xi] (eq. 21)",
        "gamma": gamma,
        "l2_gain_ratio": last,
        "l2_gain_ratio_max_after_Ts": float(np.nanmax(ratio[late])) if late.any() else None,
        "l2_lemma1_bound": last_bound,
        "l2_ratio_above_gamma_until": metrics.last_time(t, finite & (ratio > gamma)),
        "l2_ratio_exceeds_bound_at": metrics.first_time(t, finite & (ratio > bound)),
        "z_rms": (float(np.sqrt(np.sum(wt * z_sq) / wt.sum())) if wt.sum() > 0 else None),
        "z_rms_after_Ts": (float(np.sqrt(np.sum(wt[late] * z_sq[late]) / wt[late].sum()))
                           if late.any() and wt[late].sum() > 0 else None),
    }


#: the search space of the letter's gains (shared by its ablation and its guarded variant):
#: k0 > 1/2 + w2^2/2 and k0 - 1/2 >= w1^2/2 (Theorem 1, eq. 22) are the gains' own checks;
#: w1, w2 weigh the performance vector z = [w1 x1; w2 xi] and so define what the L2 claim
#: measures: they are the specification, not a gain to search
LETTER_RANGES = {"alpha": Range(0.5, 0.99), "gamma": Range(0.1, 3.0, log=True),
                 "beta": Range(1e-5, 0.1, log=True), "k0": Range(1.01, 50.0, log=True),
                 "k1": Range(0.05, 30.0, log=True), "k2": Range(0.05, 30.0, log=True)}
LETTER_FIXED = {"w1": "weighs x1 in the performance vector z (the L2 claim's specification)",
                "w2": "weighs xi in the performance vector z (the L2 claim's specification)"}


CONTROLLER = Controller(
    name="ftnhc-ppc",
    law=ftnhc_ppc,
    gains=FtnhcGains,
    title="Finite-time nonlinear H-infinity backstepping with prescribed performance",
    source=LETTER,
    equations="virtual control (12)-(13), control law (15), FTPPF (10)",
    state=("eta",),
    adaptive_gain="eta",
    signals=("xi",),
    uses_funnel=True,
    space=Space(ranges=LETTER_RANGES, fixed=LETTER_FIXED),
    gains_origin="source: the letter, Section IV",
    metrics=letter_metrics,
    performance=letter_l2,
)
