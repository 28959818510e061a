"""``ftnhc``: the letter's law without the prescribed-performance gain (eta = sigma = 0).

The ablation of docs/reading/laws.md: a finite-time nonlinear H-infinity
backstepping law, the closest honest stand-in for the letter's 'FTHC [28]'. It isolates
what the adaptive gain buys: the blocks of ``ftnhc_ppc`` with the adaptive gain removed, the
letter's gains, no state of its own.

Layer: ``manipctl.controllers`` (a law module); imports ``controllers.base``, the blocks of
``ftnhc_ppc`` and the kernels. Used by the registry (``controllers/__init__.py``).
"""

from __future__ import annotations

from ..kernels.blocks import errors
from ..kernels.jit import kernel
from .base import Controller
from .ftnhc_ppc import (
    LETTER,
    LETTER_FIXED,
    LETTER_RANGES,
    FtnhcGains,
    backstepping,
    letter_l2,
    letter_metrics,
    virtual_control,
)
from .space import Space


@kernel
def ftnhc(g, inp, s, out, work):
    x1, x2, phi, phi_dot, r = work.v[0], work.v[1], work.v[2], work.v[3], work.v[4]
    errors(inp, x1, x2)
    virtual_control(g, x1, x2, x1, x1, False, phi, phi_dot)     # eta, eta' unused
    backstepping(g, inp, x2, phi, phi_dot, r, out.tau, out.signals[0])


CONTROLLER = Controller(
    name="ftnhc",
    law=ftnhc,
    gains=FtnhcGains,
    title="Finite-time nonlinear H-infinity backstepping (the letter's law, eta = 0)",
    source="ablation of " + LETTER + ", (12)-(15) with the adaptive gain removed",
    equations="(12)-(15) with eta = sigma = 0",
    signals=("xi",),
    stand_in_for="FTHC [28]",
    space=Space(ranges=LETTER_RANGES, fixed=LETTER_FIXED),
    gains_origin="source: the letter's gains (ablation, eta = 0)",
    metrics=letter_metrics,
    performance=letter_l2,
)
