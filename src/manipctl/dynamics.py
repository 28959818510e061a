"""Plain functions of a ``PlantModel`` and a state: the dynamics quantities of eq. (1).

These allocate and are meant for analysis and tests; the simulator calls the same kernels
without allocation.
"""

from __future__ import annotations

import numpy as np

from .kernels import linalg
from .kernels import plant as kplant


def _vec(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).copy()


def mass_matrix(model, q) -> np.ndarray:
    hi, pf, ws = model.kernel_arrays()
    out = np.zeros((model.dof, model.dof))
    kplant.mass_matrix(hi, pf, _vec(q), ws, out)
    return out


def bias(model, q, v) -> np.ndarray:
    """C(q, q') q' + G(q)."""
    hi, pf, ws = model.kernel_arrays()
    out = np.zeros(model.dof)
    kplant.bias(hi, pf, _vec(q), _vec(v), ws, out)
    return out


def gravity(model, q) -> np.ndarray:
    hi, pf, ws = model.kernel_arrays()
    out = np.zeros(model.dof)
    kplant.gravity(hi, pf, _vec(q), ws, out)
    return out


def coriolis_matrix(model, q, v) -> np.ndarray:
    hi, pf, ws = model.kernel_arrays()
    out = np.zeros((model.dof, model.dof))
    kplant.coriolis_matrix(hi, pf, _vec(q), _vec(v), ws, out)
    return out


def forward_dynamics(model, q, v, tau) -> np.ndarray:
    """q'' = H^-1 (tau - C q' - G)."""
    h = mass_matrix(model, q)
    rhs = _vec(tau) - bias(model, q, v)
    out = np.zeros(model.dof)
    linalg.cholesky_solve(h, rhs, np.zeros_like(h), out)
    return out
