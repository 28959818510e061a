"""The command line: what `manipctl run` writes, and one-line errors for bad input."""

import json
import os
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl.cli import main


def invoke(*args):
    return CliRunner().invoke(main, list(args))


def test_run_writes_every_output(tmp_path):
    out = tmp_path / "run"
    res = invoke("run", "paper", "--out", str(out), "--csv", "--set", "sim.horizon=1.2")
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["scenario"] == "paper" and doc["plant"]["model"] == "printed"
    m = doc["controllers"]["ftnhc-ppc"]
    for key in ("status", "max_abs_error_after_Ts", "rms_error_after_Ts", "min_funnel_margin",
                "max_abs_torque", "final_adaptive_gain", "l2_gain_ratio", "settling_time",
                "first_violation_time", "sim_wall_time_s"):
        assert key in m
    assert m["status"] == "ok" and len(m["max_abs_torque"]) == 2
    data = np.load(out / "timeseries.npz")
    assert data["q_1"].size == 12001                # every step's start, then T
    assert (out / "timeseries-ftnhc-ppc.csv").read_text().startswith("t,q_1,q_2")
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert len(figures) == 12 and figures[0].startswith("fig01")   # and eta, xi
    resolved = tomllib.loads((out / "scenario.toml").read_text())
    assert resolved["sim"]["horizon"] == 1.2
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_written_scenario_replays_exactly(tmp_path):
    out = tmp_path / "run"
    invoke("run", "paper", "--out", str(out), "--no-figures", "--set", "sim.horizon=0.5",
           "--set", "plant.model=lagrange")
    first = json.loads((out / "metrics.json").read_text())["controllers"]["ftnhc-ppc"]
    replay = manipctl.simulate(manipctl.load_scenario(out / "scenario.toml"))
    assert replay.metrics["max_abs_torque"] == first["max_abs_torque"]
    assert replay.metrics["final_adaptive_gain"] == first["final_adaptive_gain"]


def test_a_run_that_leaves_the_funnel_still_writes_metrics(tmp_path):
    out = tmp_path / "run"
    res = invoke("run", "--out", str(out), "--no-figures", "--set", "ppf.T_s=0.05",
                 "--set", "sim.horizon=0.5")
    assert res.exit_code == 0
    m = json.loads((out / "metrics.json").read_text())["controllers"]["ftnhc-ppc"]
    assert m["status"] == "left_funnel" and m["first_violation_time"] > 0
    assert "left the funnel" in res.output


BAD = [
    (["--set", "ppf.rho0=0.9"], "ppf.rho0"),
    (["--set", "controllers.ftnhc-ppc.alpha=1.5"], "controllers.ftnhc-ppc.alpha"),
    (["--set", "controllers.ftnhc-ppc.gamma=0"], "controllers.ftnhc-ppc.gamma"),
    (["--set", "controllers.ftnhc-ppc.beta=-0.001"], "controllers.ftnhc-ppc.beta"),
    (["--set", "controllers.ftnhc-ppc.k2=0"], "controllers.ftnhc-ppc.k2"),
    (["--set", "controllers.ftnhc-ppc.k0=0.9"], "controllers.ftnhc-ppc.k0"),
    (["--set", "ppf.rh0=1.0"], "did you mean 'rho0'"),
    (["--set", "sim.dt=fast"], "sim.dt"),
    (["--set", "sim.horizon=-1"], "sim.horizon"),
    (["--set", "controllers.nope.k=1"], "controllers.nope"),
    (["--set", "initial.q=[1.0]"], "initial.q"),
    (["--set", "plant.model=scara"], "plant.model"),
    (["no-such-scenario.toml"], "no such file"),
    (["nosuchname"], "no such file or shipped scenario"),
    (["--set", "reference.0.amplitude=[1,2,3]"],
     "reference.0.amplitude: expected 1 value, or one per listed joint (1) (got 3)"),
    (["--set", "reference.1.phase=[0,1,2]"],
     "reference.1.phase: expected 1 value, or one per listed joint (1)"),
    (["--set", "faults.effectiveness.1.omega=[1,2,3]"],
     "faults.effectiveness.1.omega: expected 1 value, or one per joint (2)"),
    (["--set", "ppf.T_s=[1,2,3]"], "ppf.T_s: expected 1 value, or one per joint (2)"),
    (["--set", "sim.horizon=inf"], "sim.horizon: must be a finite number (got inf)"),
    (["--set", "sim.dt=inf"], "sim.dt: must be a finite number"),
    (["--set", "ppf.rho0=inf"], "ppf.rho0: must be a finite number"),
    (["--set", "ppf.T_s=[1.0,inf]"], "ppf.T_s[1]: must be a finite number"),
    (["--set", "disturbance.0.amplitude=-inf"], "disturbance.0.amplitude: must be a finite"),
    (["--set", "faults.additive.0.start=nan"], "faults.additive.0.start: must be a finite"),
    (["--set", "control.controller='nope'"], "error: control.controller: unknown controller"),
    (["--set", "control.controller='ftnhc-pcc'"], "did you mean 'ftnhc-ppc'?"),
    (["ur5", "--set", "plant.actual.m1=5"],
     "plant.actual: two-link parameters are only for model = 'printed' or 'lagrange'"),
    (["ur5", "--set", "plant.nominal.m2=1"], "plant.nominal: two-link parameters"),
    (["--set", "control.saturate=true"],
     "control.saturate: this plant has no effort limits; set control.torque_limit"),
    (["--set", "reference.0.joints=[1,1]"], "reference.0.joints: must not list a joint twice"),
    (["--set", "nosuch.key=1"], "nosuch: unknown key"),
    (["--set", "nme='x'"], "nme: unknown key (did you mean 'name'?)"),
]


@pytest.mark.parametrize("args, names", BAD, ids=[b[1] for b in BAD])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, args, names):
    out = tmp_path / "out"
    res = invoke("run", *args, "--out", str(out))
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and names in lines[0]
    assert "Traceback" not in res.output
    assert not out.exists() and not list(tmp_path.iterdir())


def test_bad_input_from_a_real_process(tmp_path):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.run([sys.executable, "-m", "manipctl", "run", "--set", "ppf.rho0=0.9",
                           "--out", str(tmp_path / "x")], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "rho0" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "x").exists()


def test_scenarios_and_controllers_lists():
    assert "paper" in invoke("scenarios").output
    out = invoke("controllers").output
    assert "ftnhc-ppc" in out and "source" in out and "gamma=0.8" in out
