"""``hinf-chen1994``: the nonlinear H-infinity tracking law of Chen, Lee and Feng (1994).

B.-S. Chen, T.-S. Lee, J.-H. Feng, "A nonlinear H-infinity control design in robotic systems
under parameter perturbation and external disturbance", Int. J. Control 59(2):439-461, 1994
(read in full; the equation numbers are the paper's). With the tracking error
x~ = [e'; e] (7), weights Q = diag(Q1^T Q1, Q2^T Q2) ((47) with Q12 = 0) and R:

    R1^T R1 = (R^-1 - gamma^-2 I)^-1                                         (52)
    T11 = R1^T Q1,  T12 = R1^T Q2                                            (53)
    s = B^T T0 x~ = T11 e' + T12 e,   u* = -R^-1 s                           (58)
    tau = H0 [q''_d - T11^-1 T12 e' - T11^-1 H0^-1 (C0 s - u*)] + C0 q' + G0  (57)

under R < gamma^2 I (56) and (Q1^T Q2 + Q2^T Q1) > 0 ((55) with Q12 = 0). manipctl's weights
are scalar: Q1 = q1 I, Q2 = q2 I, and R = f gamma^2 I with 0 < f < 1 (``r_fraction``). Then
R1 = gamma (f / (1 - f))^(1/2) I, and with sigma = e' + lambda e, lambda = q2/q1,

    tau = H0 (q''_d - lambda e') - C0 sigma - sigma / (f gamma^2) + C0 q' + G0.

Why R depends on gamma: with scalar weights the source's own torque does not depend on gamma
(R1 cancels, as its Remark 6 notes for Q); gamma enters through the designer's choice of R
under (56) (design algorithm, Step 2), and the source's simulation takes a smaller R for a
smaller gamma ((gamma, R) = (1, 0.04 I), (0.2, 0.01 I), (0.05, 0.002 I)). R = f gamma^2 I
makes that choice explicit: the feedback gain 1/(f gamma^2) grows as gamma shrinks (Remark 5).

What the source guarantees (Theorem 1), on the closed loop of (16) with a Coriolis matrix for
which H0' - 2 C0 is skew-symmetric (38): with d = M0 T11 M0^-1 delta (defined between (17) and
(18); delta = H0 w the lumped disturbance in torque units, so d = t11 H0 w here),
z* = [Q^(1/2) x~; R^(1/2) u*] (20) and V = 1/2 s^T H0 s + 1/2 q1 q2 |e|^2,

    int_0^T |z*|^2 dt + 2 V(T) - 2 V(0) = gamma^2 int_0^T |d|^2 dt
                                          - int_0^T |s/gamma - gamma d|^2 dt,

hence int |z*|^2 <= gamma^2 int |d|^2 + 2 V(0). ``chen_metrics`` checks this identity along
the run (metrics.json "law"): its residual is round-off on a plant whose C0 is
skew-consistent (``lagrange``, URDF, planar), and the skew term 1/2 s^T (H0' - 2 C0) s on
the ``printed`` model, whose C0 is not (the guarantee does not apply there; the run records
which: ``skew_consistent``).

What it is in the comparison: an asymptotic nonlinear H-infinity law (the error decays
exponentially on s = 0; nothing in it is finite-time), so it is a baseline of the related
H-infinity family, not a stand-in for the letter's finite-time FTHC [28] (``ftnhc``, the
letter's law without its adaptive gain, stands in for that).

Departures: the reference model (6) that generates q_r is replaced by the scenario's q_d;
R = f gamma^2 I is this project's rule inside Step 2; the weights are scalar. The source
simulates another arm (m2 = 10 kg, Q = I_4): it gives no gains for this one.

Design rule (``design_rule``): the source's Q = I (q1 = q2 = 1), f = 0.25 (the ratio
R / gamma^2 of its gamma = 0.2 case), and gamma the letter's attenuation level on the
scenario (``[controllers.ftnhc-ppc] gamma``), so both H-infinity laws are asked for the same
level.

Imports ``config``, the kernels' building blocks, ``controllers.base`` and (for the metrics
of a run: H0 along it, the skew test) ``plants.build`` and ``plants.dynamics``; used through
the registry (``controllers.BUILTIN``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels.blocks import errors
from ..kernels.jit import kernel
from ..plants import dynamics
from .base import Controller, Gains
from .space import Range, Space


@dataclass(frozen=True)
class HinfChenGains(Gains):
    """R = r_fraction gamma^2 I, Q1 = q1 I, Q2 = q2 I, attenuation level gamma."""

    gamma: float = 0.8
    r_fraction: float = 0.02
    q1: float = 1.0
    q2: float = 2.0

    def __post_init__(self):
        require(self.gamma > 0.0, "gamma", "must be > 0", self.gamma)
        require(0.0 < self.r_fraction < 1.0, "r_fraction",
                "must lie in (0, 1) (R = r_fraction gamma^2 I < gamma^2 I, eq. 56)",
                self.r_fraction)
        for name in ("q1", "q2"):
            require(getattr(self, name) > 0.0, name,
                    "must be > 0 (Q1^T Q2 + Q2^T Q1 > 0, eq. 55)", getattr(self, name))

    @property
    def r(self) -> float:
        """R = r I: r = f gamma^2."""
        return self.r_fraction * self.gamma * self.gamma    # (** raises for a huge gamma)

    @property
    def t11(self) -> float:
        """T11 = R1 q1 with R1 = gamma (f/(1 - f))^(1/2) (52)-(53)."""
        f = self.r_fraction
        return self.gamma * np.sqrt(f / (1.0 - f)) * self.q1


G = HinfChenGains.layout()


@kernel
def hinf_chen1994(g, inp, s, out, work):
    n = inp.q.size
    x1, x2, sl, r_acc = work.v[0], work.v[1], work.v[2], work.v[3]
    errors(inp, x1, x2)
    gamma, f = g[G.gamma, 0], g[G.r_fraction, 0]
    r = f * gamma * gamma                                    # R = f gamma^2 I
    r1 = gamma * np.sqrt(f / (1.0 - f))                      # (52)
    t11 = r1 * g[G.q1, 0]                                    # (53)
    t12 = r1 * g[G.q2, 0]
    for i in range(n):
        sl[i] = t11 * x2[i] + t12 * x1[i]                    # s = T11 e' + T12 e
        r_acc[i] = inp.ddqd[i] - t12 / t11 * x2[i]
    c0 = inp.C0
    for i in range(n):                                       # (57), u* = -s / r (58)
        acc = inp.b0[i] - sl[i] / (r * t11)
        for j in range(n):
            acc += inp.H0[i, j] * r_acc[j] - c0[i, j] * sl[j] / t11
        out.tau[i] = acc


def design_rule(scenario) -> dict:
    return {"gamma": float(scenario.gains("ftnhc-ppc").gamma), "r_fraction": 0.25,
            "q1": 1.0, "q2": 1.0}


def skew_consistent(model, q: np.ndarray, v: np.ndarray, h: float = 1e-6) -> bool:
    """Whether H' - 2 C(q, q') is skew-symmetric at the states (q_k, v_k) (the source's
    (38)), H' = dH/dq q' by central differences: |N + N^T| <= 1e-6 (|H'| + 2 |C|)."""
    for qk, vk in zip(q, v, strict=True):
        h_dot = (dynamics.mass_matrix(model, qk + h * vk)
                 - dynamics.mass_matrix(model, qk - h * vk)) / (2 * h)
        c = dynamics.coriolis_matrix(model, qk, vk)
        n = h_dot - 2.0 * c
        if np.linalg.norm(n + n.T) > 1e-6 * (np.linalg.norm(h_dot) + 2 * np.linalg.norm(c)
                                             + 1e-300):
            return False
    return True


def chen_terms(result) -> dict:
    """The source's dissipation terms along ``result`` (module docstring), at the record
    instants: |z*|^2, |d|^2, the slack |s/gamma - gamma d|^2 and V."""
    g = result.gains
    nominal = result.models[1] if result.models else result.scenario.models()[1]
    e, de = result.e, result.de
    h0 = dynamics.mass_matrices(nominal, result.q)
    s = g.t11 * (de + g.q2 / g.q1 * e)
    d = g.t11 * np.einsum("kij,kj->ki", h0, result.w)
    z_sq = (g.q1 * g.q1 * np.sum(de * de, axis=1) + g.q2 * g.q2 * np.sum(e * e, axis=1)
            + np.sum(s * s, axis=1) / g.r)
    v = 0.5 * np.einsum("ki,kij,kj->k", s, h0, s) + 0.5 * g.q1 * g.q2 * np.sum(e * e, axis=1)
    slack = np.sum((s / g.gamma - g.gamma * d) ** 2, axis=1)
    return {"z_sq": z_sq, "d_sq": np.sum(d * d, axis=1), "slack": slack, "V": v}


def _trapezoid(y, t, t_end) -> float:
    tt = np.append(t, t_end)
    yy = np.append(y, y[-1])
    return float(np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(tt)))


