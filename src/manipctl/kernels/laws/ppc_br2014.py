"""Conventional prescribed performance control with the error transformation.

C. P. Bechlioulis, G. A. Rovithakis, "A low-complexity global approximation-free control
scheme with prescribed performance for unknown pure feedback systems", Automatica 50(4),
2014 (transformation: IEEE TAC 53(9), 2008). Model-free (baselines.md section 5):

    xi1 = e / rho1(t),  T(x) = ln((1 + x)/(1 - x)),  alpha = -k1 T(xi1)
    xi2 = (q' - q'_d - alpha) / rho2(t),  tau = -k2 T(xi2)

rho1 is the letter's funnel (the ``rho`` argument: the same FTPPF as ``ftnhc-ppc``);
rho2 is an exponential velocity funnel rho2(t) = (rho2_0 - rho2_inf) exp(-l2 t) + rho2_inf.
T is undefined for |xi| >= 1: the law then returns NaN, which the loop reports as
``diverged`` (the controller is also run with requires_funnel, so |xi1| >= 1 stops the run
as ``left_funnel`` first).

Gain vector: k1, k2, rho2_0, rho2_inf, l2.
"""

import numpy as np

from ..jit import kernel
from .common import errors

KK1, KK2, RHO2_0, RHO2_INF, L2 = range(5)


@kernel
def transform(x):
    if abs(x) >= 1.0:
        return np.nan
    return np.log((1.0 + x) / (1.0 - x))


@kernel
def law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    n = q.size
    x1, x2 = sv[0], sv[1]
    errors(q, v, qr, vr, x1, x2)
    rho2 = (p[RHO2_0] - p[RHO2_INF]) * np.exp(-p[L2] * t) + p[RHO2_INF]
    for i in range(n):
        alpha = -p[KK1] * transform(x1[i] / rho[i])
        tau[i] = -p[KK2] * transform((x2[i] - alpha) / rho2)
        aux[i] = x2[i]
