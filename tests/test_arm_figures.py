"""Stick pictures of a URDF arm: the joint points are the chain kernel's own joint origins,
and the pose figure and the animation are written from a run."""

import numpy as np
from click.testing import CliRunner

from manipctl import figures_arm, plants
from manipctl.cli import main
from manipctl.plants.kernels import chain as kchain
from manipctl.scenario import load


def test_points_are_the_kernel_joint_origins():
    _, nominal = plants.build(load("panda").plant)
    arm = figures_arm.StickArm(nominal)
    plant = nominal.bundle()
    ws = plant.ws
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, nominal.dof)
        kchain.mass_matrix(plant, q, np.zeros((nominal.dof, nominal.dof)))
        pts = arm.points(q)
        np.testing.assert_allclose(pts[1:nominal.dof + 1],
                                   ws[:nominal.dof, kchain.W_POS:kchain.W_POS + 3], atol=1e-14)
        # the tool (panda_hand_tcp) sits 0.107 + 0.1034 m along joint 7's axis
        axis = ws[nominal.dof - 1, kchain.W_S:kchain.W_S + 3]
        np.testing.assert_allclose(pts[-1] - pts[nominal.dof], 0.2104 * axis, atol=1e-12)


def test_pose_figure_and_animation(tmp_path):
    run = tmp_path / "ur5"
    result = CliRunner().invoke(main, ["run", "ur5", "--set", "sim.horizon=0.5",
                                       "--no-figures", "--out", str(run)])
    assert result.exit_code == 0, result.output
    result = CliRunner().invoke(main, ["arm", str(run), "--times", "0,0.25,0.49",
                                       "--animate", "--fps", "8"])
    assert result.exit_code == 0, result.output
    assert (run / "figures" / "arm_pose.png").stat().st_size > 10_000
    from PIL import Image

    with Image.open(run / "arm.gif") as gif:
        assert gif.n_frames == 5       # t = 0, 0.125, 0.25, 0.375, 0.5 (the horizon's row)
        # 8 frames per second: 125 ms, which GIF stores in whole hundredths of a second
        assert abs(gif.info["duration"] - 125) < 10
        assert gif.info["loop"] == 0              # loops for ever
    bad = CliRunner().invoke(main, ["arm", str(run), "--times", "7"])
    assert bad.exit_code == 2 and "outside the run" in bad.output
