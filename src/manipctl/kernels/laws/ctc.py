"""Computed torque (the textbook baseline), e.g. Spong, Hutchinson and Vidyasagar,
"Robot Modeling and Control", Wiley 2006, section 8.3 (baselines.md section 6):

    tau = H0 (q''_d - Kd e' - Kp e) + C0 q' + G0,   Kp = kp I, Kd = kd I

Gain vector: kp, kd.
"""

from ..jit import kernel
from .common import apply_inertia, errors

KP, KD = range(2)


@kernel
def law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    n = q.size
    x1, x2, r_acc = sv[0], sv[1], sv[2]
    errors(q, v, qr, vr, x1, x2)
    for i in range(n):
        r_acc[i] = ar[i] - p[KD] * x2[i] - p[KP] * x1[i]
        aux[i] = x2[i]
    apply_inertia(H0, b0, r_acc, tau)
