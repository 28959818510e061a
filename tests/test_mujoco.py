"""MuJoCo, built from the same URDF, as an independent plant: one-step accelerations agree
with the compiled chain kernels to 1e-9, and the closed loop with MuJoCo integrating the arm
(Python RK4 on the same grid) follows the compiled loop."""

import numpy as np
import pytest

from manipctl.plants import dynamics, mujoco_plant
from manipctl.scenario import load
from manipctl.simulation import prepare
from manipctl.verification import crosscheck


@pytest.mark.parametrize("name", ("panda", "ur5"))
def test_one_step_accelerations(name):
    inputs = prepare(load(name))
    for plant, own_inertia in ((inputs.nominal, True), (inputs.actual, False)):
        arm = mujoco_plant.build(plant, use_urdf_inertia=own_inertia)
        assert arm.model.nv == plant.dof
        rng = np.random.default_rng(5)
        for _ in range(30):
            q = rng.uniform(-np.pi, np.pi, plant.dof)
            v = rng.normal(0.0, 2.0, plant.dof)
            tau = rng.normal(0.0, 20.0, plant.dof)
            ref = dynamics.forward_dynamics(plant, q, v, tau)
            got = arm.acceleration(q, v, tau)
            assert np.max(np.abs(got - ref)) <= 1e-9 * max(1.0, np.max(np.abs(ref)))
            np.testing.assert_allclose(arm.mass_matrix(q), dynamics.mass_matrix(plant, q),
                                       rtol=0, atol=1e-12)


def test_mujoco_reads_the_panda_urdf_like_pinocchio():
    """With MuJoCo's own reading of the URDF inertials (hand and fingers fused into link 7
    by MuJoCo, by Pinocchio's reduced model on our side) the nominal arms agree."""
    inputs = prepare(load("panda"))
    arm = mujoco_plant.build(inputs.nominal, use_urdf_inertia=True)
    moving = arm.model.body_mass[arm.model.jnt_bodyid]
    np.testing.assert_allclose(moving, inputs.nominal.metadata["link_mass"], rtol=0, atol=1e-12)
    assert moving[-1] == pytest.approx(0.735522 + 0.73 + 2 * 0.015)   # link7 + hand + fingers


def test_short_closed_loop_crosscheck():
    report = crosscheck.crosscheck(load("ur5"), horizon=0.3, states=10)
    assert report.status == "ok"
    assert max(report.acceleration_error.values()) <= crosscheck.ACCELERATION_TOLERANCE
    assert report.max_position_difference <= crosscheck.TRAJECTORY_TOLERANCE
    assert report.passed


def test_one_step_on_a_skew_chain(tmp_path):
    """Negative and skew axes, rotated inertial frames: MuJoCo's own reading of the URDF."""
    from test_urdf_plant import unaligned_chain

    from manipctl.plants import urdf
    from manipctl.plants.kinds import code
    from manipctl.plants.urdf import UrdfConfig

    _, nominal = urdf.models(UrdfConfig(path=str(unaligned_chain(tmp_path))),
                             kind=code("serial-chain"))
    arm = mujoco_plant.build(nominal, use_urdf_inertia=True)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, v, tau = rng.uniform(-3, 3, 4), rng.normal(0, 2, 4), rng.normal(0, 5, 4)
        ref = dynamics.forward_dynamics(nominal, q, v, tau)
        assert np.max(np.abs(arm.acceleration(q, v, tau) - ref)) <= 1e-9 * max(
            1.0, np.max(np.abs(ref)))
