"""Non-singular fast terminal sliding mode law (Yu, Yu, Shirinzadeh and Man form).

S. Yu, X. Yu, B. Shirinzadeh, Z. Man, "Continuous finite-time control for robotic
manipulators with terminal sliding mode", Automatica 41(11):1957-1964, 2005
(baselines.md section 4; the exact form is ours, stated here). With e = q - q_d:

    s   = e + k1 sig^g1(e) + k2 sig^g2(e'),        1 < g2 < 2,  g1 > g2
    tau = H0 [q''_d - (1/(k2 g2)) sig^(2-g2)(e') o (1 + k1 g1 |e|^(g1-1))
              - K1 s - K2 sig^r(s)] + C0 q' + G0,  0 < r < 1

On the nominal plant  s' = -k2 g2 |e'|^(g2-1) o (K1 s + K2 sig^r(s)): the continuous
finite-time reaching law of the source (no switching, no chattering). All powers of |e|
and |e'| are positive (2 - g2 in (0, 1), g1 - 1 > 0): non-singular.

Gain vector: k1, k2, g1, g2, K1, K2, r.
"""

from ..jit import kernel
from .common import apply_inertia, errors, power, sig

KK1, KK2, G1, G2, KR1, KR2, RR = range(7)


@kernel
def law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    n = q.size
    x1, x2, r_acc = sv[0], sv[1], sv[2]
    errors(q, v, qr, vr, x1, x2)
    k1, k2, g1, g2 = p[KK1], p[KK2], p[G1], p[G2]
    for i in range(n):
        sl = x1[i] + k1 * sig(x1[i], g1) + k2 * sig(x2[i], g2)
        eq = sig(x2[i], 2.0 - g2) * (1.0 + k1 * g1 * power(abs(x1[i]), g1 - 1.0)) / (k2 * g2)
        r_acc[i] = ar[i] - eq - p[KR1] * sl - p[KR2] * sig(sl, p[RR])
        aux[i] = x2[i]
    apply_inertia(H0, b0, r_acc, tau)