def chen_metrics(result) -> dict:
    """metrics.json "law" of this law: the source's L2 ratio (int |z*|^2 / int |d|^2)^(1/2)
    against gamma and against the bound (gamma^2 + 2 V(0) / int |d|^2)^(1/2), and the
    relative residual of the dissipation identity (trapezoidal rule on the record: round-off
    and quadrature error on a skew-consistent plant, the skew term on ``printed``)."""
    if result.t.size < 2:
        return {"performance_vector": "z* = [Q^(1/2) x~; R^(1/2) u*] (eq. 20)"}
    terms = chen_terms(result)
    t, end = result.t, result.final_time
    gamma = result.gains.gamma
    gamma_sq = gamma * gamma                  # inf for a huge gamma (** would raise)
    z_int = _trapezoid(terms["z_sq"], t, end)
    d_int = _trapezoid(terms["d_sq"], t, end)
    slack = _trapezoid(terms["slack"], t, end)
    v0, vt = float(terms["V"][0]), float(terms["V"][-1])
    lhs = z_int + 2.0 * vt - 2.0 * v0
    rhs = gamma_sq * d_int - slack
    scale = max(abs(gamma_sq * d_int), abs(lhs), 1e-300)

    picks = np.linspace(0, t.size - 1, 20).astype(int)
    nominal = result.models[1] if result.models else result.scenario.models()[1]
    skew = skew_consistent(nominal, result.q[picks], result.dq[picks])
    return {
        "performance_vector": "z* = [Q^(1/2) x~; R^(1/2) u*] (eq. 20), d = M0 T11 M0^-1 delta",
        "gamma": gamma,
        "l2_gain_ratio": float(np.sqrt(z_int / d_int)) if d_int > 0 else None,
        "l2_bound": float(np.sqrt(gamma_sq + 2.0 * v0 / d_int)) if d_int > 0 else None,
        "bound_holds": bool(z_int <= gamma_sq * d_int + 2.0 * v0),
        "dissipation_residual": float((lhs - rhs) / scale),
        "skew_consistent": skew,
    }


