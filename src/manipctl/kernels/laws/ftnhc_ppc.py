"""The letter's finite-time nonlinear H-infinity law with prescribed performance.

Virtual control (12)-(13), control law (15) as read in the notes (section 1):
    sigma_i = 1/(rho_i - |x1_i|),  eta_i' = sigma_i,  phibar = k1 sig^alpha(x1)
    phi  = -(eta + k0) o x1 - (x1 o phibar o phibar) / S,  S = sqrt(|x1 o phibar|^2 + beta^2)
    xi   = x2 - phi
    tau_n = C0 q' + G0 + H0 (-k2 sig^alpha(xi) + q''_d + phi' - c xi),
    c    = 1/(2 gamma^2) + w2^2/2 + 1/2
with phi' in closed form (notes, section 2). With ``use_ppf = 0`` the prescribed-performance
gain is removed (eta = sigma = 0): the ``ftnhc`` ablation.

Gain vector: alpha, w1, w2, gamma, beta, k0, k1, k2, use_ppf.
"""

import numpy as np

from ..jit import kernel
from .common import apply_inertia, errors, power, sig

ALPHA, W1, W2, GAMMA, BETA, K0, K1, K2, USE_PPF = range(9)
N_PARAMS = 9


@kernel
def funnel_rate(p, x1, rho, sigma):
    """sigma_i = 1/(rho_i - |x1_i|), the letter's eta_i' (0 without the PPF gain)."""
    use_ppf = p[USE_PPF] != 0.0
    for i in range(x1.size):
        sigma[i] = 1.0 / (rho[i] - abs(x1[i])) if use_ppf else 0.0


@kernel
def virtual_control(p, x1, x2, eta, eta_dot, phi, phi_dot):
    """phi of eq. (12) and its closed-form time derivative, with x1' = x2 and the given eta'.

    With a_i = k1^2 x1_i |x1_i|^(2 alpha) and b_j^2 = k1^2 |x1_j|^(2 + 2 alpha) (notes, 2):
        phi_i' = -eta_i' x1_i - (eta_i + k0) x2_i - a_i'/S + a_i S'/S^2,  S' = sum (b_j^2)'/(2S)
    Every power of |x1| is positive: no singularity at x1_i = 0 (Remark 3). Without the
    PPF gain (``use_ppf = 0``) eta and eta' are not read (the ablation has no state).
    """
    n = x1.size
    alpha, beta, k0, k1 = p[ALPHA], p[BETA], p[K0], p[K1]
    use_ppf = p[USE_PPF] != 0.0
    k1sq = k1 * k1
    s2 = beta * beta
    ds2 = 0.0
    for j in range(n):
        ax = abs(x1[j])
        pw2 = power(ax, 2.0 * alpha)       # |x1|^(2 alpha), kept in phi_dot until used
        phi_dot[j] = pw2
        b2 = k1sq * ax * ax * pw2          # (x1_j phibar_j)^2
        s2 += b2
        # (b_j^2)' = k1^2 (2 + 2 alpha) |x1|^(1 + 2 alpha) sgn(x1) x2 = (2 + 2 alpha) b2 x2 / x1
        ds2 += k1sq * (2.0 + 2.0 * alpha) * x1[j] * pw2 * x2[j]
    s = np.sqrt(s2)
    inv_s = 1.0 / s
    s_dot = 0.5 * ds2 * inv_s
    for i in range(n):
        pw2 = phi_dot[i]
        a_i = k1sq * x1[i] * pw2                           # x1 phibar^2
        a_dot = k1sq * (2.0 * alpha + 1.0) * pw2 * x2[i]
        rate = eta_dot[i] if use_ppf else 0.0
        gain = eta[i] + k0 if use_ppf else k0
        phi[i] = -gain * x1[i] - a_i * inv_s
        phi_dot[i] = -rate * x1[i] - gain * x2[i] - a_dot * inv_s + a_i * s_dot * inv_s * inv_s


@kernel
def backstepping(p, x2, phi, phi_dot, ar, H0, b0, r, tau, aux):
    """Control law (15): tau = H0 (-k2 sig^alpha(xi) + q''_d + phi' - c xi) + C0 q' + G0 with
    xi = x2 - phi (into ``aux``) and c = 1/(2 gamma^2) + w2^2/2 + 1/2."""
    alpha, w2, gamma, k2 = p[ALPHA], p[W2], p[GAMMA], p[K2]
    c = 1.0 / (2.0 * gamma * gamma) + 0.5 * w2 * w2 + 0.5
    for i in range(x2.size):
        xi = x2[i] - phi[i]
        aux[i] = xi
        r[i] = -k2 * sig(xi, alpha) + ar[i] + phi_dot[i] - c * xi
    apply_inertia(H0, b0, r, tau)


@kernel
def law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    x1, x2, phi, phi_dot, r, sigma = sv[0], sv[1], sv[2], sv[3], sv[4], sv[5]
    errors(q, v, qr, vr, x1, x2)
    funnel_rate(p, x1, rho, sigma)
    virtual_control(p, x1, x2, s, sigma, phi, phi_dot)
    for i in range(ds.size):
        ds[i] = sigma[i]
    backstepping(p, x2, phi, phi_dot, ar, H0, b0, r, tau, aux)
