"""Metric definitions on signals whose answers are known in closed form (the metrics the
loop counts at every step: tests/test_online_metrics.py)."""

import numpy as np
import pytest

from manipctl import metrics


def test_running_l2_ratio_of_proportional_signals():
    t = np.linspace(0, 1, 1001)
    w = np.column_stack([np.sin(7 * t), np.cos(3 * t)])
    z = 0.3 * np.column_stack([w, w])          # |z| = 0.3 sqrt(2) |w|
    ratio = metrics.running_l2_ratio(metrics.weights(t, 1.001), z, w)
    assert np.allclose(ratio[1:], 0.3 * np.sqrt(2))


def test_lemma1_bound_exceeds_gamma_and_tends_to_it():
    from manipctl.controllers.ftnhc_ppc import lemma1_bound

    t = np.linspace(0, 100, 10001)
    w = np.ones((t.size, 2))
    energy = metrics.cumulative_energy(metrics.weights(t, 100.01), w)
    b = lemma1_bound(energy, 0.8, v0=1.0, beta=0.0, t_elapsed=t)
    assert np.all(b[1:] > 0.8) and b[-1] == pytest.approx(0.8, rel=1e-2)


def test_l2_terms_are_computed_once_per_run(paper):
    """result.l2, result.columns and the metrics share one cached computation of the common
    performance vector z = [w1 x1; w2 x2]; the letter's law shows its own (xi) in Figs. 9-10."""
    import manipctl

    r = manipctl.simulate(paper.with_overrides(["sim.horizon=0.3", "control.controller='ctc'"]))
    assert r.l2 is r.l2
    ser = metrics.series(r)
    assert list(ser) == list(metrics.SERIES)
    assert all(ser[k] is r.l2.series[k] for k in ser) and not ser["l2_ratio"].flags.writeable
    cols = r.columns()          # the same values, then the horizon's (of weight 0)
    assert all(cols[k][:-1].tobytes() == ser[k].tobytes() for k in ser)
    assert cols["l2_ratio"][-1] == ser["l2_ratio"][-1]
    wt = metrics.weights(r.t, r.final_time)
    z = metrics.performance_vector(r)
    assert np.array_equal(z, np.hstack([r.e, r.de]))
    assert np.array_equal(ser["l2_ratio"], metrics.running_l2_ratio(wt, z, r.w), equal_nan=True)
    assert r.metrics["l2_gain_ratio"] == float(ser["l2_ratio"][-1])
    assert "law" not in r.metrics


def test_the_letters_law_reports_its_own_performance_vector(paper_result):
    """ftnhc-ppc: z = [w1 x1; w2 xi] against gamma and the Lemma-1 bound, besides the common
    z = [x1; x2] that every law's metrics carry."""
    from manipctl.controllers.ftnhc_ppc import lemma1_bound

    r = paper_result
    own = r.metrics["law"]
    g = r.gains
    xi = r.law_signals["xi"]
    wt = metrics.weights(r.t, r.final_time)
    z = np.hstack([g.w1 * r.e, g.w2 * xi])
    ratio = metrics.running_l2_ratio(wt, z, r.w)
    assert own["l2_gain_ratio"] == pytest.approx(ratio[-1], rel=1e-12)
    v0 = 0.5 * float(np.sum(r.e[0] ** 2) + np.sum(xi[0] ** 2))
    bound = lemma1_bound(metrics.cumulative_energy(wt, r.w), g.gamma, v0, g.beta, r.t + wt)
    assert own["l2_lemma1_bound"] == pytest.approx(bound[-1], rel=1e-12)
    assert own["gamma"] == g.gamma
    assert r.metrics["l2_gain_ratio"] != pytest.approx(own["l2_gain_ratio"], rel=1e-3)
    assert set(metrics.series(r)) == {"z_norm", "l2_ratio", "l2_bound", "gamma"}


def test_worst_joint_states_what_a_missing_value_means():
    import math

    from manipctl.metrics import worst_joint

    assert worst_joint([1.0, None, 3.0], missing="skip") == 3.0
    assert worst_joint([1.0, None, 3.0], missing="none") is None
    assert worst_joint([1.0, None], missing="inf") == math.inf
    assert worst_joint(None, missing="skip") is None
    assert worst_joint([], missing="inf") == math.inf
    assert worst_joint(2, missing="none") == 2.0