CONTROLLER = Controller(
    name="hinf-chen1994",
    law=hinf_chen1994,
    gains=HinfChenGains,
    title=("Nonlinear H-infinity tracking control (Chen, Lee and Feng 1994): asymptotic, a "
           "related-family baseline, not a finite-time stand-in"),
    source=("B.-S. Chen, T.-S. Lee, J.-H. Feng, 'A nonlinear H-infinity control design in "
            "robotic systems under parameter perturbation and external disturbance', "
            "Int. J. Control 59(2):439-461, 1994"),
    equations=("(52)-(53), (57)-(58) with Q1 = q1 I, Q2 = q2 I, R = f gamma^2 I: tau = "
               "H0 (q''_d - lambda e') - C0 sigma - sigma/(f gamma^2) + C0 q' + G0, "
               "sigma = e' + lambda e, lambda = q2/q1"),
    needs=("coriolis",),
    space=Space(ranges={"gamma": Range(0.05, 5.0, log=True),
                        "r_fraction": Range(0.005, 0.95, log=True),
                        "q1": Range(0.05, 50.0, log=True), "q2": Range(0.05, 100.0, log=True)}),
    design_rule=design_rule,
    gains_origin="kept: none of 300 trials feasible within the cap (NSGA-II front + CMA-ES seed 0)",
    metrics=chen_metrics,
)
