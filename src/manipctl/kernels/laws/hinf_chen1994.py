"""Nonlinear H-infinity tracking law of Chen, Lee and Feng (1994).

B.-S. Chen, T.-S. Lee, J.-H. Feng, "A nonlinear H-infinity control design in robotic systems
under parameter perturbation and external disturbance", Int. J. Control 59(2):439-461, 1994
(as summarised in baselines.md section 2). Scalar weights R = r I, Q1 = q1 I, Q2 = q2 I:

    R1^T R1 = (R^-1 - gamma^-2 I)^-1  ->  R1 = (1/r - 1/gamma^2)^(-1/2) I   (needs r < gamma^2)
    T11 = R1 q1,  T12 = R1 q2,   s = T11 e' + T12 e,   u* = -R^-1 s
    tau = H0 [q''_d - T11^-1 T12 e' - T11^-1 H0^-1 (C0 s - u*)] + C0 q' + G0
        = H0 (q''_d - (T12/T11) e') - (C0 s + s / r) / T11 + C0 q' + G0

On the nominal plant this gives H0 s' + C0 s = -s / r (asymptotic, not finite-time).

Gain vector: r, q1, q2, gamma.
"""

import numpy as np

from .. import plant
from ..jit import kernel
from .common import errors

R, Q1, Q2, GAMMA = range(4)


@kernel
def law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    n = q.size
    x1, x2, sl, r_acc = sv[0], sv[1], sv[2], sv[3]
    errors(q, v, qr, vr, x1, x2)
    r, gamma = p[R], p[GAMMA]
    r1 = 1.0 / np.sqrt(1.0 / r - 1.0 / (gamma * gamma))
    t11 = r1 * p[Q1]
    t12 = r1 * p[Q2]
    for i in range(n):
        sl[i] = t11 * x2[i] + t12 * x1[i]
        r_acc[i] = ar[i] - t12 / t11 * x2[i]
        aux[i] = x2[i]
    plant.coriolis_matrix(nom_i, nom_f, q, v, ws, sm)       # C0(q, q')
    for i in range(n):
        acc = b0[i] - sl[i] / (r * t11)
        for j in range(n):
            acc += H0[i, j] * r_acc[j] - sm[i, j] * sl[j] / t11
        tau[i] = acc
