"""Dynamics identities of the two-link arm (eq. 26 and its Euler-Lagrange form)."""

import numpy as np
import pytest

from manipctl.plants import dynamics
from manipctl.plants.kernels import twolink as ktwolink
from manipctl.plants.kinds import code
from manipctl.plants.twolink import ACTUAL, NOMINAL, model

RNG = np.random.default_rng(7)
STATES = [(RNG.uniform(-np.pi, np.pi, 2), RNG.uniform(-3, 3, 2)) for _ in range(50)]
TWOLINK = code("twolink")             # the kind number the list gives the two-link arm


@pytest.mark.parametrize("form", ["printed", "lagrange"])
@pytest.mark.parametrize("params", [ACTUAL, NOMINAL])
def test_inertia_symmetric_positive_definite(form, params):
    arm = model(params, form, kind=TWOLINK)
    for q, _ in STATES:
        h = dynamics.mass_matrix(arm, q)
        assert np.allclose(h, h.T, atol=0, rtol=0)
        assert np.linalg.eigvalsh(h).min() > 0.1


@pytest.mark.parametrize("form", ["printed", "lagrange"])
def test_coriolis_matrix_times_velocity_is_the_velocity_term(form):
    arm = model(ACTUAL, form, kind=TWOLINK)
    for q, v in STATES:
        c = dynamics.coriolis_matrix(arm, q, v)
        assert np.allclose(c @ v, dynamics.bias(arm, q, v) - dynamics.gravity(arm, q),
                           atol=1e-12)


def _h_dot(arm, q, v, eps=1e-6):
    return (dynamics.mass_matrix(arm, q + eps * v) - dynamics.mass_matrix(arm, q - eps * v)) / (
        2 * eps)


def test_lagrange_h_dot_minus_2c_is_skew_symmetric():
    arm = model(ACTUAL, "lagrange", kind=TWOLINK)
    for q, v in STATES:
        n = _h_dot(arm, q, v) - 2 * dynamics.coriolis_matrix(arm, q, v)
        assert np.abs(n + n.T).max() < 1e-8


def test_lagrange_gravity_is_the_gradient_of_the_potential():
    arm = model(ACTUAL, "lagrange", kind=TWOLINK)
    p = arm.bundle()
    eps = 1e-6
    for q, _ in STATES:
        grad = [(ktwolink.potential_energy(p, q + eps * e) - ktwolink.potential_energy(
            p, q - eps * e)) / (2 * eps) for e in np.eye(2)]
        assert np.allclose(grad, dynamics.gravity(arm, q), atol=1e-7)


def test_printed_model_departs_from_euler_lagrange():
    """Documents docs/reading/letter.md, section 5: the printed eq. (26) has no
    potential and no skew C."""
    arm = model(ACTUAL, "printed", kind=TWOLINK)
    q, v = np.array([0.4, -0.7]), np.array([0.8, -1.1])
    eps = 1e-6
    jac = np.column_stack([(dynamics.gravity(arm, q + eps * e) - dynamics.gravity(
        arm, q - eps * e)) / (2 * eps) for e in np.eye(2)])
    # a gradient field has a symmetric Jacobian; the printed G does not
    assert abs(jac[0, 1] - jac[1, 0]) > 1.0
    n = _h_dot(arm, q, v) - 2 * dynamics.coriolis_matrix(arm, q, v)
    assert np.abs(n + n.T).max() > 0.1
    # and h12 lacks m2 r2^2 compared with the consistent arm
    lag = model(ACTUAL, "lagrange", kind=TWOLINK)
    diff = dynamics.mass_matrix(lag, q) - dynamics.mass_matrix(arm, q)
    assert diff[0, 1] == pytest.approx(ACTUAL.m2 * ACTUAL.r2**2)


def test_forward_dynamics_inverts_the_model():
    arm = model(ACTUAL, "lagrange", kind=TWOLINK)
    for q, v in STATES[:10]:
        tau = RNG.normal(size=2) * 20
        qdd = dynamics.forward_dynamics(arm, q, v, tau)
        lhs = dynamics.mass_matrix(arm, q) @ qdd + dynamics.bias(arm, q, v)
        assert np.allclose(lhs, tau, atol=1e-10)
