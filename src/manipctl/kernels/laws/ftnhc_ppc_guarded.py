"""``ftnhc-ppc-guarded``: the letter's law with a bounded adaptive gain (opt-in variant).

The letter's eta' = sigma = 1/(rho - |x1|) grows without bound: about 1/rho_T per second
once rho = rho_T (notes, section 3). The position loop then has the gain k0 + eta, and a
controller sampled at period T_s is unstable once (k0 + eta + c) T_s exceeds about 2. This
variant keeps everything of (12)-(15) except the adaptation law, which saturates smoothly:

    eta_i' = sigma_i (1 - eta_i / eta_max)_+ ,   gain used in phi: k0 + min(eta_i, eta_max)

so 0 <= eta_i < eta_max (also under forward Euler while T_s sigma_i < 1; the clamp covers the
rest). phi' is the exact derivative of the phi actually used: its -eta' x1 term uses the
saturated eta', not sigma.

Gain vector: the nine of ``ftnhc_ppc`` followed by eta_max.
"""


from ..jit import kernel
from .common import errors
from .ftnhc_ppc import N_PARAMS, backstepping, funnel_rate, virtual_control

ETA_MAX = N_PARAMS


@kernel
def law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    x1, x2, phi, phi_dot, r, eta, rate, sigma = (sv[0], sv[1], sv[2], sv[3], sv[4], sv[5],
                                                 sv[6], sv[7])
    eta_max = p[ETA_MAX]
    errors(q, v, qr, vr, x1, x2)
    funnel_rate(p, x1, rho, sigma)
    for i in range(x1.size):
        eta[i] = min(max(s[i], 0.0), eta_max)
        rate[i] = sigma[i] * max(0.0, 1.0 - s[i] / eta_max)
        ds[i] = rate[i]
    virtual_control(p, x1, x2, eta, rate, phi, phi_dot)
    backstepping(p, x2, phi, phi_dot, ar, H0, b0, r, tau, aux)
