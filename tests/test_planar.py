"""The planar n-link arm (plants.kernels.planar and plants.planar), the worked example of a
plant kind: against the letter's two-link arm for n = 2, and the Euler-Lagrange identities
for n = 4."""

import numpy as np
import pytest

import manipctl
from manipctl.errors import ConfigError
from manipctl.plants import dynamics, planar, twolink
from manipctl.plants.kinds import code
from manipctl.scenario import load

RNG = np.random.default_rng(11)
STATES = [(RNG.uniform(-2.5, 2.5, 4), RNG.uniform(-2.0, 2.0, 4)) for _ in range(8)]
PLANAR = code("planar")               # the kind number the list gives the planar arm
ARM4 = planar.model([1.0, 0.7, 0.5, 0.3], [0.8, 1.2, 0.6, 0.4], [2.0, 1.0, 0.5, 0.0],
                    kind=PLANAR)


def test_two_links_are_the_letters_euler_lagrange_arm():
    p = planar.model([1.0, 0.8], [0.5, 1.5], [5.0, 5.0], kind=PLANAR)
    t = twolink.model(twolink.ACTUAL, "lagrange", kind=code("twolink"))
    for q, v in STATES:
        q, v = q[:2], v[:2]
        for fn in (dynamics.mass_matrix, dynamics.gravity):
            assert np.allclose(fn(p, q), fn(t, q), rtol=0, atol=1e-13)
        for fn in (dynamics.bias, dynamics.coriolis_matrix):
            assert np.allclose(fn(p, q, v), fn(t, q, v), rtol=0, atol=1e-13)


def test_mass_matrix_is_symmetric_positive_definite():
    for q, _ in STATES:
        h = dynamics.mass_matrix(ARM4, q)
        assert np.array_equal(h, h.T)
        assert np.linalg.eigvalsh(h).min() > 0


def _potential(q):
    lengths, masses = [1.0, 0.7, 0.5, 0.3], [0.8, 1.2, 0.6, 0.4]
    theta = np.cumsum(q)
    heights = np.cumsum(np.array(lengths) * np.sin(theta))
    return 9.81 * float(np.dot(masses, heights))


def _kinetic(q, v):
    lengths, masses = np.array([1.0, 0.7, 0.5, 0.3]), np.array([0.8, 1.2, 0.6, 0.4])
    theta, omega = np.cumsum(q), np.cumsum(v)
    vx = np.cumsum(-lengths * np.sin(theta) * omega)
    vy = np.cumsum(lengths * np.cos(theta) * omega)
    rotors = 0.5 * np.dot([2.0, 1.0, 0.5, 0.0], v * v)
    return 0.5 * float(np.dot(masses, vx * vx + vy * vy)) + rotors


def test_kinetic_energy_and_gravity_from_the_point_masses():
    """1/2 q'^T H q' is the point masses' kinetic energy (plus the rotors'), and G is the
    gradient of their potential (central differences)."""
    eps = 1e-6
    for q, v in STATES:
        assert 0.5 * v @ dynamics.mass_matrix(ARM4, q) @ v == pytest.approx(_kinetic(q, v),
                                                                           rel=1e-12)
        grad = [(_potential(q + eps * e) - _potential(q - eps * e)) / (2 * eps)
                for e in np.eye(4)]
        assert np.allclose(dynamics.gravity(ARM4, q), grad, atol=1e-6)


def test_coriolis_is_christoffel_and_h_dot_minus_2c_is_skew():
    eps = 1e-6
    for q, v in STATES:
        c = dynamics.coriolis_matrix(ARM4, q, v)
        bias = dynamics.bias(ARM4, q, v) - dynamics.gravity(ARM4, q)
        assert np.allclose(c @ v, bias, atol=1e-12)
        h_dot = (dynamics.mass_matrix(ARM4, q + eps * v)
                 - dynamics.mass_matrix(ARM4, q - eps * v)) / (2 * eps)
        n = h_dot - 2 * c
        assert np.abs(n + n.T).max() < 1e-7


def test_the_shipped_planar_scenario_keeps_the_funnel_with_the_letters_law():
    r = manipctl.simulate(load("planar3"))
    assert r.status == "ok" and r.dof == 3
    assert max(r.metrics["max_abs_error_after_Ts"]) < 1e-3


def test_energy_balance_in_closed_loop():
    """No disturbance, no faults: the work of the torque equals the change of energy."""
    sc = load("planar3", ["disturbance=[]", "faults.effectiveness=[]", "faults.additive=[]",
                          "sim.horizon=1.5", "plant.planar.nominal_masses=[0.5, 1.5, 1.0]"])
    r = manipctl.simulate(sc, "ctc")
    arm = manipctl.plants.build(sc.plant)[0]

    def energy(q, v):
        theta = np.cumsum(q)
        heights = np.cumsum(np.array([1.0, 0.8, 0.6]) * np.sin(theta))
        return (0.5 * v @ dynamics.mass_matrix(arm, q) @ v
                + 9.81 * float(np.dot([0.5, 1.5, 1.0], heights)))

    work = np.trapezoid(np.sum(r.tau * r.dq, axis=1), r.t)
    change = energy(r.q[-1], r.dq[-1]) - energy(r.q[0], r.dq[0])
    assert abs(work - change) < 1e-5 * max(1.0, abs(change))


@pytest.mark.parametrize("override, needle", [
    ("plant.planar.masses=[1.0, 2.0]", "plant.planar.masses: expected 3 values"),
    ("plant.planar.lengths=[1.0, -0.8, 0.6]", "plant.planar.lengths: must be > 0"),
    ("plant.planar.rotor_inertia=[1.0, -2.0, 0.0]", "rotor_inertia: must be >= 0"),
    ("plant.model='printed'", "plant.planar: only for model = 'planar'"),
])
def test_bad_planar_settings_are_one_line(override, needle):
    with pytest.raises(ConfigError, match=needle.replace("[", r"\[")):
        load("planar3", [override])
