"""The time series ends with the state at the horizon T (issue 21: a 10 s run's ended at
t = 9.9999 s, one row per step start, the state at T only in ``final_state``): its last row
is at T, holds the state a longer run records at T, and reads back bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl.cli import main
from manipctl.output import load_run

BASE = ["sim.dt=1e-3", "metrics.performance_weights=[0.3,2.5]"]


@pytest.fixture(scope="module")
def runs():
    """The letter's law (a state: its adaptive gain) for 0.2 s, and for 0.25 s."""
    short = manipctl.load_scenario("paper", [*BASE, "sim.horizon=0.2"])
    long = manipctl.load_scenario("paper", [*BASE, "sim.horizon=0.25"])
    return (manipctl.simulate(short, record_every=1),
            manipctl.simulate(long, record_every=1))


def test_the_last_row_is_the_state_at_the_horizon(runs):
    short, long = runs
    cols = short.columns()
    assert short.t[-1] < 0.2 and cols["t"][-1] == 0.2          # one row more, at T
    assert cols["t"].size == short.t.size + 1
    k = int(np.argmin(np.abs(long.t - 0.2)))
    assert abs(long.t[k] - 0.2) < 1e-12
    at_t = long.columns()
    for name in ("q_1", "q_2", "dq_1", "dq_2", "q_ref_1", "dq_ref_2", "x1_1", "x2_2",
                 "rho_1", "rho_2", *(f"{b}_{j}" for b in short.law.state for j in (1, 2))):
        np.testing.assert_allclose(cols[name][-1], at_t[name][k], rtol=1e-12, atol=1e-14,
                                   err_msg=name)
        np.testing.assert_array_equal(cols[name][:-1], short.columns()[name][:-1])
    # no command is computed at T: NaN, not a value that was never applied
    assert np.isnan(cols["tau_1"][-1]) and np.isnan(cols["w_2"][-1])
    assert np.isfinite(cols["tau_1"][:-1]).all()
    # the L2 ratio at T is the run's, through T (its metric)
    assert cols["l2_ratio"][-1] == short.metrics["l2_gain_ratio"]


def test_the_horizon_row_reads_back_bit_for_bit(tmp_path):
    res = CliRunner().invoke(main, ["run", "paper", "--set", "sim.horizon=0.1", "--set",
                                    "sim.dt=1e-3", "--no-figures", "--csv", "--out",
                                    str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    run = load_run(tmp_path / "r")
    t = run.columns["t"]
    assert t[-1] == 0.1 and t[-2] < 0.1
    again = manipctl.simulate(run.scenario).columns()
    assert list(run.columns) == list(again)
    for name, value in again.items():
        assert value.tobytes() == run.columns[name].tobytes(), name
    csv = (tmp_path / "r" / "timeseries-ftnhc-ppc.csv").read_text().splitlines()
    assert len(csv) == t.size + 1 and csv[-1].startswith("0.1,")


def test_a_run_that_stopped_has_no_horizon_row():
    """ppc-br2014 with gains its design rule now rejects diverges at t = 0.768 s: its time
    series ends where it stopped (tests/test_stopped_runs.py)."""
    sc = manipctl.load_scenario("paper", ["sim.horizon=1.0", *(
        f"controllers.ppc-br2014.{k}={v}" for k, v in (("k1", 2.0), ("k2", 300.0),
                                                      ("rho2_0", 10.0), ("rho2_inf", 1.0),
                                                      ("l2", 1.0)))])
    r = manipctl.simulate(sc, "ppc-br2014")
    assert r.status == "diverged" and not r.horizon_reached
    assert r.horizon_row is None and r.columns()["t"].size == r.t.size
