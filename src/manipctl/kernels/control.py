"""Dispatch on the controller kind. Kind numbers are assigned here and nowhere else.

``evaluate`` is inlined into the continuous RK4 stage (the hot path: four calls per step);
``evaluate_routine`` is the same dispatch compiled once as a called function, for the
sampled-data path (one call per sample), so the laws are not inlined twice into the loop.
"""


import numpy as np

from .jit import kernel, routine
from .laws import (
    ctc,
    ftnhc_ppc,
    ftnhc_ppc_guarded,
    hinf_chen1994,
    nftsm_yu2005,
    ntsm_feng2002,
    ppc_br2014,
)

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
    elif kind == HINF_CHEN1994:
        hinf_chen1994.law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau,
                          ds, aux)
    elif kind == NTSM_FENG2002 or kind == ATNTSM:
        ntsm_feng2002.law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau,
                          ds, aux)
    elif kind == NFTSM_YU2005:
        nftsm_yu2005.law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau,
                         ds, aux)
    elif kind == PPC_BR2014:
        ppc_br2014.law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds,
                       aux)
    elif kind == CTC:
        ctc.law(p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux)
    else:
        tau[:] = np.nan  # unknown kind: reported as divergence


@routine
def evaluate_routine(kind, p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau,
                     ds, aux):
    evaluate(kind, p, t, q, v, qr, vr, ar, rho, s, H0, b0, nom_i, nom_f, ws, sv, sm, tau, ds, aux)
