"""``ntsm-feng2002``: non-singular terminal sliding mode control (Feng, Yu and Man 2002).

Y. Feng, X. Yu, Z. Man, "Non-singular terminal sliding mode control of rigid manipulators",
Automatica 38(12):2159-2167, 2002. The paper's text was not at hand: the reading used is the
standard form of its law (docs/laws/ntsm-feng2002.md), so no equation numbers are given.
With e = q - q_d:

    s   = e + (1/b) sig^(p/q)(e'),     p, q odd, 1 < p/q < 2       (the NTSM surface)
    tau = H0 [q''_d - b (q/p) sig^(2 - p/q)(e')] + C0 q' + G0       (equivalent control)
          - (k + rho) H0 sw(s)                                       (switching term)
    rho = b0 + b1 |q| + b2 |q'|^2                                    (uncertainty bound)

with Euclidean norms. Every power of |e'| is positive (2 - p/q in (0, 1)): the law is finite
at e' = 0, which is the non-singularity of the source. The bound has the structure of the
source (after Man, Paplinski and Wu 1994): a constant, a term growing with |q| and one
quadratic in |q'|, in acceleration units (rad/s^2) because the switching term is scaled by
H0. On the nominal plant
    s' = -(1/b)(p/q) |e'|^(p/q - 1) (k + rho) sw(s),
and on s = 0 the error reaches zero in t = |e0|^(1 - q/p) / ((1 - q/p) b^(q/p)).
sw(s) (``blocks.switch``): sgn(s) (the source), or the boundary layer sat(s/phi) when
phi > 0. The surface and the switching gain are shared with the ``atntsm`` stand-in
(``surface_law``).

Departures: the switching term acts joint by joint, scaled by H0 (the matrix form of the
source's switching term could not be checked); the boundary layer replaces sgn (phi > 0);
the source's own gains for its two-link simulation (the arm of the letter's Table I) were not
found, so the gains come from the design rule below.

Design rule (``design_rule``, shared with ``atntsm``): p/q = 5/3; b so that the sliding
phase from the largest initial error takes at most 70 % of T_s (30 % left for reaching):
b = (|e0|^(1 - q/p) / ((1 - q/p) 0.7 T_s))^(p/q); (b0, b1, b2) from the scenario
(``design.uncertainty_bound``: Table I's mass errors, d(t), the faults, lambda_min(H0));
k = 0.1 b0 (the reaching margin, 10 % above the bound); phi = rho_T / 2 (inside the layer
|e| is about |s| <= phi: half the funnel's final width).

Layer: ``manipctl.controllers`` (a law module); imports ``controllers.base``,
``controllers.design``, ``config`` and the kernels. Used by the registry and ``atntsm``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from ..kernels.blocks import computed_torque, errors, sig, switch
from ..kernels.jit import kernel
from . import design
from .base import Controller, Gains
from .space import Range, Ratio, Space

FENG = ("Y. Feng, X. Yu, Z. Man, 'Non-singular terminal sliding mode control of rigid "
        "manipulators', Automatica 38(12):2159-2167, 2002")


@dataclass(frozen=True)
class SurfaceGains(Gains):
    """The NTSM surface and switching gains shared by ``ntsm-feng2002`` and ``atntsm``:
    s = e + (1/b) sig^(p/q)(e'), switching gain k + b0 + b1 |q| + b2 |q'|^2, with p, q odd
    and 1 < p/q < 2 (the non-singular surface), b, k > 0 and b0, b1, b2 >= 0. The field
    after them (row ``WIDTH``) is the width of the switching function."""

    p: int = 5
    q: int = 3
    b: float = 8.0
    k: float = 5.0
    b0: float = 6.749
    b1: float = 0.0
    b2: float = 0.08494

    def __post_init__(self):
        require(self.p > 0 and self.p % 2 == 1, "p", "must be a positive odd integer", self.p)
        require(self.q > 0 and self.q % 2 == 1, "q", "must be a positive odd integer", self.q)
        require(1.0 < self.p / self.q < 2.0, "p", "p/q must lie in (1, 2) (non-singular)",
                self.p / self.q)
        require(self.b > 0.0, "b", "must be > 0", self.b)
        require(self.k > 0.0, "k", "must be > 0", self.k)
        for name in ("b0", "b1", "b2"):
            require(getattr(self, name) >= 0.0, name, "must be >= 0", getattr(self, name))


S = SurfaceGains.layout()
WIDTH = len(S)           # the row of the switching width in every subclass


@dataclass(frozen=True)
class NtsmGains(SurfaceGains):
    """``SurfaceGains`` with phi, the boundary-layer width (0: the source's sgn); p, q, b, k:
    this law's own tuned defaults, in the rows ``SurfaceGains`` gives them."""

    p: int = 37
    q: int = 21
    b: float = 10.42
    k: float = 6.223
    phi: float = 0.000325

    def __post_init__(self):
        super().__post_init__()
        require(self.phi >= 0.0, "phi", "must be >= 0", self.phi)


@kernel
def surface_law(g, inp, out, work, mode):
    """The NTSM law with the switching function ``mode`` (0: sgn or sat, 1: arctan) of
    width g[WIDTH]."""
    n = inp.q.size
    x1, x2, sw, r_acc = work.v[0], work.v[1], work.v[2], work.v[3]
    errors(inp, x1, x2)
    ratio = g[S.p, 0] / g[S.q, 0]
    b = g[S.b, 0]
    qn = 0.0
    vn = 0.0
    for i in range(n):
        qn += inp.q[i] * inp.q[i]
        vn += inp.dq[i] * inp.dq[i]
    gain = g[S.k, 0] + g[S.b0, 0] + g[S.b1, 0] * np.sqrt(qn) + g[S.b2, 0] * vn
    for i in range(n):
        sl = x1[i] + sig(x2[i], ratio) / b
        sw[i] = switch(sl, g[WIDTH, 0], mode)
        r_acc[i] = inp.ddqd[i] - b / ratio * sig(x2[i], 2.0 - ratio) - gain * sw[i]
    computed_torque(inp, r_acc, out.tau)


@kernel
def ntsm_feng2002(g, inp, s, out, work):
    surface_law(g, inp, out, work, 0)


def surface_rule(scenario) -> dict:
    """The design rule's surface and switching gains (module docstring)."""
    setting = design.setting(scenario)
    p, q = 5, 3
    e0 = float(np.max(np.abs(setting.e0)))
    b = (e0 ** (1.0 - q / p) / ((1.0 - q / p) * 0.7 * setting.T_s)) ** (p / q)
    bound = design.uncertainty_bound(scenario)
    r = design.round_sig
    return {"p": p, "q": q, "b": r(b), "k": r(0.1 * bound.b0), "b0": r(bound.b0),
            "b1": r(bound.b1), "b2": r(bound.b2)}


def design_rule(scenario) -> dict:
    return {**surface_rule(scenario), "phi": design.round_sig(0.5 * design.setting(
        scenario).rho_T)}


#: the grid of the surface and switching gains (the bound's terms are the rule's)
#: the search space of the NTSM surface (shared with ``atntsm``): p, q odd with 1 < p/q < 2;
#: b0, b1, b2 are the bound of the lumped uncertainty the theorem needs (``design_rule``'s,
#: from the scenario), not free gains
SURFACE_RANGES = {"q": Range(3, 21, integer=True, odd=True),
                  "p": Range(5, 41, integer=True, odd=True),
                  "b": Range(0.2, 100.0, log=True), "k": Range(0.05, 100.0, log=True)}
SURFACE_FIXED = {key: "the uncertainty bound of Feng et al.'s theorem (the design rule's, "
                      "from the scenario)" for key in ("b0", "b1", "b2")}
SURFACE_RATIOS = (Ratio("p", "q", 1.0, 2.0),)

CONTROLLER = Controller(
    name="ntsm-feng2002",
    law=ntsm_feng2002,
    gains=NtsmGains,
    title="Non-singular terminal sliding mode control (Feng, Yu and Man 2002)",
    source=FENG,
    equations=("s = e + (1/b) sig^(p/q)(e'), tau = H0[q''_d - b (q/p) sig^(2-p/q)(e')] "
               "+ C0 q' + G0 - (k + rho) H0 sw(s), sw = sgn or sat(s/phi)"),
    space=Space(ranges={**SURFACE_RANGES, "phi": Range(1e-5, 0.05, log=True)},
                fixed=SURFACE_FIXED, ratios=SURFACE_RATIOS),
    design_rule=design_rule,
    gains_origin="tuned: NSGA-II front + CMA-ES seed 0, 114 of 300 feasible",
)
