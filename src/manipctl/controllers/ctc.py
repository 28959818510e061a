"""``ctc``: computed torque on the nominal model (the textbook baseline).

M. W. Spong, S. Hutchinson, M. Vidyasagar, "Robot Modeling and Control", Wiley 2006,
chapter 8 (section 8.3, inverse dynamics; the section number is recalled, not checked):

    tau = H0 (q''_d - Kd e' - Kp e) + C0 q' + G0,   Kp = diag(kp), Kd = diag(kd)

On the exact model every joint obeys e'' + kd e' + kp e = 0.

Departures: none in the law.

Design rule (``design_rule``): the textbook's critical damping, kp = omega^2, kd = 2 omega,
with the bandwidth omega the smallest for which the nominal, undisturbed error
e(t) = (e(0) + (e'(0) + omega e(0)) t) exp(-omega t) of every joint stays within rho_T from
T_s on. That is the accuracy half of the letter's specification only: it says nothing of the
funnel before T_s, and on the nominal arm the run leaves the funnel at t = 0.72 s (e'(0) =
-e(0) on the paper scenario: the error decays as (1 + 2 omega t) exp(-omega t), slower
there than rho(t) contracts); its error after T_s is also at the edge of rho_T in the
discrete run (1.005 rho_T). The rule ignores the torque this needs; the tuning caps it.

Layer: ``manipctl.controllers`` (a law module); imports ``controllers.base``,
``controllers.design``, ``config`` and the kernels. Used by the registry
(``controllers/__init__.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels.blocks import computed_torque, errors
from ..kernels.jit import kernel
from . import design
from .base import Controller, Gains, PerJoint, positive
from .space import Range, Space


@dataclass(frozen=True)
class CtcGains(Gains):
    """Kp = diag(kp), Kd = diag(kd): one number for every joint, or one per joint."""

    kp: PerJoint = 16.0
    kd: PerJoint = 8.0

    def __post_init__(self):
        require(positive(self.kp), "kp", "must be > 0", self.kp)
        require(positive(self.kd), "kd", "must be > 0", self.kd)


G = CtcGains.layout()


@kernel
def ctc(g, inp, s, out, work):
    x1, x2, r = work.v[0], work.v[1], work.v[2]
    errors(inp, x1, x2)
    for i in range(x1.size):
        r[i] = inp.ddqd[i] - g[G.kd, i] * x2[i] - g[G.kp, i] * x1[i]
    computed_torque(inp, r, out.tau)


def critically_damped_error(e0, de0, omega, t):
    """e(t) of e'' + 2 omega e' + omega^2 e = 0 from e(0) = e0, e'(0) = de0."""
    return (e0 + (de0 + omega * e0) * t) * np.exp(-omega * t)


def spec_bandwidth(e0, de0, rho_t: float, t_s: float) -> float:
    """The smallest omega for which every joint's critically damped error stays within
    rho_t for t >= t_s (checked on [t_s, t_s + 10/omega], where the envelope has decayed)."""
    def margin(omega):
        t = t_s + np.linspace(0.0, 10.0 / omega, 2001)
        err = np.abs(critically_damped_error(np.asarray(e0)[:, None],
                                             np.asarray(de0)[:, None], omega, t[None, :]))
        return rho_t - float(err.max())
    return design.bisect(margin, 1e-3, 1e4)


def design_rule(scenario) -> dict:
    s = design.setting(scenario)
    omega = spec_bandwidth(s.e0, s.de0, s.rho_T, s.T_s)
    return {"kp": design.round_sig(omega**2), "kd": design.round_sig(2.0 * omega)}


CONTROLLER = Controller(
    name="ctc",
    law=ctc,
    gains=CtcGains,
    title="Computed torque (textbook baseline)",
    source=("M. W. Spong, S. Hutchinson, M. Vidyasagar, 'Robot Modeling and Control', "
            "Wiley, 2006, chapter 8"),
    equations="tau = H0 (q''_d - Kd e' - Kp e) + C0 q' + G0",
    space=Space(ranges={"kp": Range(1.0, 1e4, log=True), "kd": Range(0.5, 200.0, log=True)}),
    design_rule=design_rule,
    gains_origin=("kept: none of 300 trials feasible within the cap "
                  "(NSGA-II front + CMA-ES seed 0)"),
)
