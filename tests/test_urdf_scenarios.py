"""The shipped URDF scenarios: valid (reference inside the joint limits, funnel containing
the initial error), run by the letter's controller with the funnel kept, and their runs
record the uncertainty draw. The horizon is cut to 2 s here (T_s = 1 s); the full 10 s
runs are checked by hand and reported (see benchmarks/bench_urdf_loop.py)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from manipctl import plants
from manipctl.cli import main
from manipctl.kernels import signals as ks
from manipctl.scenario import load
from manipctl.simulation import simulate


@pytest.mark.parametrize("name", ("panda", "ur5"))
def test_reference_inside_the_joint_limits(name):
    sc = load(name)
    actual, _ = plants.build(sc.plant)
    table = sc.signal_tables(actual.dof)["reference"]
    lim = actual.position_limits
    qd, vd, ad = np.zeros(actual.dof), np.zeros(actual.dof), np.zeros(actual.dof)
    for t in np.linspace(0.0, sc.sim.horizon, 2001):
        ks.value_and_derivatives(table, t, t, qd, vd, ad)
        assert np.all(qd > lim[:, 0]) and np.all(qd < lim[:, 1])
        assert np.all(np.abs(vd) < actual.velocity_limits)
    assert np.all(np.asarray(sc.initial.q) > lim[:, 0])
    assert np.all(np.asarray(sc.initial.q) < lim[:, 1])


@pytest.mark.parametrize("name", ("panda", "ur5"))
def test_ftnhc_ppc_keeps_the_funnel(name):
    sc = load(name, ["sim.horizon=2.0"])
    r = simulate(sc, "ftnhc-ppc")
    assert r.status == "ok"
    assert r.first_violation is None
    assert np.all(np.abs(r.e) < r.rho)
    after = r.metrics["max_abs_error_after_Ts"]
    rho_t = sc.ppf.rho_T
    assert all(e is not None and e < rho_t for e in after)


def test_run_writes_the_draw(tmp_path):
    out = tmp_path / "ur5"
    result = CliRunner().invoke(main, ["run", "ur5", "--set", "sim.horizon=1.2",
                                       "--no-figures", "--out", str(out)])
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "metrics.json").read_text())
    plant = doc["plant"]
    assert plant["model"] == "urdf" and plant["robot"] == "ur5"
    draw = plant["uncertainty"]
    assert draw["seed"] == 7 and len(draw["mass_scale"]) == 6
    assert draw["payload_mass"] == 0.5
    assert doc["controllers"]["ftnhc-ppc"]["status"] == "ok"
    assert (out / "timeseries.npz").is_file() and (out / "scenario.toml").is_file()
    replay = load(out / "scenario.toml")
    assert replay.plant == load("ur5", ["sim.horizon=1.2"]).plant
