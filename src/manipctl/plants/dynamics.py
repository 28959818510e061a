"""Plain functions of a ``PlantModel`` and a state: the dynamics quantities of eq. (1).

These allocate and are meant for analysis, design rules, tests and user code. Each calls
the compiled functions of the model's own kind (``plants.kinds.KINDS[model.header[0]]``)
from Python: the same kernels that the engine's dispatch inlines into the closed loop,
without an engine.

Imports ``plants.kinds`` (the list) and ``manipctl.kernels.linalg``. Used by the design
rules (``controllers.design``, ``controllers.hinf_chen1994``), ``verification.crosscheck``
and the tests.
"""

from __future__ import annotations

import numpy as np

from ..kernels import linalg
from .kinds import kind_of


def _vec(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64).copy()


def mass_matrix(model, q) -> np.ndarray:
    out = np.zeros((model.dof, model.dof))
    kind_of(model).mass_matrix(model.bundle(), _vec(q), out)
    return out


def mass_matrices(model, q) -> np.ndarray:
    """H(q_k) for every row q_k of ``q`` (k x n), with one bundle: (k, n, n)."""
    routine = kind_of(model).mass_matrix
    bundle = model.bundle()
    q = np.asarray(q, dtype=np.float64)
    out = np.zeros((q.shape[0], q.shape[1], q.shape[1]))
    for k in range(q.shape[0]):
        routine(bundle, np.ascontiguousarray(q[k]), out[k])
    return out


def bias(model, q, v) -> np.ndarray:
    """C(q, q') q' + G(q)."""
    out = np.zeros(model.dof)
    kind_of(model).bias(model.bundle(), _vec(q), _vec(v), out)
    return out


def gravity(model, q) -> np.ndarray:
    out = np.zeros(model.dof)
    kind_of(model).gravity(model.bundle(), _vec(q), out)
    return out


def coriolis_matrix(model, q, v) -> np.ndarray:
    out = np.zeros((model.dof, model.dof))
    kind_of(model).coriolis_matrix(model.bundle(), _vec(q), _vec(v), out)
    return out


def forward_dynamics(model, q, v, tau) -> np.ndarray:
    """q'' = H^-1 (tau - C q' - G)."""
    h = mass_matrix(model, q)
    rhs = _vec(tau) - bias(model, q, v)
    out = np.zeros(model.dof)
    linalg.cholesky_solve(h, rhs, np.zeros_like(h), out)
    return out
