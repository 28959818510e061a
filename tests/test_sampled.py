"""Sampled-data control (kernels/loop.py, [control]): ZOH, forward-Euler eta, seeded noise,
one-sample delay, saturation; and the guarded variant of the letter's law."""

import copy
import json

import numpy as np
import pytest
from click.testing import CliRunner

from manipctl import plants
from manipctl.cli import main
from manipctl.plants import dynamics
from manipctl.scenario import load
from manipctl.scenario.scenario import from_table, read_table
from manipctl.simulation import simulate

SHORT = ["sim.horizon=0.3", "sim.dt=1e-3"]


def sampled(rate, *extra, controller="ftnhc"):
    sc = load("paper", [*SHORT, f"control.rate_hz={rate}", *extra])
    return sc, simulate(sc, controller, record_every=1)


def sample_rows(result, rate):
    phase = result.t * rate
    return np.nonzero(np.abs(phase - np.round(phase)) < 1e-6)[0]


def test_zoh_holds_the_torque_between_samples():
    _, r = sampled(100)
    rows = sample_rows(r, 100)
    assert rows.size == 30 and rows[1] - rows[0] == 10
    for a, b in zip(rows[:-1], rows[1:], strict=True):
        assert np.all(r.tau[a:b] == r.tau[a])          # held exactly
    assert np.all(np.any(np.diff(r.tau[rows], axis=0) != 0, axis=1))   # and updated


def test_eta_is_advanced_by_forward_euler_at_the_sample_rate():
    rate = 1000.0
    sc = load("paper", ["sim.horizon=0.3", f"control.rate_hz={rate}"])
    r = simulate(sc, "ftnhc-ppc", record_every=1)
    assert r.status == "ok"
    rows = sample_rows(r, rate)
    eta = r.state
    # constant between samples
    for a, b in zip(rows[:-1], rows[1:], strict=True):
        assert np.all(eta[a:b] == eta[a])
    # forward Euler: eta_k = eta_{k-1} + T_s sigma(t_{k-1}), sigma from the measured (here
    # exact) state at the previous sample; the first sample's command uses eta(0) = 0
    sigma = 1.0 / (r.rho[rows] - np.abs(r.e[rows]))
    np.testing.assert_allclose(np.diff(eta[rows], axis=0), sigma[:-1] / rate, rtol=1e-12)
    assert np.all(eta[rows[0]] == 0.0)


def test_measurement_noise_is_seeded_and_reproducible():
    noise = ["control.noise_q_std=1e-4", "control.noise_dq_std=1e-3"]
    _, a = sampled(200, *noise, "control.seed=7")
    _, b = sampled(200, *noise, "control.seed=7")
    _, c = sampled(200, *noise, "control.seed=8")
    _, clean = sampled(200)
    assert np.array_equal(a.tau, b.tau) and np.array_equal(a.q, b.q)
    assert not np.array_equal(a.tau, c.tau)
    assert not np.array_equal(a.tau, clean.tau)
    # the noise acts on the measurement only: the first sample's command moves by O(noise)
    assert 0 < np.max(np.abs(a.tau[0] - clean.tau[0])) < 5.0


def test_quantization_rounds_the_measurement():
    _, fine = sampled(200, "control.quantization_q=1e-12")
    _, clean = sampled(200)
    _, coarse = sampled(200, "control.quantization_q=1e-2")
    np.testing.assert_allclose(fine.tau, clean.tau, rtol=0, atol=1e-6)
    assert np.max(np.abs(coarse.tau - clean.tau)) > 1e-3


def test_one_sample_delay_shifts_the_command():
    _, now = sampled(100)
    _, late = sampled(100, "control.delay_samples=1")
    rows = sample_rows(now, 100)
    assert np.all(late.tau[: rows[1]] == 0.0)                 # nothing computed yet
    # the command applied on period 1 is the one computed at t = 0 (same state there)
    np.testing.assert_array_equal(late.tau[rows[1]], now.tau[rows[0]])


