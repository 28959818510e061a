"""Serial revolute chains (URDF arms): recursive Newton-Euler and composite rigid body.

PLACEHOLDER until the URDF plant lands: every quantity is NaN.
"""

import numpy as np

from .jit import kernel


@kernel
def mass_matrix(pi, pf, q, ws, out):
    out[:, :] = np.nan


@kernel
def bias(pi, pf, q, v, ws, out):
    out[:] = np.nan


@kernel
def gravity(pi, pf, q, ws, out):
    out[:] = np.nan


@kernel
def coriolis_matrix(pi, pf, q, v, ws, out):
    out[:, :] = np.nan
