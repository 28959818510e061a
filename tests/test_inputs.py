"""Bad input of every kind is one line naming the file, key or argument and the rule
(issue 12, classes 4, 9, 10 and 11): scenario and URDF files that cannot be read, study key
paths checked for every grid point before anything is written, the Python API's arguments
(TypeError/ValueError naming the argument), URDF inertials, keys given twice, and click's
own usage errors."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl import simulation
from manipctl.cli import main
from manipctl.errors import ConfigError, ModelError
from manipctl.plants import urdf
from manipctl.scenario import load, read_table
from manipctl.simulation import runs
from manipctl.studies import builders

PAPER = Path(manipctl.__file__).parent / "scenarios" / "paper.toml"
SHORT = ["sim.horizon=0.05"]


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line(res, match, status=2):
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == status, res.output
    assert len(lines) == 1 and lines[0].startswith("error: ") and match in lines[0], lines
    return lines[0]


@pytest.fixture
def shared_dir():
    """A folder every user may enter (pytest's tmp_path is its owner's alone)."""
    path = Path(tempfile.mkdtemp(prefix="manipctl-inputs-"))
    path.chmod(0o755)
    yield path
    shutil.rmtree(path)


def as_nobody(function) -> str:
    """The error ``function()`` raises for a user without rights: as root, in a child
    process switched to the user 'nobody' (root reads any file); else in this process."""
    def outcome():
        try:
            function()
        except Exception as err:  # noqa: BLE001 - the test reads what it was
            return f"{type(err).__name__}: {err}"
        return "no error"

    if os.geteuid() != 0:
        return outcome()
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:                                           # the child: never returns
        try:
            os.setgid(65534)
            os.setuid(65534)
            os.write(write, outcome().encode())
        finally:
            os._exit(0)
    os.close(write)
    os.waitpid(pid, 0)
    with os.fdopen(read) as f:
        return f.read()


# ---------------------------------------------------------------------- scenario files
def test_a_folder_given_as_scenario_says_so(tmp_path):
    (tmp_path / "dir.toml").mkdir()
    for path in (tmp_path, tmp_path / "dir.toml"):
        with pytest.raises(ConfigError, match=r"is a folder, not a TOML file$"):
            read_table(path)
    one_line(cli("run", tmp_path, "--out", tmp_path / "never"), "is a folder")
    assert not (tmp_path / "never").exists()


def test_a_scenario_that_is_not_utf8_names_the_file_and_the_byte(tmp_path):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes('name = "café"\n'.encode("latin-1"))
    with pytest.raises(ConfigError, match=r"^scenario file '.*latin1.toml': not UTF-8 text "
                                          r"\(byte 0xe9 at offset 11\); TOML files are UTF-8$"):
        read_table(bad)
    one_line(cli("run", bad), "not UTF-8 text")


def test_an_unreadable_scenario_names_the_file(shared_dir):
    """chmod 000, read as the user 'nobody' (a child process when the tests run as root)."""
    locked = shared_dir / "locked.toml"
    shutil.copy(PAPER, locked)
    locked.chmod(0)
    message = as_nobody(lambda: read_table(locked))
    assert message == f"ConfigError: scenario file '{locked}': cannot read it (Permission " \
                      "denied)"


@pytest.mark.parametrize("name", ["x" * 300, "x" * 300 + ".toml", "a\0b.toml", "no/such"])
def test_names_that_cannot_be_looked_up_are_one_line(name):
    with pytest.raises(ConfigError, match=r"^scenario (file )?'") as err:
        read_table(name)
    assert "\n" not in str(err.value)


def test_an_error_never_spans_two_lines(tmp_path):
    res = cli("run", "a\nb.toml", "--out", tmp_path / "never")
    one_line(res, r"scenario file 'a\nb.toml': no such file")


# ---------------------------------------------------------------------- URDF files
def _urdf_scenario(tmp_path, path) -> Path:
    import tomli_w

    table = load("ur5").to_table()
    table["plant"]["urdf"] = {"path": str(path)}
    scenario = tmp_path / "arm.toml"
    scenario.write_text(tomli_w.dumps(table))
    return scenario


def test_a_urdf_folder_or_unreadable_urdf_names_the_file(tmp_path, shared_dir):
    with pytest.raises(ModelError, match=r"is a folder, not a URDF file$"):
        urdf.read_urdf(tmp_path)
    one_line(cli("run", _urdf_scenario(tmp_path, tmp_path), "--out", tmp_path / "never"),
             f"URDF '{tmp_path}': is a folder")
    locked = shared_dir / "locked.urdf"
    shutil.copy(urdf.robot_urdf("ur5")[0], locked)
    locked.chmod(0)
    assert as_nobody(lambda: urdf.read_urdf(locked)) == \
        f"ModelError: URDF '{locked}': cannot read it (Permission denied)"


UR5_BASE_MASS = '<mass value="4.0"/>'


@pytest.mark.parametrize("old, new, match", [
    ('<mass value="3.7"/>', '<mass value="-3.7"/>',
     r"link 'shoulder_link': mass must be >= 0 \(got -3.7 kg\)"),
    ('<mass value="3.7"/>', '<mass value="heavy"/>',
     r"link 'shoulder_link' mass value: 'heavy' is not a number"),
    ('<mass value="3.7"/>', '<mass value="nan"/>',
     r"link 'shoulder_link' mass value: must be finite \(got nan\)"),
    ('ixx="0.010267495893" ixy="0.0" ixz="0.0" iyy="0.010267495893"',
     'ixx="-0.010267495893" ixy="0.0" ixz="0.0" iyy="0.010267495893"',
     r"link 'shoulder_link': the inertia is not positive semi-definite"),
    ('ixx="0.010267495893" ixy="0.0" ixz="0.0" iyy="0.010267495893"',
     'ixx="0.010267495893" ixy="0.0" ixz="0.0" iyy="0.0001"',
     r"link 'shoulder_link': the inertia breaks the triangle inequality"),
    ('<mass value="3.7"/>', '<mass value="0"/>',
     r"link 'shoulder_link': a link without mass has no rotational inertia"),
])
def test_urdf_inertials_are_physical_bodies(tmp_path, old, new, match):
    text = urdf.robot_urdf("ur5")[0].read_text()
    start = text.index('<link name="shoulder_link">')
    assert old in text[start:start + 1500]
    path = tmp_path / "ur5.urdf"
    path.write_text(text[:start] + text[start:].replace(old, new, 1))
    with pytest.raises(ModelError, match=rf"^URDF '{path}': {match}"):
        urdf.load(str(path))
    res = cli("run", _urdf_scenario(tmp_path, path), "--out", tmp_path / "never")
    one_line(res, "link 'shoulder_link'")
    assert not (tmp_path / "never").exists()


def test_a_joint_that_moves_nothing_is_refused(tmp_path):
    link = ('<link name="{0}"><inertial><mass value="{1}"/><inertia ixx="{2}" iyy="{2}" '
            'izz="{2}" ixy="0" ixz="0" iyz="0"/></inertial></link>')
    joint = ('<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/>'
             '<origin xyz="0 0 0.2"/><axis xyz="0 0 1"/>'
             '<limit lower="-1" upper="1" effort="5" velocity="2"/></joint>')
    text = ('<robot name="t">' + link.format("base", 1, 0.01) + link.format("a", 0, 0)
            + joint.format("j1", "base", "a") + "</robot>")
    path = tmp_path / "empty.urdf"
    path.write_text(text)
    with pytest.raises(ModelError, match=r"joint 'j1' moves no mass or inertia about its axis"):
        urdf.load(str(path))


# ---------------------------------------------------------------------- study key paths
def _with_vary(tmp_path, line: str) -> Path:
    text = PAPER.read_text()
    text = text[:text.index("[montecarlo.vary]")] + "[montecarlo.vary]\n" + line + "\n"
    path = tmp_path / "vary.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("key, match", [
    ("disturbance.9.amplitude", "disturbance.9: no such list item (the list has 3)"),
    ("sim.dt.0", "sim.dt.0: sim.dt is not a table or a list"),
    ("control.controller", "the key holds the string 'ftnhc-ppc', not a number"),
    ("controllers.ctc", "the key holds a table, not a number"),
    ("sim.record_every", "refuses its typical draw (1.5): sim.record_every: expected an "
                         "integer"),
    ("plant.actual.mass", "refuses its typical draw (1.5): plant.actual.mass: unknown key"),
])
def test_montecarlo_keys_are_checked_before_anything_is_written(tmp_path, key, match):
    scenario = _with_vary(tmp_path, f'"{key}" = {{ dist = "uniform", low = 1.0, high = 2.0 }}')
    out = tmp_path / "never"
    res = cli("study", "montecarlo", scenario, "--runs", 3, "--out", out)
    line = one_line(res, match)
    assert line.startswith(f"error: montecarlo.vary.{key}: ")
    assert not out.exists()


def test_montecarlo_keys_are_checked_at_every_grid_point(tmp_path):
    """A key of the distributions that one grid point lacks is refused before any run,
    naming the point."""
    scenario = _with_vary(tmp_path, '"disturbance.0.amplitude" = { dist = "scale", low = 0.5, '
                                    'high = 1.5 }')
    out = tmp_path / "never"
    res = cli("study", "sweep", scenario, "--runs", 2, "--grid",
              'disturbance=[{type="sine", amplitude=1.0, omega=2.0}],[]', "--out", out)
    one_line(res, "grid point disturbance=[]: montecarlo.vary.disturbance.0.amplitude: "
                  "disturbance.0: no such list item (the list has 0)")
    assert not out.exists()


def test_a_study_whose_first_draw_is_invalid_still_runs(tmp_path):
    """Validation tries the typical draw, not run 0's: an invalid draw is a stored result
    (status invalid), never a refused study."""
    scenario = _with_vary(tmp_path, '"plant.actual.m2" = { dist = "normal", mean = 0.5, '
                                    'std = 1.0 }')
    for seed in range(50):
        spec = builders.montecarlo(str(scenario), SHORT, runs=2, seed=seed)
        try:
            spec.build(0)
        except ConfigError as err:
            assert "plant.actual.m2: must be > 0" in str(err)
            break
    else:
        pytest.fail("no seed below 50 draws a negative mass first")


# ---------------------------------------------------------------------- the Python API
@pytest.fixture(scope="module")
def paper():
    return load("paper", SHORT)


@pytest.mark.parametrize("kwargs, error, match", [
    ({"record_every": -5}, ValueError, r"^simulate: record_every must be >= 1 \(got -5\)$"),
    ({"record_every": 0}, ValueError, "record_every must be >= 1"),
    ({"record_every": 2.5}, TypeError, "record_every must be an integer, not float"),
    ({"record_every": True}, TypeError, "record_every must be an integer, not bool"),
    ({"refine": 0}, ValueError, r"^simulate: refine must be >= 1 \(got 0\)$"),
    ({"refine": 1.5}, TypeError, "refine must be an integer"),
    ({"dt": -1.0}, ValueError, r"^simulate: dt must be > 0 and at most the horizon"),
    ({"dt": 0.0}, ValueError, "dt must be > 0"),
    ({"dt": float("nan")}, ValueError, "dt must be > 0"),
    ({"dt": float("inf")}, ValueError, "dt must be > 0"),
    ({"dt": 1.0}, ValueError, r"at most the horizon \(0.05 s\) \(got 1.0\)"),
    ({"dt": "1e-3"}, TypeError, "dt must be a number of seconds, not str"),
    ({"chunks": 0}, ValueError, r"^simulate: chunks must be >= 1 \(got 0\)$"),
    ({"progress": 3}, TypeError, "progress must be a function"),
])
def test_simulate_checks_its_arguments(paper, kwargs, error, match, monkeypatch):
    monkeypatch.setattr(runs, "inputs_for", lambda *a, **k: pytest.fail("prepared"))
    with pytest.raises(error, match=match):
        manipctl.simulate(paper, **kwargs)


def test_the_other_entry_points_check_theirs(paper):
    with pytest.raises(TypeError, match=r"^simulate: scenario must be a Scenario"):
        manipctl.simulate("paper")
    with pytest.raises(ValueError, match=r"^prepare: refine must be >= 1"):
        simulation.prepare(paper, refine=0)
    with pytest.raises(ValueError, match="longer than the sample period"):
        manipctl.simulate(paper.with_overrides(["control.rate_hz=1000"]), dt=2e-3)
    with pytest.raises(TypeError, match=r"^convergence_check: base must be a "
                                        r"SimulationResult"):
        manipctl.convergence_check(paper, base="run")
    with pytest.raises(TypeError, match=r"^convergence_check: scenario must be a Scenario"):
        manipctl.convergence_check({"sim": {}})


@pytest.mark.parametrize("args, match", [
    (("paper", [3]), r"^load_scenario: overrides must be 'key=value' strings \(got 3\)$"),
    (("paper", "sim.dt=1e-3"), "overrides must be a list of 'key=value' strings, not str"),
    (("paper", 3), "overrides must be a list of 'key=value' strings, not int"),
    ((3,), "name_or_path must be a shipped scenario's name or a path, not int"),
])
def test_load_scenario_checks_its_arguments(args, match):
    with pytest.raises(TypeError, match=match):
        manipctl.load_scenario(*args)
    assert manipctl.load_scenario("paper", None).name == "paper"


def test_a_convergence_check_of_a_diverged_run_says_why_it_has_no_number():
    sc = load("paper", ["sim.horizon=1.0", "controllers.ppc-br2014.k1=1000"])
    report = manipctl.convergence_check(sc, "ppc-br2014")
    assert report.status == ("diverged", "diverged")
    line = report.describe()
    assert "nan" not in line and "uncompared (run at dt: diverged, at dt/2: diverged" in line
    ok = manipctl.convergence_check(load("paper", ["sim.horizon=1.5"])).describe()
    assert "changes max|x1| after T_s by " in ok and "%" in ok


# ---------------------------------------------------------------------- keys given twice
@pytest.mark.parametrize("overrides, match", [
    (["sim.dt=1e-3", "sim.dt=2e-3"],
     "--set sim.dt=2e-3: sim.dt given twice (also by --set sim.dt=1e-3)"),
    (["sim.dt=1e-3", " sim . dt =2e-3"], "sim.dt given twice"),
    (["initial.q=[1, 0.5]", "initial.q.0=1.2"],
     "--set initial.q.0=1.2: initial.q.0 overlaps (with --set initial.q=[1, 0.5])"),
    (["initial.q.0=1.2", "initial=  {q = [1, 0.5]}"], "initial overlaps"),
])
def test_a_key_given_twice_is_an_error(overrides, match):
    with pytest.raises(ConfigError) as err:
        load("paper", overrides)
    assert match in str(err.value) and str(err.value).endswith("give each key once")
    load("paper", ["initial.q.0=1.2", "initial.q.1=0.4"])         # two items: distinct


def test_a_studys_own_keys_are_not_also_set(tmp_path):
    one_line(cli("study", "sweep", "paper", "--set", "ppf.rho0=1.2", "--grid",
                 "ppf.rho0=1,2", "--out", tmp_path / "x"),
             "--grid ppf.rho0: ppf.rho0 given twice (also by --set ppf.rho0=1.2)")
    one_line(cli("study", "sampling", "paper", "--set", "control.rate_hz=1000", "--out",
                 tmp_path / "x"), "--rates: control.rate_hz given twice")
    one_line(cli("run", "paper", "--set", "sim.dt=1e-3", "--set", "sim.dt=2e-3"),
             "given twice")


# ---------------------------------------------------------------------- click's errors
@pytest.mark.parametrize("args, match", [
    (["study", "montecarlo", "paper", "--runs", "1e8"],
     "error: invalid value for '--runs' / '-n': '1e8' is not a valid integer (see "),
    (["run", "--bogus"], "error: no such option '--bogus'"),
    (["--bogus"], "error: no such option '--bogus' (see main --help)"),
    (["nosuchcommand"], "error: no such command 'nosuchcommand'"),
    (["study", "nosuch"], "error: no such command 'nosuch' (see main study --help)"),
    (["run", "-c"], "error: option '-c' requires an argument"),
    (["study", "sampling", "--runs", "x"], "error: invalid value for '--runs'"),
    (["crosscheck", "--states", "-3"], "error: --states: must be an integer >= 0"),
    (["compare", "-c", "ctc,ctc"], "error: --controller: ctc given twice"),
])
def test_usage_errors_are_one_line_with_status_2(args, match):
    res = CliRunner().invoke(main, args)
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and lines[0].startswith(match), res.output


def test_help_still_works():
    for args in (["--help"], ["run", "-h"], ["study", "montecarlo", "--help"]):
        res = CliRunner().invoke(main, args)
        assert res.exit_code == 0 and res.output.startswith("Usage: "), res.output
    res = CliRunner().invoke(main, ["study"])              # a bare group shows its help
    assert "Commands:" in res.output and "montecarlo" in res.output


# ---------------------------------------------------------------------- smaller ones
@pytest.mark.parametrize("override, match", [
    ('reference=[{type="sine", amplitude=1.0}]', r"^reference\.0\.omega: missing \(required\)$"),
    ('disturbance=[{type="sine", omega=2.0}]', r"^disturbance\.0\.amplitude: missing"),
    ('reference=[{type=["sine"], amplitude=1.0, omega=1.0}]',
     r"^reference\.0\.type: unknown component \['sine'\]"),
])
def test_a_component_without_a_required_field_names_it(override, match):
    with pytest.raises(ConfigError, match=match):
        load("paper", [override])


def test_compare_refuses_a_model_given_twice(tmp_path):
    one_line(cli("compare", "paper", "--models", "printed,lagrange,printed", "--out",
                 tmp_path / "never"), "--models: printed given twice")
    assert not (tmp_path / "never").exists()


@pytest.mark.parametrize("override, match", [
    ("controllers.ftnhc-ppc.w1=1e300", r"k0: must satisfy k0 - 1/2 >= w1\^2/2 = inf"),
    ("controllers.ftnhc-ppc-guarded.w2=1e300", r"k0: must exceed 1/2 \+ w2\^2/2 = inf"),
])
def test_a_gain_so_large_that_its_rule_overflows_is_refused_by_the_rule(override, match):
    """The rules square the weights: a finite 1e300 gives inf, not an OverflowError."""
    with pytest.raises(ConfigError, match=match):
        load("paper", [override])
    # gamma^2 = inf: r < gamma^2 holds
    assert load("paper", ["controllers.hinf-chen1994.gamma=1e200"]).controllers


def test_compare_of_runs_that_all_stop_at_once_writes_its_report(tmp_path):
    """Every law stops at its first step (no torque, no energy): the gamma-effort claim's
    ratios are '-', not a ZeroDivisionError after the computing. (ppc-br2014 refuses such
    an initial velocity error before any run: its scheme needs |xi2(0)| < 1.)"""
    out = tmp_path / "cmp"
    res = cli("compare", "paper", "-c", "ftnhc-ppc,ftnhc,ctc,ntsm-feng2002",
              "--set", "initial.dq=[1e8, 1e8]", "--set", "sim.horizon=0.2",
              "--gammas", "0.2,0.8", "--no-figures", "--out", out)
    assert res.exit_code == 0, res.output
    report = (out / "report.md").read_text()
    assert "peak x-, energy x- from gamma=0.8 to gamma=0.2" in report


def test_the_lemma1_bound_of_an_extreme_gamma_is_inf_not_an_overflow():
    from manipctl.controllers.ftnhc_ppc import lemma1_bound

    bound = lemma1_bound(np.array([0.0, 1.0]), 1e300, 0.5, 1e-3, np.array([0.0, 1.0]))
    assert np.isinf(bound).all()
    assert lemma1_bound(np.array([4.0]), 0.8, 0.5, 0.0, np.array([1.0]))[0] == \
        pytest.approx(np.sqrt(0.64 + 1.0 / 4.0))


def test_run_check_convergence_of_a_diverged_run_says_why_it_has_no_number(tmp_path):
    res = cli("run", "paper", "-c", "ppc-br2014", "--set", "controllers.ppc-br2014.k1=1000",
              "--set", "sim.horizon=0.2", "--check-convergence", "--no-figures", "--out",
              tmp_path / "conv")
    assert res.exit_code == 0, res.output
    line = [ln for ln in res.output.splitlines() if ln.startswith("convergence:")]
    assert line and "nan" not in line[0] and "uncompared" in line[0], res.output


def test_a_joint_locked_twice_is_named():
    with pytest.raises(ConfigError, match=r"^plant.urdf.locked_joints: panda_finger_joint1 "
                                          r"given twice"):
        load("panda", ['plant.urdf.locked_joints=["panda_finger_joint1", '
                       '"panda_finger_joint2", "panda_finger_joint1"]'])


@pytest.mark.parametrize("item, match", [
    ("sim.dt.0=1", "--set sim.dt.0=1: sim.dt.0: sim.dt is not a table or a list"),
    ("disturbance.9.amplitude=1", "disturbance.9: no such list item (the list has 3)"),
    ("disturbance.x.amplitude=1", "disturbance.x: no such list item (the list has 3)"),
    ("initial.q.5=1", "initial.q.5: no such list item (the list has 2)"),
    ("sim..dt=1", "--set sim..dt=1: sim..dt: empty key"),
    ("=3", "--set =3: no key (expected section.key)"),
    ("sim.dt", "--set 'sim.dt': expected section.key=value"),
])
def test_set_key_paths_that_do_not_exist_are_one_line(tmp_path, item, match):
    res = cli("run", "paper", "--set", item, "--out", tmp_path / "never")
    one_line(res, match)
    assert not (tmp_path / "never").exists()
