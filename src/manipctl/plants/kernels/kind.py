"""The plant-kind protocol: what a kind of arm gives the closed loop.

A plant reaches the kernels as a ``bundles.Plant`` (header, params, ws): ``header[0]`` is
the position of its kind in the list of plant kinds (``manipctl.plants.kinds.KINDS``),
``header[1]`` the number of joints n, the rest kind-specific; ``params`` is the kind's
parameter vector; ``ws`` a workspace the caller allocates once per parameter vector.

A kind is a ``PlantKind``: its name and its compiled functions, each taking the bundle:

    mass_matrix(plant, q, out)                 H(q)                      (n x n)
    bias(plant, q, v, out)                     C(q, q') q' + G(q)        (n)
    gravity(plant, q, out)                     G(q)                      (n)
    coriolis_matrix(plant, q, v, out)          C(q, q'), C q' the velocity terms
    mass_matrix_and_bias(plant, q, v, h, b)    H and C q' + G together (the loop's call)
    pair(a, b, q, v, ha, ba, hb, bb)           optional: two plants of this kind (the actual
                                               and nominal arm) at one state, sharing work
    regressor(plant, q, dq, v, a, out)         optional: Y(q, q', v, a) (n x p) with
                                               Y theta = H a + C(q, q') v + G (Slotine-Li)
    parameters(plant, out)                     with ``regressor``: theta (p) of the plant
    parameter_names(header)                    with ``regressor``, Python: the p names of
                                               theta (their count is p)

The engine (``manipctl.engine``) generates the dispatch over the list, so a kind is one
module of kernels (its compiled functions and a ``KIND`` record, in this package), one
builder (``plants.<arm>``: the ``PlantModel`` it packs) and one entry in ``plants.kinds.ARMS``.

Imports nothing of manipctl. Used by every kind module here (its ``KIND``) and by
``plants.model`` (the ``Arm`` record names its kind).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class PlantKind:
    name: str
    mass_matrix: Callable
    bias: Callable
    gravity: Callable
    coriolis_matrix: Callable
    mass_matrix_and_bias: Callable
    pair: Callable | None = None
    regressor: Callable | None = None
    parameters: Callable | None = None
    parameter_names: Callable | None = None

    def __post_init__(self):
        given = [f is not None for f in (self.regressor, self.parameters,
                                          self.parameter_names)]
        if any(given) and not all(given):
            raise TypeError(f"plant kind '{self.name}': regressor, parameters and "
                            "parameter_names come together")
