"""The regressor Y(q, q', v, a) and theta0 of every plant kind, and the nominal model at any
state (``plants.access``, re-exported by ``lawkit``), against the plants' own dynamics and
Pinocchio's joint-torque regressor.

Y theta = H a + C(q, q') v + G with C each kind's own factorization (``coriolis_matrix``):
for v = q' this is the inverse dynamics Pinocchio's regressor gives; for v != q' (the
Slotine-Li form) it is checked against H a + C v + G from the plant's kernels."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from numba import njit

from manipctl import lawkit
from manipctl.errors import ConfigError
from manipctl.plants import access, dynamics, planar, twolink, urdf
from manipctl.plants.kernels import chain as kc
from manipctl.plants.kinds import code, kind_of
from manipctl.plants.urdf import UrdfConfig

TOL = 1e-12


def _states(n, count=20, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield tuple(rng.normal(0.0, s, n) for s in (1.5, 2.0, 2.0, 10.0))


def _tau(model, q, dq, v, a):
    """H a + C(q, q') v + G from the plant's own kernels."""
    return (dynamics.mass_matrix(model, q) @ a + dynamics.coriolis_matrix(model, q, dq) @ v
            + dynamics.gravity(model, q))


def _twolink(form, params=twolink.ACTUAL):
    return twolink.model(params, form, kind=code("twolink"))


def _planar(masses=(0.5, 1.5, 1.0, 0.7), rotor=(5.0, 5.0, 3.0, 1.0)):
    return planar.model((1.0, 0.8, 0.6, 0.5), masses, rotor, kind=code("planar"))


def _urdf(robot="panda", role=1, **kw):
    cfg = UrdfConfig(robot=robot, **kw)
    return urdf.models(cfg, kind=code("serial-chain"))[role]


MODELS = {"printed": lambda: _twolink("printed"), "lagrange": lambda: _twolink("lagrange"),
          "planar": _planar, "planar-1": lambda: planar.model((1.0,), (0.5,), (5.0,),
                                                              kind=code("planar")),
          "panda": _urdf, "ur5-actual": lambda: _urdf("ur5", 0, payload_mass=0.7,
                                                      payload_offset=(0.01, 0.02, 0.1),
                                                      mass_scale=(0.8, 1.2), seed=3)}


@pytest.mark.parametrize("name", MODELS)
def test_regressor_times_theta0_is_the_dynamics(name):
    model = MODELS[name]()
    theta = access.nominal_parameters(model)
    assert theta.size == access.parameter_count(model) > 0
    for q, dq, v, a in _states(model.dof):
        y = access.regressor_matrix(model, q, dq, v, a)
        tau = _tau(model, q, dq, v, a)
        assert np.abs(y @ theta - tau).max() <= TOL * max(1.0, np.abs(tau).max())


@pytest.mark.parametrize("robot", ("panda", "ur5"))
@pytest.mark.parametrize("role", (0, 1))
def test_chain_regressor_is_pinocchios(robot, role):
    """v = q': Pinocchio's computeJointTorqueRegressor, column for column (its 10 per
    body; the armature columns are a_i on row i), and theta0 its dynamic parameters."""
    plant = _urdf(robot, role, payload_mass=0.7, payload_offset=(0.01, 0.02, 0.1),
                  payload_radius=0.03, mass_scale=(0.8, 1.2), inertia_scale=(0.9, 1.1),
                  seed=3)
    ref = urdf.pinocchio_model(plant)
    data = ref.createData()
    n = plant.dof
    theta = access.nominal_parameters(plant)
    expected = np.concatenate([ref.inertias[i].toDynamicParameters() for i in range(1, n + 1)])
    assert np.abs(theta[:10 * n] - expected).max() <= TOL
    assert np.array_equal(theta[10 * n:], [ref.armature[ref.joints[i].idx_v]
                                           for i in range(1, n + 1)])
    for q, dq, _, a in _states(n):
        y = access.regressor_matrix(plant, q, dq, dq, a)
        y_pin = pin.computeJointTorqueRegressor(ref, data, q, dq, a)
        assert np.abs(y[:, :10 * n] - y_pin).max() <= TOL * max(1.0, np.abs(y_pin).max())
        assert np.array_equal(y[:, 10 * n:], np.diag(a))


def test_chain_regressor_with_armature():
    """The armature columns: with a rotor inertia on every joint Y theta0 still is H a +
    C v + G (H counts the armature)."""
    plant = _urdf("ur5", 1)
    pf = np.array(plant.params)
    for i in range(plant.dof):
        pf[kc.HEADER + i * kc.JOINT_WIDTH + kc.P_ARMATURE] = 0.1 * (i + 1)
    plant = dataclasses.replace(plant, params=pf)
    theta = access.nominal_parameters(plant)
    assert np.allclose(theta[10 * plant.dof:], 0.1 * np.arange(1, plant.dof + 1))
    for q, dq, v, a in _states(plant.dof, 5):
        tau = _tau(plant, q, dq, v, a)
        y = access.regressor_matrix(plant, q, dq, v, a)
        assert np.abs(y @ theta - tau).max() <= TOL * max(1.0, np.abs(tau).max())


@pytest.mark.parametrize("form", ("printed", "lagrange"))
def test_twolink_is_linear_in_the_rotor_inertias_and_masses(form):
    """theta = (J1, J2, m1, m2): Y depends on r1, r2 and g only, so the Y of one arm times
    another arm's theta is that arm's dynamics (both forms)."""
    other = twolink.TwoLinkParameters(J1=2.0, J2=7.0, m1=0.9, m2=0.3)
    a_model, b_model = _twolink(form), _twolink(form, other)
    theta_b = access.nominal_parameters(b_model)
    assert np.array_equal(theta_b, [2.0, 7.0, 0.9, 0.3])
    assert access.parameter_names(a_model) == ("J1", "J2", "m1", "m2")
    for q, dq, v, a in _states(2):
        y_a = access.regressor_matrix(a_model, q, dq, v, a)
        tau_b = _tau(b_model, q, dq, v, a)
        assert np.abs(y_a @ theta_b - tau_b).max() <= TOL * max(1.0, np.abs(tau_b).max())


def test_planar_is_linear_in_its_masses_and_rotor_inertias():
    a_model = _planar()
    b_model = _planar(masses=(1.1, 0.2, 0.4, 2.0), rotor=(0.5, 1.0, 0.0, 4.0))
    theta_b = access.nominal_parameters(b_model)
    assert np.array_equal(theta_b, [1.1, 0.2, 0.4, 2.0, 0.5, 1.0, 0.0, 4.0])
    for q, dq, v, a in _states(4):
        tau_b = _tau(b_model, q, dq, v, a)
        y_a = access.regressor_matrix(a_model, q, dq, v, a)
        assert np.abs(y_a @ theta_b - tau_b).max() <= TOL * max(1.0, np.abs(tau_b).max())


# ---------------------------------------------------------------------- inside a law
@njit(_nrt=False)
def _evaluate(model, q, dq, v, a, h, c, g, b, m, y, theta):
    """Every model function of lawkit, compiled without numba's allocator: one that
    allocated would not compile here."""
    lawkit.mass_matrix_at(model, q, h)
    lawkit.coriolis_at(model, q, dq, c)
    lawkit.gravity_at(model, q, g)
    lawkit.velocity_terms_at(model, q, dq, v, b, m)
    lawkit.regressor(model, q, dq, v, a, y)
    lawkit.theta0(model, theta)


@pytest.mark.parametrize("name", ("printed", "lagrange", "planar", "panda"))
def test_model_at_any_state_matches_the_plant(name):
    """H0, C0, G0, C0 v + G0, Y and theta0 at a state the law chooses, through one
    dispatch over the kinds, allocation-free, equal to the plant's own functions."""
    model = MODELS[name]()
    n, p = model.dof, access.parameter_count(model)
    bundle = model.bundle()
    for q, dq, v, a in _states(n, 5, seed=4):
        h, c, m = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        g, b, y, theta = np.zeros(n), np.zeros(n), np.zeros((n, p)), np.zeros(p)
        _evaluate(bundle, q, dq, v, a, h, c, g, b, m, y, theta)
        assert np.array_equal(h, dynamics.mass_matrix(model, q))
        assert np.array_equal(c, dynamics.coriolis_matrix(model, q, dq))
        assert np.array_equal(g, dynamics.gravity(model, q))
        expect = dynamics.coriolis_matrix(model, q, dq) @ v + dynamics.gravity(model, q)
        assert np.abs(b - expect).max() <= TOL * max(1.0, np.abs(expect).max())
        assert np.array_equal(y, access.regressor_matrix(model, q, dq, v, a))
        assert np.array_equal(theta, access.nominal_parameters(model))


def test_a_kind_without_a_regressor_is_one_line(monkeypatch):
    """A plant kind of one's own without a regressor: asking for one is one line naming
    the asker and the kind; the compiled dispatch gives NaN, never a stale array."""
    model = _twolink("lagrange")
    bare = dataclasses.replace(kind_of(model), regressor=None, parameters=None,
                               parameter_names=None)
    monkeypatch.setattr(access, "kind_of", lambda m: bare)
    assert access.parameter_count(model) == 0
    with pytest.raises(ConfigError) as err:
        access.check_regressor(model, "controller 'x'")
    assert str(err.value).startswith("controller 'x': needs a regressor, and the plant kind "
                                     "'twolink' (twolink-lagrange) has none")
    assert "\n" not in str(err.value)


def test_a_kind_gives_all_three_regressor_functions_or_none():
    kind = kind_of(_twolink("printed"))
    with pytest.raises(TypeError, match="come together"):
        dataclasses.replace(kind, parameters=None)
