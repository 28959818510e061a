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
from .common import apply_inertia, sig
from .ftnhc_ppc import ALPHA, GAMMA, K2, N_PARAMS, W2, virtual_control

ETA_MAX = N_PARAMS


@kernel
def law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    n = q.size
    x1 = sv[0]
    x2 = sv[1]
    phi = sv[2]
    phi_dot = sv[3]
    r = sv[4]
    eta = sv[5]
    rate = sv[6]
    sigma = sv[7]
    eta_max = p[ETA_MAX]
    for i in range(n):
        x1[i] = q[i] - qr[i]
        x2[i] = v[i] - vr[i]
        eta[i] = min(max(s[i], 0.0), eta_max)
    virtual_control(p, x1, x2, eta, rho, phi, phi_dot, sigma)
    for i in range(n):
        rate[i] = sigma[i] * max(0.0, 1.0 - s[i] / eta_max)
    alpha, w2, gamma, k2 = p[ALPHA], p[W2], p[GAMMA], p[K2]
    c = 1.0 / (2.0 * gamma * gamma) + 0.5 * w2 * w2 + 0.5
    for i in range(n):
        # virtual_control used -sigma x1 for the eta' x1 term: replace it by the saturated rate
        phi_dot[i] += (sigma[i] - rate[i]) * x1[i]
        xi = x2[i] - phi[i]
        aux[i] = xi
        r[i] = -k2 * sig(xi, alpha) + ar[i] + phi_dot[i] - c * xi
        ds[i] = rate[i]
    apply_inertia(H0, b0, r, tau)
