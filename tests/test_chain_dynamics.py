"""The compiled serial-chain dynamics (plants/kernels/chain.py) against Pinocchio, and the
identities of a Lagrangian arm: H symmetric positive definite, C q' + G = RNEA,
H' - 2C skew-symmetric (H' by central differences along q')."""

import numpy as np
import pinocchio as pin
import pytest

from manipctl.plants import dynamics, urdf
from manipctl.plants.kernels import chain as kc
from manipctl.plants.kinds import code
from manipctl.plants.urdf import UrdfConfig

TOL = 1e-12                      # measured: 4.3e-14 at worst (UR5 bias)
ROBOTS = ("panda", "ur5")
CHAIN = code("serial-chain")       # the kind number the list gives the URDF arms


def _models(robot, **kw):
    cfg = UrdfConfig(robot=robot, **kw)
    path, locked, _ = urdf.resolve(cfg)
    return urdf.load(path, locked), urdf.models(cfg, kind=CHAIN)


def _pin_with_bodies(model, plant):
    """A copy of the Pinocchio model carrying the bodies packed in ``plant``."""


    m = model.copy()
    pf = np.asarray(plant.params)
    for i in range(plant.dof):
        b = kc.HEADER + i * kc.JOINT_WIDTH
        m.inertias[i + 1] = pin.Inertia(pf[b + kc.P_MASS], pf[b + kc.P_COM:b + kc.P_COM + 3],
                                        pf[b + kc.P_INERTIA:b + kc.P_INERTIA + 9].reshape(3, 3))
    return m


def _states(n, count=25, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 2.0, n),
               rng.normal(0.0, 10.0, n))


def _full(h):
    return np.triu(h) + np.triu(h, 1).T


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("role", ("nominal", "actual"))
def test_matches_pinocchio(robot, role):
    model, (actual, nominal) = _models(robot, payload_mass=0.7,
                                       payload_offset=(0.01, 0.02, 0.1), payload_radius=0.03,
                                       mass_scale=(0.8, 1.2), inertia_scale=(0.9, 1.1), seed=3)
    plant = nominal if role == "nominal" else actual
    ref = model if role == "nominal" else _pin_with_bodies(model, actual)
    data = ref.createData()
    n = plant.dof
    for q, v, tau in _states(n):
        h = _full(pin.crba(ref, data, q))
        np.testing.assert_allclose(dynamics.mass_matrix(plant, q), h, rtol=0, atol=TOL)
        np.testing.assert_allclose(dynamics.bias(plant, q, v),
                                   pin.nonLinearEffects(ref, data, q, v), rtol=0, atol=TOL)
        np.testing.assert_allclose(dynamics.bias(plant, q, v),
                                   pin.rnea(ref, data, q, v, np.zeros(n)), rtol=0, atol=TOL)
        np.testing.assert_allclose(dynamics.gravity(plant, q),
                                   pin.computeGeneralizedGravity(ref, data, q), rtol=0, atol=TOL)
        np.testing.assert_allclose(dynamics.coriolis_matrix(plant, q, v),
                                   pin.computeCoriolisMatrix(ref, data, q, v), rtol=0, atol=TOL)
        # forward dynamics: compare H (q'' - q''_pin) (a torque residual, conditioning-free)
        # and q'' itself relative to its size
        qdd = dynamics.forward_dynamics(plant, q, v, tau)
        qdd_pin = pin.aba(ref, data, q, v, tau)
        np.testing.assert_allclose(h @ (qdd - qdd_pin), 0.0, atol=TOL)
        assert np.max(np.abs(qdd - qdd_pin)) <= TOL * max(1.0, np.max(np.abs(qdd_pin)))


