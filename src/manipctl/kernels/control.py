"""Dispatch on the controller kind. Kind numbers are assigned here and nowhere else."""


import numpy as np

from .jit import kernel
from .laws import ftnhc_ppc

FTNHC_PPC = 0
FTNHC = 1


@kernel
def evaluate(kind, p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    if kind == FTNHC_PPC or kind == FTNHC:
        ftnhc_ppc.law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds,
                      aux)
    else:
        tau[:] = np.nan  # unknown kind: reported as divergence
