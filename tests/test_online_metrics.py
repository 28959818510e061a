"""The metrics counted at every step (``kernels.online``): their mathematics on signals
whose answers are known in closed form, their agreement with an independent numpy
implementation on a run's full record, and their independence of the record interval (a
study keeps every 20th row, its metrics are those of ``simulate``)."""

import dataclasses

import numpy as np
import pytest

import manipctl
from manipctl.kernels import online
from manipctl.studies import builders, replay, study

ONLINE = ("max_abs_error_after_Ts", "rms_error_after_Ts", "max_abs_error",
          "min_funnel_margin_per_joint", "settling_time", "overshoot", "max_abs_torque",
          "peak_torque_time", "rms_torque", "control_energy", "torque_total_variation",
          "l2_gain_ratio", "z_rms", "z_rms_after_Ts", "max_abs_error_fault_window")


def rows_of(e, de=None, tau=None, w=None, rho=None):
    """Record rows (``online.RECORD_BLOCKS``) of an error e (steps x n): q = e, q_d = 0."""
    steps, n = e.shape
    zero = np.zeros_like(e)
    blocks = {"q": e, "dq": zero if de is None else de, "q_ref": zero, "dq_ref": zero,
              "tau": zero if tau is None else tau, "w": zero if w is None else w,
              "rho": np.ones_like(e) if rho is None else rho}
    return np.hstack([blocks[name] for name in online.RECORD_BLOCKS])


def counted(t, rows, n, *, settle=0.0, band=0.01, fault=None, weights=(1.0, 1.0), h=None):
    """Every row committed at its instant of ``t`` (uniform steps), decoded."""
    h = t[1] - t[0] if h is None else h
    acc = online.blank(n)
    consts = online.constants(settle, band, fault, 1.0, weights)
    for k in range(t.size):
        online.commit(acc, consts, rows[k], n, k, t[k], h)
    return online.decode(acc, n, np.append(t, t[-1] + h))


# ---------------------------------------------------------------------- closed forms
def test_settling_time_and_overshoot():
    t = np.linspace(0, 5, 5001)
    e = np.column_stack([np.exp(-2 * t), -0.5 * np.exp(-t) * np.cos(3 * t)])
    got = counted(t, rows_of(e), 2)
    assert got["settling_time"][0] == pytest.approx(np.log(100) / 2, abs=2e-3)
    assert 0 < got["settling_time"][1] < 5
    assert got["overshoot"][0] == 0.0
    # the second error starts negative and swings positive
    assert got["overshoot"][1] == pytest.approx(np.max(e[:, 1]), rel=1e-12)
    assert got["overshoot"][1] > 0


def test_a_run_that_ends_outside_the_band_has_no_settling_time():
    t = np.linspace(0, 1, 101)
    got = counted(t, rows_of(np.column_stack([t])), 1)
    assert got["settling_time"] == [None]
    inside = counted(t, rows_of(np.zeros((t.size, 1))), 1)
    assert inside["settling_time"] == [0.0]


def test_rms_and_max_after_the_settling_time():
    t = np.linspace(0, 2, 20001)[:-1]
    x = np.column_stack([np.sin(2 * np.pi * t), np.ones_like(t)])
    got = counted(t, rows_of(x), 2, settle=1.0)
    assert got["rms_error_after_Ts"][0] == pytest.approx(1 / np.sqrt(2), rel=1e-9)
    assert got["rms_error_after_Ts"][1] == pytest.approx(1.0, rel=1e-12)
    assert got["max_abs_error_after_Ts"][0] == pytest.approx(1.0, rel=1e-6)
    assert got["max_abs_error"] == pytest.approx([1.0, 1.0], rel=1e-6)
    never = counted(t, rows_of(x), 2, settle=5.0)
    assert never["max_abs_error_after_Ts"] == [None, None]
    assert never["rms_error_after_Ts"] == [None, None] and never["z_rms_after_Ts"] is None


def test_total_variation_counts_chattering_and_the_peak_its_first_instant():
    t = np.arange(5) * 0.1
    tau = np.array([[0.0], [1.0], [-1.0], [1.0], [0.5]])
    got = counted(t, rows_of(np.zeros((5, 1)), tau=tau), 1)
    assert got["torque_total_variation"] == [5.5]
    assert got["max_abs_torque"] == [1.0] and got["peak_torque_time"] == [0.1]
    assert got["control_energy"] == pytest.approx([0.1 * 3.25])
    assert got["rms_torque"] == pytest.approx([np.sqrt(3.25 / 5)])


def test_the_l2_ratio_of_proportional_signals():
    t = np.linspace(0, 1, 1001)
    w = np.column_stack([np.sin(7 * t), np.cos(3 * t)])
    got = counted(t, rows_of(0.3 * w, de=0.3 * w, w=w), 2)
    assert got["l2_gain_ratio"] == pytest.approx(0.3 * np.sqrt(2), rel=1e-12)
    weighted = counted(t, rows_of(0.3 * w, de=0.3 * w, w=w), 2, weights=(2.0, 0.0))
    assert weighted["l2_gain_ratio"] == pytest.approx(0.6, rel=1e-12)
    assert counted(t, rows_of(w), 2)["l2_gain_ratio"] is None     # no disturbance: no ratio


def test_the_fault_window_and_the_funnel_margin():
    t = np.arange(400) * 0.01
    e = np.column_stack([np.where((t >= 1.5) & (t < 2.5), 0.2, 0.01) + 0 * t])
    e[t >= 2.5] = 0.5                                   # after the window: not counted
    got = counted(t, rows_of(e, rho=np.full_like(e, 0.6)), 1, fault=1.5)
    assert got["max_abs_error_fault_window"] == [0.2]
    assert got["min_funnel_margin_per_joint"] == pytest.approx([0.1])
    assert counted(t, rows_of(e), 1)["max_abs_error_fault_window"] == [None]


