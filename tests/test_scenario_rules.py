"""Scenario rules at the level of the section dataclasses and the loader (the CLI's
one-line errors for the same rules are in test_cli.py)."""

import math

import pytest

from manipctl import controllers
from manipctl.config import Invalid, coerce, parse
from manipctl.errors import ConfigError
from manipctl.plants.twolink import ACTUAL, NOMINAL, TwoLinkParameters
from manipctl.plants.urdf import UrdfConfig
from manipctl.scenario import load
from manipctl.scenario.sections import PlantConfig, PPFConfig, SimConfig


def test_horizon_must_be_finite_before_the_step_count():
    with pytest.raises(Invalid, match="horizon: must be finite"):
        SimConfig(horizon=math.inf)
    with pytest.raises(ConfigError, match=r"^sim\.horizon: must be a finite number"):
        parse(SimConfig, {"horizon": math.inf}, "sim")


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
def test_coerce_rejects_non_finite_numbers(value):
    with pytest.raises(ConfigError, match=r"^a\.b: must be a finite number"):
        coerce(value, float, "a.b")
    with pytest.raises(ConfigError, match=r"^a\.b: must be a finite number"):
        coerce(value, float | tuple[float, ...], "a.b")
    with pytest.raises(ConfigError, match=r"^a\.b\[1\]: must be a finite number"):
        coerce([1.0, value], float | tuple[float, ...], "a.b")
    with pytest.raises(ConfigError, match=r"^ppf\.kappa: must be a finite number"):
        parse(PPFConfig, {"kappa": value}, "ppf")


def test_unions_still_pick_the_matching_option():
    assert coerce(2, float | tuple[float, ...], "x") == 2.0
    assert coerce([1, 2], float | tuple[float, ...], "x") == (1.0, 2.0)
    assert coerce(None, float | tuple[float, ...] | None, "x") is None
    with pytest.raises(ConfigError, match="expected float or a list of float"):
        coerce("fast", float | tuple[float, ...], "x")


def test_the_defaults_never_pass_through_coerce():
    """Omitted keys keep their defaults (stop = inf among them) and a resolved scenario
    reloads: no default is a non-finite number that coerce would now reject."""
    for name in ("paper", "ur5"):
        table = load(name).to_table()
        assert load(name).with_overrides([]).to_table() == table


def test_unknown_controller_names_the_key():
    with pytest.raises(ConfigError, match=r"^control\.controller: unknown controller 'x'"):
        load("paper", ["control.controller='x'"])
    with pytest.raises(ConfigError, match=r"^unknown controller 'x'"):
        controllers.get("x")


def test_two_link_parameters_only_for_two_link_plants():
    urdf = UrdfConfig(robot="ur5")
    with pytest.raises(Invalid, match="actual: two-link parameters are only for"):
        PlantConfig(model="urdf", arm=urdf, actual=ACTUAL)
    with pytest.raises(Invalid, match="nominal: two-link parameters are only for"):
        PlantConfig(model="urdf", arm=urdf, nominal=TwoLinkParameters(m1=1.0))
    plant = PlantConfig(model="urdf", arm=urdf)
    assert plant.actual is None and plant.nominal is None
    assert PlantConfig().actual == ACTUAL and PlantConfig().nominal == NOMINAL
    assert PlantConfig(model="lagrange", actual=NOMINAL).actual == NOMINAL
    with pytest.raises(ConfigError, match=r"^plant\.actual: two-link parameters"):
        load("ur5", ["plant.actual.m1=5"])
    with pytest.raises(ConfigError, match=r"^plant\.actual: two-link parameters"):
        load("paper", ["plant.model='urdf'", "plant.urdf.robot='ur5'"])
    assert set(load("ur5").to_table()["plant"]) == {"model", "gravity", "urdf", "engine"}


def test_an_arm_table_is_parsed_by_its_arm_and_only_for_its_model():
    from manipctl.plants.kinds import ARMS, KINDS, arm

    assert [a.name for a in ARMS] == ["printed", "lagrange", "urdf", "planar"]
    assert [k.name for k in KINDS] == ["twolink", "serial-chain", "planar"]   # numbers 0, 1, 2
    s = load("planar3", ["plant.planar.masses=[1.0, 1.0, 1.0]"])
    assert type(s.plant.arm).__name__ == "PlanarConfig" and s.plant.arm.masses == (1, 1, 1)
    assert s.to_table()["plant"]["planar"]["masses"] == [1.0, 1.0, 1.0]
    with pytest.raises(ConfigError, match=r"^plant\.planar\.masses: expected 3 values"):
        load("planar3", ["plant.planar.masses=[1.0]"])
    with pytest.raises(ConfigError, match=r"^plant\.planar: only for model = 'planar'"):
        load("paper", ["plant.planar.lengths=[1.0]"])
    with pytest.raises(ConfigError, match=r"^plant\.planar: model = 'planar' needs a "
                                          r"\[plant\.planar\] table"):
        load("paper", ["plant.model='planar'"])
    with pytest.raises(ConfigError, match=r"^plant\.model: must be one of 'printed', "
                                          r"'lagrange', 'urdf', 'planar' \(got 'scara'\)"):
        load("paper", ["plant.model='scara'"])
    with pytest.raises(ConfigError, match=r"^plant\.arm: unknown key"):
        load("paper", ["plant.arm=1"])
    with pytest.raises(Invalid, match="arm: model = 'printed' has no arm table"):
        PlantConfig(arm=UrdfConfig(robot="ur5"))
    with pytest.raises(Invalid, match="urdf: model = 'urdf' needs a"):
        PlantConfig(model="urdf", arm=arm("planar").table())


def test_saturation_needs_effort_limits_at_validation():
    with pytest.raises(ConfigError, match=r"^control\.saturate: this plant has no effort"):
        load("paper", ["control.saturate=true"])
    assert load("paper", ["control.saturate=true", "control.torque_limit=100"])
    assert load("ur5", ["control.saturate=true"]).control.saturate    # URDF effort limits


def test_unknown_top_level_keys_from_overrides():
    with pytest.raises(ConfigError, match=r"^nosuch: unknown key"):
        load("paper", ["nosuch=1"])
    with pytest.raises(ConfigError, match=r"^sim2: unknown key \(did you mean 'sim'\?\)"):
        load("paper", ["sim2.dt=1"])
