"""The adaptive Slotine-Li law, written against the law protocol (any arm with a regressor).

    manipctl run paper --law examples/laws/slotine_li_adaptive.py
    manipctl run panda --law examples/laws/slotine_li_adaptive.py

J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators", Int. J.
Robotics Research 6(3), 1987. With e = q - q_d, the reference velocity and acceleration
v = q_d' - Lambda e, a = q_d'' - Lambda e' and the sliding variable s = q' - v = e' +
Lambda e:

    tau          = Y(q, q', v, a) theta_hat - Kd s
    theta_hat'   = -gamma Y(q, q', v, a)^T s,     theta_hat(0) = theta0 (the nominal arm)

Y theta = H a + C(q, q') v + G is the regressor of the arm's kind (``lawkit.regressor``:
the two-link arm's 4 parameters, a URDF chain's 10 per body and its armatures, the
planar arm's masses and rotor inertias); theta_hat is a state block of the regressor's
length p (``("theta_hat", "parameters")``) that starts at the nominal parameters.
``gamma = 0`` is the same law with the adaptation off (theta_hat stays at theta0).
The proof (V = s^T H s / 2 + (theta_hat - theta)^T (theta_hat - theta) / (2 gamma)) needs
H' - 2C skew-symmetric: the Euler-Lagrange arms (lagrange, URDF, planar), not eq. (26) as
printed, on which the law runs but without the guarantee.
"""

from dataclasses import dataclass

from manipctl.lawkit import (
    Controller,
    Gains,
    PerJoint,
    Range,
    Space,
    kernel,
    nonnegative,
    positive,
    regressor,
    require,
)


@dataclass(frozen=True)
class SlotineLiGains(Gains):
    lam: PerJoint = 5.0             # Lambda: the sliding surface's bandwidth (1/s)
    kd: PerJoint = 20.0             # Kd on s (N m s / rad)
    gamma: float = 5.0              # the adaptation gain (Gamma = gamma I); 0: no adaptation

    def __post_init__(self):
        require(positive(self.lam), "lam", "must be > 0", self.lam)
        require(positive(self.kd), "kd", "must be > 0", self.kd)
        require(nonnegative(self.gamma), "gamma", "must be >= 0", self.gamma)


G = SlotineLiGains.layout()


@kernel
def slotine_li(g, inp, s, out, work):
    n = inp.q.size
    v, a, sl = work.v[0], work.v[1], work.v[2]          # reference velocity, acceleration, s
    for i in range(n):
        e, de = inp.q[i] - inp.qd[i], inp.dq[i] - inp.dqd[i]
        v[i] = inp.dqd[i] - g[G.lam, i] * e
        a[i] = inp.ddqd[i] - g[G.lam, i] * de
        sl[i] = de + g[G.lam, i] * e
        out.signals[0, i] = sl[i]
    y = work.y                                           # n x p, filled by the regressor
    regressor(inp.model, inp.q, inp.dq, v, a, y)
    p = y.shape[1]
    for i in range(n):
        acc = -g[G.kd, i] * sl[i]
        for j in range(p):
            acc += y[i, j] * s[j]                        # s is theta_hat (the one block)
        out.tau[i] = acc
    gamma = g[G.gamma, 0]
    for j in range(p):
        acc = 0.0
        for i in range(n):
            acc += y[i, j] * sl[i]
        out.ds[j] = -gamma * acc


SLOTINE_LI = Controller(
    name="slotine-li", law=slotine_li, gains=SlotineLiGains,
    title="Adaptive Slotine-Li (regressor, theta_hat of the arm's parameter count)",
    source="J.-J. E. Slotine, W. Li, Int. J. Robotics Research 6(3), 1987",
    equations="tau = Y(q, q', v, a) theta_hat - Kd s,  theta_hat' = -gamma Y^T s",
    state=(("theta_hat", "parameters"),), initial_state=("theta0",), signals=("s",),
    needs=("regressor",), scratch=3,
    space=Space(ranges={"lam": Range(0.5, 30.0, log=True), "kd": Range(1.0, 200.0, log=True),
                        "gamma": Range(0.0, 20.0)}),
)
