"""``plant.engine = "mujoco"``: MuJoCo's own stepping (integrator, timestep, damping,
armature, friction, joint limits), the policy at control.rate_hz, the signals applied as
manipctl applies them, the compiled loop's record and status, and the commands that run
it (run, compare, a study)."""

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl.cli import main
from manipctl.errors import ConfigError
from manipctl.kernels import signals as ks
from manipctl.scenario import load
from manipctl.scenario.scenario import from_table
from manipctl.simulation import prepare

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

from manipctl.plants import mujoco_plant  # noqa: E402
from manipctl.simulation import mujoco as mujoco_engine  # noqa: E402

ENGINE = ['plant.engine="mujoco"', "control.rate_hz=500"]
# 500 Hz (MuJoCo's 2 ms step) needs a wider final funnel than panda.toml's 0.005 rad: with
# it, eta grows by 1/rho_T per second and the sampled x1 loop becomes unstable at 3.3 s
WIDE = ["ppf.rho_T=0.02"]


@pytest.fixture(scope="module")
def both():
    """The Panda at 500 Hz, 3 s: the compiled loop (RK4, 0.5 ms) and MuJoCo."""
    s = load("panda", [*ENGINE, *WIDE, "sim.horizon=3"])
    compiled = manipctl.simulate(s.with_overrides(['plant.engine="manipctl"']))
    return s, compiled, manipctl.simulate(s)


def test_the_native_model_keeps_mujocos_own_settings():
    inputs = prepare(load("panda", ENGINE))
    arm = mujoco_plant.build(inputs.actual, native=True)
    check = mujoco_plant.build(inputs.actual)
    m = arm.model
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER and m.opt.timestep == 0.002
    np.testing.assert_array_equal(m.dof_damping, 0.003)          # the URDF's <dynamics>
    assert np.all(m.jnt_limited) and not m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    assert check.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.all(check.model.dof_damping == 0) and not np.any(check.model.jnt_limited)
    # the same bodies: the actual arm's draw and payload
    np.testing.assert_array_equal(m.body_mass, check.model.body_mass)
    np.testing.assert_array_equal(m.opt.gravity, [0, 0, -9.81])


def test_a_urdfs_own_mujoco_options_are_kept(tmp_path):
    from manipctl.plants import urdf

    path, locked = urdf.robot_urdf("panda")
    tree = ET.parse(path)
    ext = ET.SubElement(tree.getroot(), "mujoco")
    ET.SubElement(ext, "option", {"timestep": "0.001", "integrator": "RK4"})
    own = tmp_path / "panda_1khz.urdf"
    tree.write(own)
    table = load("panda").to_table()
    table["plant"]["urdf"].pop("robot")
    table["plant"]["urdf"]["path"] = str(own)
    table["plant"]["engine"] = "mujoco"
    table["control"]["rate_hz"] = 1000.0
    table["sim"]["horizon"] = 0.05
    s = from_table(table)
    arm = mujoco_engine.model(s)
    assert arm.model.opt.timestep == 0.001
    assert arm.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    r = manipctl.simulate(s)
    assert r.dt == pytest.approx(0.001) and r.steps == 50 and r.status == "ok"


def test_mujoco_and_the_compiled_loop_agree_on_the_panda(both):
    s, compiled, mj = both
    assert mj.loop == mj.metrics["loop"] == "mujoco" and compiled.loop == "compiled"
    assert mj.status == compiled.status == "ok"
    assert mj.dt == pytest.approx(0.002) and mj.steps == 1500
    assert set(mj.columns()) == set(compiled.columns())
    # common instants (every 2 ms): the engines differ by their integrators (semi-implicit
    # Euler at 2 ms against RK4 at 0.5 ms) and MuJoCo's joint damping
    at = np.searchsorted(compiled.t, mj.t)
    assert np.allclose(compiled.t[at], mj.t)
    gap = np.abs(mj.q - compiled.q[at]).max()
    assert 1e-6 < gap < 5e-3
    late = mj.t >= 1.0
    both_max = [np.abs(r.e[r.t >= 1.0]).max(axis=0) for r in (mj, compiled)]
    assert np.all(both_max[0] < 0.02) and np.allclose(*both_max, rtol=0.3)
    # the lumped disturbance w: what MuJoCo adds beyond the nominal model, of the same
    # size as the compiled loop's (same payload, d(t), faults)
    assert np.abs(mj.w[late]).max() == pytest.approx(np.abs(compiled.w[compiled.t >= 1]).max(),
                                                     rel=0.3)


def test_the_signals_are_applied_as_manipctl_applies_them():
    """At every MuJoCo step: qfrc_applied = L(t) o sat(tau_n) + tau_bar(t) + d(t), the
    signals at the step start with its midpoint as activity time."""
    s = load("panda", [*ENGINE, "sim.horizon=1.2", "control.torque_limit=5"])
    plant = mujoco_engine.MujocoPlant(s, stops=False)
    command = np.array([9.0, -7.0, 3.0, 2.0, -1.0, 0.5, 20.0])
    sig = plant.inputs.signals
    h = 0.002
    for j in (0, 450, 520):                           # before and after the faults' onsets
        plant.hold(command)
        plant.advance(j)
        t = j * h                                     # the sample's (only) step
        expected = np.zeros(7)
        parts = {}
        for name in ("effectiveness", "additive", "disturbance"):
            parts[name] = np.zeros(7)
            ks.value(sig[name], t, t + h / 2, parts[name])
        expected = (parts["effectiveness"] * np.clip(command, -5, 5) + parts["additive"]
                    + parts["disturbance"])
        np.testing.assert_allclose(plant.arm.data.qfrc_applied[plant.arm.dof], expected,
                                   rtol=1e-14)
        assert (parts["effectiveness"][0] < 1.0) == (t >= 0.8)
        assert np.any(parts["additive"] != 0) == (t >= 1.0)