@pytest.mark.parametrize("robot", ROBOTS)
def test_lagrangian_identities(robot):
    _, (actual, _) = _models(robot, payload_mass=0.5, mass_scale=(0.9, 1.1), seed=1)
    n = actual.dof
    eps = 1e-6
    for q, v, _ in _states(n, count=10, seed=4):
        h = dynamics.mass_matrix(actual, q)
        np.testing.assert_array_equal(h, h.T)
        assert np.linalg.eigvalsh(h).min() > 0.0
        c = dynamics.coriolis_matrix(actual, q, v)
        g = dynamics.gravity(actual, q)
        np.testing.assert_allclose(c @ v + g, dynamics.bias(actual, q, v), atol=1e-11)
        h_dot = (dynamics.mass_matrix(actual, q + eps * v)
                 - dynamics.mass_matrix(actual, q - eps * v)) / (2 * eps)
        n_mat = h_dot - 2.0 * c
        assert np.max(np.abs(n_mat + n_mat.T)) < 1e-7 * max(1.0, np.max(np.abs(h_dot)))





@pytest.mark.parametrize("robot", ROBOTS)
def test_shared_workspace_cache(robot):
    """mass_matrix and bias share a kinematics pass cached on q in ws: reusing one ws across
    states must give the values of fresh workspaces."""
    _, (actual, _) = _models(robot)
    plant = actual.bundle()
    n = actual.dof
    out_h = np.zeros((n, n))
    out_b = np.zeros(n)
    for q, v, _ in _states(n, count=6, seed=9):
        for _repeat in range(2):
            kc.mass_matrix(plant, q, out_h)
            kc.bias(plant, q, v, out_b)
            np.testing.assert_array_equal(out_h, dynamics.mass_matrix(actual, q))
            np.testing.assert_array_equal(out_b, dynamics.bias(actual, q, v))


def test_payload_merge_matches_pinocchio_inertia_sum():
    """add_payload's parallel-axis merge equals Pinocchio's Inertia addition."""
    model, _ = _models("panda")
    mass, com, inertia = urdf.body_parameters(model)
    offset = np.array([0.02, -0.01, 0.2])
    m2, c2, i2 = urdf.add_payload(mass, com, inertia, 0.8, offset, 0.05)
    body = model.inertias[model.njoints - 1]
    ball = pin.Inertia(0.8, offset, np.eye(3) * 0.4 * 0.8 * 0.05**2)
    total = body + ball
    assert m2[-1] == pytest.approx(total.mass, abs=1e-14)
    np.testing.assert_allclose(c2[-1], total.lever, atol=1e-14)
    np.testing.assert_allclose(i2[-1], total.inertia, atol=1e-14)
    np.testing.assert_array_equal(m2[:-1], mass[:-1])


@pytest.mark.parametrize("robot", ROBOTS)
def test_pair_equals_separate_calls(robot):
    """The closed loop's pair call (actual and nominal at one state, sharing frames and RNEA
    motion) gives the separate calls' results bit for bit, also when the kinematics differ."""
    _, (actual, nominal) = _models(robot, payload_mass=0.4, mass_scale=(0.8, 1.2), seed=5)
    n = actual.dof
    moved = np.array(nominal.params)
    moved[kc.HEADER + kc.P_POS] += 0.01                  # another placement of joint 1
    for other in (np.array(nominal.params), moved):
        a = actual.bundle()
        b = nominal.bundle()._replace(params=other)
        for q, v, _ in _states(n, count=5, seed=6):
            ha, hb = np.zeros((n, n)), np.zeros((n, n))
            ba, bb = np.zeros(n), np.zeros(n)
            kc.pair(a, b, q, v, ha, ba, hb, bb)
            for plant, h, bias in ((a, ha, ba), (b, hb, bb)):
                fresh = plant._replace(ws=np.zeros(actual.workspace_shape))
                h_ref, b_ref = np.zeros((n, n)), np.zeros(n)
                kc.mass_matrix(fresh, q, h_ref)
                kc.bias(fresh, q, v, b_ref)
                np.testing.assert_array_equal(h, h_ref)
                np.testing.assert_array_equal(bias, b_ref)