# ---------------------------------------------------------------------- an independent version
def reference(r):
    """The record-based definitions, in numpy, on a run's every-step record: what
    ``manipctl.metrics`` computed before the loop counted them."""
    t, e, de, tau, w = r.t, r.e, r.de, r.tau, r.w
    wt = np.diff(np.append(t, r.final_time))
    late = t >= r.scenario.settle_time() - 1e-12
    band = r.scenario.metrics.settling_band
    w1, w2 = r.scenario.metrics.performance_weights
    z_sq = np.sum((w1 * e) ** 2 + (w2 * de) ** 2, axis=1)
    settling = []
    for i in range(e.shape[1]):
        out = np.nonzero(np.abs(e[:, i]) > band)[0]
        settling.append(float(t[0]) if not out.size else
                        float(t[out[-1] + 1]) if out[-1] + 1 < t.size else None)
    sign = np.where(np.sign(e[0]) == 0, 1.0, np.sign(e[0]))
    return {
        "max_abs_error_after_Ts": np.max(np.abs(e[late]), axis=0),
        "rms_error_after_Ts": np.sqrt(wt[late] @ e[late] ** 2 / wt[late].sum()),
        "max_abs_error": np.max(np.abs(e), axis=0),
        "min_funnel_margin_per_joint": np.min(r.rho - np.abs(e), axis=0),
        "settling_time": settling,
        "overshoot": np.maximum(0.0, np.max(-sign * e, axis=0)),
        "max_abs_torque": np.max(np.abs(tau), axis=0),
        "peak_torque_time": t[np.argmax(np.abs(tau), axis=0)],
        "rms_torque": np.sqrt(wt @ tau ** 2 / wt.sum()),
        "control_energy": wt @ tau ** 2,
        "torque_total_variation": np.sum(np.abs(np.diff(tau, axis=0)), axis=0),
        "l2_gain_ratio": np.sqrt(wt @ z_sq / (wt @ np.sum(w * w, axis=1))),
        "z_rms": np.sqrt(wt @ z_sq / wt.sum()),
        "z_rms_after_Ts": np.sqrt(wt[late] @ z_sq[late] / wt[late].sum()),
    }


@pytest.mark.parametrize("overrides", [
    ["sim.horizon=1.2"],
    ["sim.horizon=1.2", "control.rate_hz=1000"],                       # sampled data
    ["sim.horizon=1.2", "control.controller='ctc'"],                   # leaves the funnel
], ids=["continuous", "sampled", "outside-the-funnel"])
def test_the_counted_metrics_are_the_record_based_ones_on_every_row(paper, overrides):
    r = manipctl.simulate(paper.with_overrides(overrides))
    assert r.t.size == r.steps_done                 # every step recorded
    ref, got = reference(r), r.metrics
    for key, want in ref.items():
        want = np.asarray(want, float)
        assert np.allclose(np.asarray(got[key], float), want, rtol=1e-12, atol=0,
                           equal_nan=True), key


def test_the_metrics_do_not_depend_on_the_record_interval(paper):
    s = paper.with_overrides(["sim.horizon=1.2", "control.controller='ftnhc'"])
    every, sparse = manipctl.simulate(s), manipctl.simulate(s, record_every=37)
    assert sparse.t.size < every.t.size / 30
    for key in ONLINE:
        assert sparse.metrics[key] == every.metrics[key], key
    # the law's state at the end is the loop's, not the last row kept
    assert sparse.metrics["law_state_at_end"] == every.metrics["law_state_at_end"]


# ---------------------------------------------------------------------- studies
def agree(stored: dict, fresh: dict, rel: float) -> int:
    """How many online metrics agree within ``rel`` (every one must)."""
    for key in ONLINE:
        a = np.asarray(stored[key] if stored[key] is not None else np.nan, float)
        b = np.asarray(fresh[key] if fresh[key] is not None else np.nan, float)
        assert np.array_equal(np.isnan(a), np.isnan(b)), key
        ok = ~np.isnan(b)
        assert np.all(np.abs(a[ok] - b[ok]) <= rel * np.abs(b[ok])), (key, a, b)
    return len(ONLINE)


@pytest.mark.parametrize("batch", [1, 4], ids=["per-run", "batch"])
def test_a_studys_stored_metrics_are_those_of_simulate(tmp_path, batch):
    """A Monte Carlo study keeps every 20th record row; run K's stored metrics equal
    ``manipctl.simulate`` of the scenario its replay returns, every row recorded, within
    1e-9 (per-run: the same loop, to rounding; batch: vmath's sin and cos)."""
    spec = builders.montecarlo("paper", ["sim.horizon=1.5"], runs=4, seed=3)
    spec = dataclasses.replace(spec, batch=batch if batch > 1 else 0)
    assert spec.record_every == 20
    directory, _ = study.run(spec, tmp_path / "mc", jobs=1, figures=False)
    df = manipctl.load_study(directory)
    assert len(df) == 4
    for k in (0, 3):
        outcome = replay.replay(directory, k)
        fresh = manipctl.simulate(outcome["scenario"], outcome["row"]["controller"])
        assert fresh.t.size == fresh.steps_done and outcome["result"].t.size < fresh.t.size
        assert agree(outcome["row"]["metrics"], fresh.metrics, 1e-9) == len(ONLINE)
