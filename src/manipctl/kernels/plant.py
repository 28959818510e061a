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