def test_saturation_clips_the_applied_torque():
    table, _ = read_table("paper")
    table = copy.deepcopy(table)
    table["plant"]["nominal"] = dict(table["plant"]["actual"])   # nominal = actual
    table.pop("disturbance")
    table.pop("faults")
    table.pop("montecarlo", None)
    table["sim"].update(horizon=0.3, dt=1e-3)
    table["control"].update(rate_hz=200.0, torque_limit=10.0)
    sc = from_table(table)
    r = simulate(sc, "ftnhc", record_every=1)
    assert np.max(np.abs(r.tau)) > 10.0                         # the command exceeds it
    actual, _ = plants.build(sc.plant)
    # w = q'' - H0^-1 (tau_n - b0) = H^-1 (sat(tau_n) - tau_n) when nominal = actual, d = 0
    for k in range(0, r.t.size, 7):
        h = dynamics.mass_matrix(actual, r.q[k])
        expected = np.linalg.solve(h, np.clip(r.tau[k], -10.0, 10.0) - r.tau[k])
        np.testing.assert_allclose(r.w[k], expected, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(r.w)) > 0.1                            # the clip did act


def test_run_at_a_rate_reports_first_violation_time(tmp_path):
    """eta grows ~1/rho_T per second after T_s; at 500 Hz the sampled loop loses stability
    around eta ~ 2/T_s and leaves the funnel before t = 2.5 s; continuous control keeps it."""
    out = tmp_path / "run"
    res = CliRunner().invoke(main, ["run", "paper", "--set", "control.rate_hz=500", "--set",
                                    "sim.horizon=2.5", "--no-figures", "--out", str(out)])
    assert res.exit_code == 0, res.output
    m = json.loads((out / "metrics.json").read_text())["controllers"]["ftnhc-ppc"]
    assert m["status"] == "left_funnel"
    assert 1.0 < m["first_violation_time"] < 2.5
    assert m["final_adaptive_gain"][0] > 1000.0
    cont = simulate(load("paper", ["sim.horizon=2.5"]), record_every=10)
    assert cont.status == "ok" and cont.metrics["first_violation_time"] is None


def test_guarded_law_equals_the_letter_while_unsaturated():
    sc = load("paper", ["sim.horizon=0.5", "controllers.ftnhc-ppc-guarded.eta_max=1e15"])
    a = simulate(sc, "ftnhc-ppc", record_every=10)
    b = simulate(sc, "ftnhc-ppc-guarded", record_every=10)
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.state, a.state, rtol=1e-9)


@pytest.mark.parametrize("rate", [500, 1000])
def test_guarded_law_bounds_eta_and_keeps_the_funnel_at_realistic_rates(rate):
    sc = load("paper", ["sim.horizon=4", f"control.rate_hz={rate}"])
    letter = simulate(sc, "ftnhc-ppc", record_every=10)
    guarded = simulate(sc, "ftnhc-ppc-guarded", record_every=10)
    assert letter.status == "left_funnel" and letter.event["time"] < 4
    assert guarded.status == "ok" and guarded.first_violation is None
    eta_max = sc.gains("ftnhc-ppc-guarded").eta_max
    assert np.max(guarded.state) <= eta_max * (1 + 1e-9)
    assert np.max(guarded.state) > 0.99 * eta_max


def test_guarded_gains_are_validated():
    from manipctl.errors import ConfigError

    with pytest.raises(ConfigError, match="eta_max"):
        load("paper", ["controllers.ftnhc-ppc-guarded.eta_max=0"])


def test_a_measured_error_outside_the_funnel_is_a_first_violation():
    """Noise larger than rho_T: the law sees the funnel left before the arm leaves it."""
    s = load("paper", ["control.rate_hz=1000", "control.noise_q_std=0.01", "sim.horizon=2"])
    r = simulate(s)
    assert r.status == "left_funnel"
    m = r.metrics
    assert m["first_violation_time"] == r.event["time"]
    assert abs(r.event["x1"]) >= r.event["rho"]
