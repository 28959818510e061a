"""Dispatch on the controller kind. Kind numbers are assigned here and nowhere else."""


import numpy as np

from .jit import kernel
from .laws import ftnhc_ppc, ftnhc_ppc_guarded

FTNHC_PPC = 0
FTNHC = 1
HINF_CHEN1994 = 2
NTSM_FENG2002 = 3
ATNTSM = 4
NFTSM_YU2005 = 5
PPC_BR2014 = 6
CTC = 7
FTNHC_PPC_GUARDED = 8


@kernel
def evaluate(kind, p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux):
    if kind == FTNHC_PPC or kind == FTNHC:
        ftnhc_ppc.law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds,
                      aux)
    elif kind == FTNHC_PPC_GUARDED:
        ftnhc_ppc_guarded.law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm,
                              tau, ds, aux)
    else:
        tau[:] = np.nan  # unknown kind: reported as divergence