def test_leaving_the_funnel_and_diverging_are_statuses_as_in_the_compiled_loop():
    s = load("panda", [*ENGINE, "sim.horizon=4"])          # panda.toml's rho_T = 0.005
    mj = manipctl.simulate(s)
    compiled = manipctl.simulate(s.with_overrides(['plant.engine="manipctl"']))
    assert mj.status == compiled.status == "left_funnel"
    assert mj.event["joint"] == compiled.event["joint"] == 4
    assert abs(mj.event["time"] - compiled.event["time"]) < 0.3       # 3.25 s and 3.37 s
    assert mj.stopped_at == mj.event and not mj.horizon_reached
    gains = ["controllers.ctc.kp=4e5", "controllers.ctc.kd=0.1"]     # unstable at 500 Hz
    blown = manipctl.simulate(s.with_overrides(gains), "ctc")
    assert blown.status == "diverged" and blown.event["joint"] is not None
    assert manipctl.simulate(s.with_overrides([*gains, 'plant.engine="manipctl"']),
                             "ctc").status == "diverged"


@pytest.mark.parametrize("overrides, message", [
    (['plant.engine="mujoco"'], "control.rate_hz: plant.engine = 'mujoco' runs the "
                                "controller sampled"),
    (['plant.engine="mujoco"', "control.rate_hz=1000"],
     "control.rate_hz: the MuJoCo model steps h = 0.002 s"),
])
def test_bad_mujoco_settings_are_one_line_and_nothing_is_written(tmp_path, overrides, message):
    out = tmp_path / "out"
    args = ["run", "panda", "--out", str(out), "--no-figures"]
    for o in overrides:
        args += ["--set", o]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 2 and message in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not out.exists()


def test_a_plant_mujoco_cannot_load_is_one_line(tmp_path):
    for name in ("paper", "planar3"):
        out = tmp_path / name
        res = CliRunner().invoke(main, ["run", name, "--set", 'plant.engine="mujoco"',
                                        "--set", "control.rate_hz=500", "--out", str(out)])
        assert res.exit_code == 2 and "plant.engine: MuJoCo loads URDF arms only" in res.output
        assert len(res.output.strip().splitlines()) == 1 and not out.exists()
    with pytest.raises(ConfigError, match="refined"):
        manipctl.simulate(load("panda", ENGINE), refine=2)


def test_run_records_the_engine_and_the_written_scenario_replays(tmp_path):
    out = tmp_path / "run"
    res = CliRunner().invoke(main, ["run", "panda", *sum((["--set", o] for o in (
        *ENGINE, *WIDE, "sim.horizon=0.3")), []), "--out", str(out), "--no-figures"])
    assert res.exit_code == 0, res.output
    metrics = json.loads((out / "metrics.json").read_text())
    text = json.dumps(metrics)
    assert '"loop": "mujoco"' in text
    replayed = load(out / "scenario.toml")
    assert replayed.plant.engine == "mujoco"
    assert manipctl.simulate(replayed).steps == 150


def test_compare_and_a_study_run_mujoco(tmp_path):
    sets = sum((["--set", o] for o in (*ENGINE, *WIDE, "sim.horizon=0.2")), [])
    out = tmp_path / "cmp"
    res = CliRunner().invoke(main, ["compare", "panda", "-c", "ftnhc-ppc,ctc", *sets,
                                    "--no-gamma", "--no-figures", "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "metrics.json").read_text())
    assert json.dumps(doc).count('"loop": "mujoco"') >= 2
    # MuJoCo runs sampled at the scenario's rate: no 1 kHz column, no ladder (not checked)
    assert doc["robustness"]["sampled"] == {} and doc["robustness"]["ladder"] == {}
    study = tmp_path / "study"
    # the grid's final funnels are both wide (a key in the grid is not also --set)
    sets = sum((["--set", o] for o in (*ENGINE, "sim.horizon=0.2")), [])
    res = CliRunner().invoke(main, ["study", "sweep", "panda", "--grid",
                                    "ppf.rho_T=0.02,0.05", "-c", "ftnhc-ppc", *sets,
                                    "--jobs", "1", "--no-figures", "--out", str(study)])
    assert res.exit_code == 0, res.output
    df = manipctl.load_study(study)
    assert len(df) == 2 and set(df["loop"]) == {"mujoco"} and set(df["status"]) == {"ok"}


def test_the_mujoco_panda_example_keeps_the_funnel():
    root = Path(__file__).parents[1]
    script = root / "examples" / "mujoco_panda.py"
    assert len(script.read_text().splitlines()) <= 30
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(root / "src")}, timeout=600)
    assert res.returncode == 0, res.stderr
    worst = float(res.stdout.split("after T_s: ")[1].split(" rad")[0])
    assert 0 < worst < 0.02                                  # rho_T
