"""Loading URDF arms: limits read from the file, the recorded uncertainty draw, and one-line
ModelErrors naming the file for URDFs the chain plant cannot use."""

import numpy as np
import pytest
from click.testing import CliRunner

from manipctl import plants
from manipctl.cli import main
from manipctl.errors import ModelError
from manipctl.plants import urdf
from manipctl.plants.kinds import code
from manipctl.plants.urdf import UrdfConfig
from manipctl.scenario import load

CHAIN = code("serial-chain")       # the kind number the list gives the URDF arms
LINK = ('<link name="{0}"><inertial><origin xyz="0 0 0.1"/><mass value="1"/>'
        '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>')
JOINT = ('<joint name="{0}" type="{1}"><parent link="{2}"/><child link="{3}"/>'
         '<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>'
         '<limit lower="-1" upper="1" effort="5" velocity="2"/></joint>')


def _robot(links, joints):
    return ('<?xml version="1.0"?><robot name="t">' + "".join(LINK.format(x) for x in links)
            + "".join(JOINT.format(*j) for j in joints) + "</robot>")


def _write(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(path, locked=()):
    with pytest.raises(ModelError) as info:
        urdf.load(str(path), tuple(locked))
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    return message


def test_missing_file(tmp_path):
    assert "no such file" in _error(tmp_path / "nope.urdf")


def test_garbage_xml(tmp_path):
    assert "not valid XML" in _error(_write(tmp_path, "<robot><link name='a'>"))


def test_not_a_robot(tmp_path):
    assert "<sdf>" in _error(_write(tmp_path, "<sdf version='1.6'></sdf>"))


def test_branching_tree(tmp_path):
    text = _robot(["base", "a", "b"], [("j1", "revolute", "base", "a"),
                                       ("j2", "revolute", "base", "b")])
    assert "not a serial chain" in _error(_write(tmp_path, text))


def test_prismatic_joint(tmp_path):
    text = _robot(["base", "a", "b"], [("j1", "revolute", "base", "a"),
                                       ("slide", "prismatic", "a", "b")])
    message = _error(_write(tmp_path, text))
    assert "'slide' is prismatic" in message and "revolute joints only" in message


def test_continuous_joint_is_refused(tmp_path):
    text = _robot(["base", "a"], [("spin", "continuous", "base", "a")])
    assert "'spin' is continuous" in _error(_write(tmp_path, text))


def test_unknown_locked_joint(tmp_path):
    text = _robot(["base", "a"], [("j1", "revolute", "base", "a")])
    assert "locked joint 'j9'" in _error(_write(tmp_path, text), ["j9"])


def test_small_chain_from_a_file(tmp_path):
    """A two-joint URDF written here: limits read, fixed joints merged, the kernel agrees
    with Pinocchio."""
    import pinocchio as pin

    text = _robot(["base", "a", "b", "tip"], [("j1", "revolute", "base", "a"),
                                              ("j2", "revolute", "a", "b"),
                                              ("tool", "fixed", "b", "tip")])
    path = _write(tmp_path, text)
    actual, nominal = urdf.models(UrdfConfig(path=str(path)), kind=CHAIN)
    assert nominal.dof == 2 and nominal.joint_names == ("j1", "j2")
    np.testing.assert_array_equal(nominal.position_limits, [[-1, 1], [-1, 1]])
    np.testing.assert_array_equal(nominal.effort_limits, [5, 5])
    np.testing.assert_array_equal(nominal.velocity_limits, [2, 2])
    model = urdf.load(str(path))
    assert model.inertias[2].mass == pytest.approx(2.0)      # tip merged into b
    q = np.array([0.3, -0.7])
    from manipctl.plants import dynamics

    np.testing.assert_allclose(dynamics.gravity(nominal, q),
                               pin.computeGeneralizedGravity(model, model.createData(), q),
                               atol=1e-12)


def test_panda_and_ur5_limits_from_the_urdf():
    actual, nominal = urdf.models(UrdfConfig(robot="panda"), kind=CHAIN)
    assert nominal.dof == 7
    assert nominal.joint_names[0] == "panda_joint1"
    np.testing.assert_allclose(nominal.position_limits[3], [-3.0718, -0.0698])
    np.testing.assert_allclose(nominal.effort_limits, [87] * 4 + [12] * 3)
    np.testing.assert_allclose(nominal.velocity_limits, [2.175] * 4 + [2.61] * 3)
    _, ur5 = urdf.models(UrdfConfig(robot="ur5"), kind=CHAIN)
    assert ur5.dof == 6
    np.testing.assert_allclose(ur5.effort_limits, [150] * 3 + [28] * 3)
    assert urdf.robots_directory().is_dir()


def test_uncertainty_draw_is_seeded_and_recorded():
    cfg = UrdfConfig(robot="ur5", payload_mass=0.5, mass_scale=(0.8, 1.2), seed=11)
    a1, n1 = urdf.models(cfg, kind=CHAIN)
    a2, _ = urdf.models(UrdfConfig(robot="ur5", payload_mass=0.5, mass_scale=(0.8, 1.2),
                                   seed=11), kind=CHAIN)
    a3, _ = urdf.models(UrdfConfig(robot="ur5", payload_mass=0.5, mass_scale=(0.8, 1.2),
                                   seed=12), kind=CHAIN)
    np.testing.assert_array_equal(a1.params, a2.params)
    assert not np.array_equal(a1.params, a3.params)
    draw = a1.metadata["uncertainty"]
    scale = np.array(draw["mass_scale"])
    assert draw["seed"] == 11 and np.all((scale >= 0.8) & (scale <= 1.2))
    masses = np.array(a1.metadata["link_mass"])
    np.testing.assert_allclose(masses[:-1], np.array(n1.metadata["link_mass"])[:-1] * scale[:-1])
    assert masses[-1] == pytest.approx(n1.metadata["link_mass"][-1] * scale[-1] + 0.5)
    record = plants.describe(load("panda").plant)
    assert record["uncertainty"]["seed"] == load("panda").plant.arm.seed


def test_cli_one_line_error_for_a_bad_urdf(tmp_path):
    import tomli_w

    bad = _write(tmp_path, "not xml at all <")
    table = load("ur5").to_table()
    table["plant"]["urdf"] = {"path": str(bad)}
    scenario = _write(tmp_path, tomli_w.dumps(table), "bad.toml")
    out = tmp_path / "run"
    result = CliRunner().invoke(main, ["run", str(scenario), "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: URDF")
    assert str(bad) in lines[0] and "not valid XML" in lines[0]
    assert not out.exists()


def test_config_rules():
    from manipctl.errors import ConfigError

    with pytest.raises(ConfigError, match="exactly one of robot and path"):
        load("ur5", ["plant.urdf.path='x.urdf'"])
    with pytest.raises(ConfigError, match="needs a \\[plant.urdf\\] table"):
        load("paper", ["plant.model='urdf'"])


UNALIGNED_LINK = ('<link name="{0}"><inertial><origin xyz="0.05 0.02 0.1" rpy="0.1 0.2 0.3"/>'
                  '<mass value="1.3"/><inertia ixx="0.02" iyy="0.015" izz="0.01" ixy="0.001" '
                  'ixz="-0.002" iyz="0.0005"/></inertial></link>')
UNALIGNED_JOINT = ('<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/>'
                   '<origin xyz="0.1 0.0 0.2" rpy="0.3 -0.2 0.5"/><axis xyz="{3}"/>'
                   '<limit lower="-1" upper="1" effort="5" velocity="2"/></joint>')


def unaligned_chain(tmp_path):
    """A 4-joint URDF with negative and skew axes, rotated placements and inertial frames."""
    axes = ["0 0 -1", "0.6 0.8 0", "-1 0 0", "0 1 0"]
    links = [f"l{i}" for i in range(5)]
    text = ('<robot name="skew">' + "".join(UNALIGNED_LINK.format(x) for x in links)
            + "".join(UNALIGNED_JOINT.format(f"j{i}", links[i], links[i + 1], a)
                      for i, a in enumerate(axes)) + "</robot>")
    return _write(tmp_path, text, "skew.urdf")


def test_unaligned_axes_match_pinocchio(tmp_path):
    import pinocchio as pin

    from manipctl.plants import dynamics

    path = unaligned_chain(tmp_path)
    model = urdf.load(str(path))
    assert "JointModelRevoluteUnaligned" in [j.shortname() for j in model.joints]
    _, nominal = urdf.models(UrdfConfig(path=str(path)), kind=CHAIN)
    data = model.createData()
    rng = np.random.default_rng(8)
    for _ in range(10):
        q, v = rng.uniform(-3, 3, 4), rng.normal(0, 2, 4)
        h = pin.crba(model, data, q)
        h = np.triu(h) + np.triu(h, 1).T
        np.testing.assert_allclose(dynamics.mass_matrix(nominal, q), h, atol=1e-12)
        np.testing.assert_allclose(dynamics.bias(nominal, q, v),
                                   pin.nonLinearEffects(model, data, q, v), atol=1e-12)
        np.testing.assert_allclose(dynamics.coriolis_matrix(nominal, q, v),
                                   pin.computeCoriolisMatrix(model, data, q, v), atol=1e-12)
