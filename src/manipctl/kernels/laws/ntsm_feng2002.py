"""Non-singular terminal sliding mode law of Feng, Yu and Man (2002), and its arctan form.

Y. Feng, X. Yu, Z. Man, "Non-singular terminal sliding mode control of rigid manipulators",
Automatica 38(12):2159-2167, 2002 (baselines.md section 3). With e = q - q_d:

    s   = e + (1/b) sig^(p/q)(e'),     p, q odd, 1 < p/q < 2
    tau = H0 [q''_d - b (q/p) sig^(2 - p/q)(e')] + C0 q' + G0 - (k + rho) H0 sw(s)
    rho = b0 + b1 |q| + b2 |q'|^2        (Euclidean norms; bound of the lumped uncertainty)

Every power of |e'| is positive (2 - p/q in (0, 1)): the law is finite at e' = 0, which is
the non-singularity of the source. On the nominal plant
    s' = -(1/b)(p/q) |e'|^(p/q - 1) (k + rho) sw(s).
sw(s) (common.switch): mode 0 is sgn(s), or the boundary layer sat(s/phi) when phi > 0;
mode 1 is the arctan smoothing (2/pi) arctan(s/phi) -- the ``atntsm`` stand-in.

Gain vector: p, q, b, k, b0, b1, b2, phi, mode.
"""

import numpy as np

from ..jit import kernel
from .common import apply_inertia, errors, sig, switch

P, Q, B, K, B0, B1, B2, PHI, MODE = range(9)


@kernel
def law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    n = q.size
    x1, x2, sw, r_acc = sv[0], sv[1], sv[2], sv[3]
    errors(q, v, qr, vr, x1, x2)
    ratio = p[P] / p[Q]
    b = p[B]
    mode = int(p[MODE])
    qn = 0.0
    vn = 0.0
    for i in range(n):
        qn += q[i] * q[i]
        vn += v[i] * v[i]
    gain = p[K] + p[B0] + p[B1] * np.sqrt(qn) + p[B2] * vn
    for i in range(n):
        sl = x1[i] + sig(x2[i], ratio) / b
        sw[i] = switch(sl, p[PHI], mode)
        r_acc[i] = ar[i] - b / ratio * sig(x2[i], 2.0 - ratio) - gain * sw[i]
        aux[i] = x2[i]
    apply_inertia(H0, b0, r_acc, tau)
