"""Metric definitions on signals whose answers are known in closed form."""

import numpy as np
import pytest

from manipctl import metrics


def test_settling_time_and_overshoot():
    t = np.linspace(0, 5, 5001)
    e = np.column_stack([np.exp(-2 * t), -0.5 * np.exp(-t) * np.cos(3 * t)])
    ts = metrics.settling_time(t, e, 0.01)
    assert ts[0] == pytest.approx(np.log(100) / 2, abs=2e-3)
    assert 0 < ts[1] < 5
    over = metrics.overshoot(e)
    assert over[0] == 0.0
    # the second error starts negative and swings positive
    assert over[1] == pytest.approx(np.max(e[:, 1]), rel=1e-12) and over[1] > 0


def test_rms_and_max_after():
    t = np.linspace(0, 2, 20001)
    x = np.column_stack([np.sin(2 * np.pi * t), np.ones_like(t)])
    w = metrics.weights(t, 2.0 + t[1])
    mask = metrics.after(t, 1.0)
    assert metrics.rms(x, w, mask)[0] == pytest.approx(1 / np.sqrt(2), rel=1e-3)
    assert metrics.rms(x, w, mask)[1] == pytest.approx(1.0)
    assert metrics.max_abs(x, mask)[0] == pytest.approx(1.0, rel=1e-6)


def test_total_variation_counts_chattering():
    x = np.array([[0.0], [1.0], [-1.0], [1.0]])
    assert metrics.total_variation(x)[0] == 5.0


def test_running_l2_ratio_of_proportional_signals():
    t = np.linspace(0, 1, 1001)
    w = np.column_stack([np.sin(7 * t), np.cos(3 * t)])
    z = 0.3 * np.column_stack([w, w])          # |z| = 0.3 sqrt(2) |w|
    ratio = metrics.running_l2_ratio(metrics.weights(t, 1.001), z, w)
    assert np.allclose(ratio[1:], 0.3 * np.sqrt(2))


def test_lemma1_bound_exceeds_gamma_and_tends_to_it():
    t = np.linspace(0, 100, 10001)
    w = np.ones((t.size, 2))
    b = metrics.lemma1_bound(metrics.weights(t, 100.01), w, 0.8, v0=1.0, beta=0.0,
                             t_elapsed=t)
    assert np.all(b[1:] > 0.8) and b[-1] == pytest.approx(0.8, rel=1e-2)
