"""The optional parts of manipctl: a command that needs a missing extra says in one line
which ``pip install`` brings it, and exits with status 2."""

import sys
import types
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from manipctl import extras
from manipctl.cli import Group, main


def one_error_line(result) -> str:
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    return lines[0]


def test_require_returns_the_imported_module(monkeypatch):
    fake = types.ModuleType("manipctl_fake_extra")
    monkeypatch.setitem(sys.modules, "manipctl_fake_extra", fake)
    assert extras.require("arms", "manipctl_fake_extra") is fake


def test_a_missing_module_names_the_extra_that_brings_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "pinocchio", None)      # `import pinocchio` now fails
    with pytest.raises(extras.MissingExtra) as info:
        extras.require("arms", "pinocchio")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("pinocchio is not installed")
    assert message.endswith(extras.install_hint("arms"))
    assert (info.value.extra, info.value.missing) == ("arms", "pinocchio")


def test_a_missing_submodule_names_its_package(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.setitem(sys.modules, "distributed.client", None)   # imported by a test before
    with pytest.raises(extras.MissingExtra, match=r"^distributed is not installed.*"
                                                  r"\[cluster\]'$"):
        extras.require("cluster", "distributed.client")


def test_an_installed_module_that_fails_to_import_says_why(tmp_path, monkeypatch):
    pkg = tmp_path / "manipctl_broken_extra"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("import manipctl_no_such_dependency\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(extras.MissingExtra) as info:
        extras.require("mujoco", "manipctl_broken_extra")
    assert str(info.value) == (
        "manipctl_broken_extra does not import (No module named "
        "'manipctl_no_such_dependency'); the MuJoCo cross-check needs it: "
        + extras.install_hint("mujoco"))


def test_every_extra_has_a_hint_and_an_unknown_one_is_a_bug():
    root = Path(extras.__file__).resolve().parents[2]        # this clone: the tests run in it
    for extra in ("arms", "mujoco", "cluster", "gym", "report", "docs"):
        assert extras.install_hint(extra) == f"pip install -e '{root}[{extra}]'"
        # the command works from any folder: pip resolves the extra of the clone
        assert (root / "pyproject.toml").is_file()
    with pytest.raises(ValueError, match="unknown extra 'armz'"):
        extras.require("armz", "json")


def test_the_cli_prints_one_line_and_exits_2(monkeypatch):
    """Through manipctl's own command group, as every command reports it."""
    monkeypatch.setitem(sys.modules, "pinocchio", None)

    @click.group(cls=Group)
    def cli():
        pass

    @cli.command()
    def draw():
        extras.require("arms", "pinocchio")
        click.echo("drawn")                               # never reached

    line = one_error_line(CliRunner().invoke(cli, ["draw"]))
    assert line == ("error: pinocchio is not installed; URDF arms (Panda, UR) need it: "
                    + extras.install_hint("arms"))


def test_the_arm_picture_needs_the_arms_extra(monkeypatch):
    from manipctl import figures_arm, plants
    from manipctl.scenario import load

    _, nominal = plants.build(load("ur5").plant)
    monkeypatch.setitem(sys.modules, "pinocchio", None)
    with pytest.raises(extras.MissingExtra, match=r"\[arms\]'$"):
        figures_arm.StickArm(nominal)


# The import sites below are in files of the core being rewritten; each test passes once its
# site calls extras.require (then drop its marker: strict, so a pass is noticed).
def _hide(monkeypatch, module):
    monkeypatch.setitem(sys.modules, module, None)


def test_run_on_an_arm_without_the_arms_extra(tmp_path, monkeypatch):
    from manipctl.plants import urdf

    urdf.load.cache_clear()             # a model loaded by an earlier test needs no import
    urdf.models.cache_clear()
    _hide(monkeypatch, "pinocchio")
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["run", "panda", "--no-figures", "--out", str(out)])
    assert extras.install_hint("arms") in one_error_line(res)
    assert not out.exists()


def test_crosscheck_without_the_mujoco_extra(monkeypatch):
    _hide(monkeypatch, "mujoco")
    res = CliRunner().invoke(main, ["crosscheck", "ur5", "--horizon", "0.01"])
    assert extras.install_hint("mujoco") in one_error_line(res)


def test_a_scheduler_without_the_cluster_extra(tmp_path, monkeypatch):
    _hide(monkeypatch, "distributed")
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["study", "montecarlo", "paper", "--runs", "2",
                                    "--scheduler", "tcp://127.0.0.1:9", "--out", str(out)])
    assert extras.install_hint("cluster") in one_error_line(res)
    assert not out.exists()


def test_the_hint_of_an_installed_wheel_names_the_package(monkeypatch):
    """Outside a clone (a wheel: no pyproject.toml above the package) the hint is the
    package's own name with the extra."""
    monkeypatch.setattr(extras, "source_tree", lambda: None)
    assert extras.install_hint("gym") == "pip install 'manipctl[gym]'"
