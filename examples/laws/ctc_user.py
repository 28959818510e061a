"""Computed torque written as a user law: the same law as manipctl's built-in ``ctc``.

    manipctl run paper --law examples/laws/ctc_user.py
    manipctl compare paper --law examples/laws/ctc_user.py -c ctc,ctc-user

tau = H0 (q''_d - Kd e' - Kp e) + C0 q' + G0 (Spong, Hutchinson and Vidyasagar, "Robot
Modeling and Control", 2006, section 8.3), with Kp = diag(kp), Kd = diag(kd).
"""

from dataclasses import dataclass

from manipctl.lawkit import (
    Controller,
    Gains,
    PerJoint,
    Range,
    Space,
    computed_torque,
    kernel,
    positive,
    require,
)


@dataclass(frozen=True)
class CtcGains(Gains):
    kp: PerJoint = 16.0          # one number for every joint, or one per joint
    kd: PerJoint = 8.0

    def __post_init__(self):
        require(positive(self.kp), "kp", "must be > 0", self.kp)
        require(positive(self.kd), "kd", "must be > 0", self.kd)


G = CtcGains.layout()            # G.kp, G.kd: the rows of the packed gains


@kernel
def ctc_user(g, inp, s, out, work):
    r = work.v[0]                                     # scratch: the commanded acceleration
    for i in range(inp.q.size):
        e, de = inp.q[i] - inp.qd[i], inp.dq[i] - inp.dqd[i]
        r[i] = inp.ddqd[i] - g[G.kd, i] * de - g[G.kp, i] * e
    computed_torque(inp, r, out.tau)                  # H0 r + C0 q' + G0


CTC_USER = Controller(
    name="ctc-user", law=ctc_user, gains=CtcGains,
    title="Computed torque (written as a user law)",
    source="M. W. Spong, S. Hutchinson, M. Vidyasagar, 'Robot Modeling and Control', 2006",
    equations="tau = H0 (q''_d - Kd e' - Kp e) + C0 q' + G0",
    space=Space(ranges={"kp": Range(1.0, 400.0, log=True), "kd": Range(0.5, 60.0, log=True)}),
)
