"""Dispatch on the plant kind: one entry point per dynamics quantity.

A plant reaches the kernels as ``(pi, pf)``: an int64 header ``pi = [kind, n, ...]`` and a
float64 parameter vector ``pf``; ``ws`` is a per-plant float64 workspace (2-D) that the
caller allocates once (see ``manipctl.plants``).
"""


from . import chain, twolink
from .jit import kernel

TWOLINK_PRINTED = 0
TWOLINK_LAGRANGE = 1
SERIAL_CHAIN = 2


@kernel
def mass_matrix(pi, pf, q, ws, out):
    kind = pi[0]
    if kind == SERIAL_CHAIN:
        chain.mass_matrix(pi, pf, q, ws, out)
    else:
        twolink.mass_matrix(pf, kind == TWOLINK_PRINTED, q, out)


@kernel
def bias(pi, pf, q, v, ws, out):
    """C(q, q') q' + G(q)."""
    kind = pi[0]
    if kind == SERIAL_CHAIN:
        chain.bias(pi, pf, q, v, ws, out)
    else:
        twolink.bias(pf, kind == TWOLINK_PRINTED, q, v, out)


@kernel
def gravity(pi, pf, q, ws, out):
    kind = pi[0]
    if kind == SERIAL_CHAIN:
        chain.gravity(pi, pf, q, ws, out)
    else:
        twolink.gravity(pf, kind == TWOLINK_PRINTED, q, out)


@kernel
def coriolis_matrix(pi, pf, q, v, ws, out):
    kind = pi[0]
    if kind == SERIAL_CHAIN:
        chain.coriolis_matrix(pi, pf, q, v, ws, out)
    else:
        twolink.coriolis_matrix(pf, kind == TWOLINK_PRINTED, q, v, out)


@kernel
def mass_matrix_and_bias(pi, pf, q, v, ws, h_out, b_out):
    """H(q) and C(q, q') q' + G(q) in one call (what the closed loop needs per stage)."""
    kind = pi[0]
    if kind == SERIAL_CHAIN:
        chain.mass_matrix(pi, pf, q, ws, h_out)
        chain.bias(pi, pf, q, v, ws, b_out)
    else:
        twolink.mass_matrix_and_bias(pf, kind == TWOLINK_PRINTED, q, v, h_out, b_out)


@kernel
def mass_matrix_and_bias_pair(ai, af, aws, bi, bf, bws, q, v, ha, ba, hb, bb):
    """The same at one state for two models (actual and nominal), sharing what they share."""
    kind = ai[0]
    if kind != SERIAL_CHAIN and kind == bi[0]:
        twolink.mass_matrix_and_bias_pair(af, bf, kind == TWOLINK_PRINTED, q, v, ha, ba, hb, bb)
    elif kind == SERIAL_CHAIN and bi[0] == SERIAL_CHAIN:
        chain.mass_matrix_and_bias_pair(ai, af, aws, bi, bf, bws, q, v, ha, ba, hb, bb)
    else:
        mass_matrix_and_bias(ai, af, q, v, aws, ha, ba)
        mass_matrix_and_bias(bi, bf, q, v, bws, hb, bb)
