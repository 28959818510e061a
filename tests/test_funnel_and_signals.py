"""The FTPPF of eq. (10), the signal components and the step grid."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import manipctl
from manipctl.kernels import step as kstep
from manipctl.scenario import components as comp
from manipctl.simulation import prepare, time_grid
from manipctl.simulation.inputs import steps_at


def test_ftppf_endpoints_and_monotonicity(paper):
    t = np.linspace(0, 2, 2001)
    rho = np.array([paper.rho(x) for x in t])
    assert rho[0] == pytest.approx([1.5, 1.5])
    assert np.all(np.diff(rho, axis=0) <= 1e-15)
    assert np.allclose(rho[t >= 1.0], 0.001)
    # continuous at T_s from the left
    assert paper.rho(1.0 - 1e-9) == pytest.approx([0.001, 0.001], abs=1e-9)


def test_exponential_ppf(paper):
    s = paper.with_overrides(["ppf.kind='exponential'", "ppf.kappa=3.0"])
    for t in (0.0, 0.5, 2.0):
        assert s.rho(t) == pytest.approx((1.5 - 0.001) * np.exp(-3 * t) + 0.001)


SIGNALS = [
    comp.Sine(amplitude=[1.0, 2.0], omega=[1.5, 3.0], phase=0.3),
    comp.Cosine(amplitude=1.5, omega=1.0),
    comp.Ramp(slope=0.5, start=0.2),
    comp.SmoothStep(value=[0.3, -0.4], start=0.1, duration=0.5),
]


@pytest.mark.parametrize("component", SIGNALS, ids=lambda c: c.type_name)
def test_component_derivatives_match_finite_differences(component):
    from manipctl.kernels import signals as ks

    rows = comp.table((component,), 2, "test")
    h = 1e-5
    for t in (0.25, 0.37, 0.55):
        vals = []
        for tt in (t - h, t, t + h):
            out, d1, d2 = np.zeros(2), np.zeros(2), np.zeros(2)
            ks.value_and_derivatives(rows, tt, t, out, d1, d2)
            vals.append((out.copy(), d1.copy(), d2.copy()))
        (m, dm, _), (_, d, dd), (p, dp, _) = vals
        assert np.allclose((p - m) / (2 * h), d, atol=1e-6)
        assert np.allclose((dp - dm) / (2 * h), dd, atol=1e-5)


def test_paper_faults_and_disturbance(paper):
    tables = paper.signal_tables(2)
    from manipctl.kernels import signals as ks

    def at(name, t):
        out = np.zeros(2)
        ks.value(tables[name], t, t, out)
        return out

    assert at("effectiveness", 0.5) == pytest.approx([1.0, 1.0])
    t = 3.0
    assert at("effectiveness", t) == pytest.approx(0.6 + 0.2 * np.sin(0.1 * np.array([1, 2]) * t))
    assert at("additive", 0.99) == pytest.approx([0, 0])
    assert at("additive", 1.0) == pytest.approx([1, 2])
    d = at("disturbance", 0.123)
    expected = np.array([2 * np.sin(0.123), np.cos(0.246)]) + 0.5 * np.sin(100 * np.pi * 0.123)
    assert d == pytest.approx(expected, abs=1e-12)


def test_trig_recurrence_stays_at_libm_accuracy_between_synchronisations(paper):
    """The loop advances the sine terms by rotations for SYNC_EVERY - 1 steps between exact
    evaluations: their values stay within 1e-13 of libm's, the 50 Hz disturbance included.
    (Early in the run: later, libm's own argument w t carries an ulp of w t, 5e-13 at
    t = 10 s for the 50 Hz term, which dominates the comparison.)"""
    from manipctl.kernels import signals as ks

    rows = paper.signal_tables(2)["disturbance"]
    h, t0 = 1e-4, 0.3
    trig = np.zeros((rows.shape[0], ks.TRIG_WIDTH))
    ks.trig_exact(rows, t0, h, h, trig)
    sine = rows[:, ks.KIND] == ks.SINE
    assert sine.sum() >= 3
    worst = 0.0
    for k in range(1, 4 * kstep.SYNC_EVERY):
        ks.trig_advance(rows, trig)
        exact = np.zeros_like(trig)
        ks.trig_exact(rows, t0 + k * h, h, h, exact)
        worst = max(worst, np.abs(trig[sine, :6] - exact[sine, :6]).max())
        out, ref = np.zeros(2), np.zeros(2)
        ks.value_at_stage(rows, trig, 1, t0 + (k + 0.5) * h, t0, out)
        ks.value(rows, t0 + (k + 0.5) * h, t0, ref)
        assert out == pytest.approx(ref, abs=1e-12)
    assert 0.0 < worst < 1e-13        # four times the longest run between synchronisations


@pytest.mark.parametrize("dt", [1e-4, 3e-4])
def test_rotated_sines_sit_on_the_grid_times(paper, dt):
    """End to end, on the simulator's own rounded grid up to t = 10 s (and, at dt = 3e-4,
    steps of different lengths on either side of the switches at 0.8 s and 1 s): the
    recorded reference of a 50 Hz sine is libm's at the grid times to 2e-12 relative
    (measured: 1.4e-12)."""
    from manipctl.scenario import from_table

    table = paper.to_table()
    omega, amplitude, phase = 100 * np.pi, 0.01, 0.3
    table["reference"] = [{"type": "sine", "joints": [1, 2], "amplitude": amplitude,
                           "omega": omega, "phase": phase}]
    table["control"]["controller"] = "ctc"
    table["sim"]["dt"] = dt
    r = manipctl.simulate(from_table(table))
    assert r.horizon_reached and r.t[-1] > 9.99
    arg = omega * r.t[:, None] + phase
    assert np.abs(r.q_ref - amplitude * np.sin(arg)).max() < 2e-12 * amplitude
    assert np.abs(r.dq_ref - amplitude * omega * np.cos(arg)).max() < 2e-12 * amplitude * omega


def test_grid_contains_breakpoints_and_nests():
    g1 = time_grid(2.0, 3e-3, [0.8, 1.0])
    g2 = time_grid(2.0, 3e-3, [0.8, 1.0], refine=2)
    assert 0.8 in g1 and 1.0 in g1 and g1[-1] == 2.0
    assert np.max(np.diff(g1)) <= 3e-3 + 1e-15
    assert np.allclose(g2[::2], g1)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 11.0), max_size=6), st.floats(5e-4, 2e-3),
       st.lists(st.integers(0, 20000), max_size=3))
def test_the_steps_at_a_set_of_times_are_those_numpy_isin_finds(times, dt, points):
    """``steps_at`` (bisection) against the definition it replaces: the grid points but
    the last that equal one of the times, grid points themselves among the times."""
    grid = time_grid(10.0, dt, sorted({round(t, 3) for t in times if 0.0 < t < 10.0}))
    times = times + [float(grid[min(p, grid.size - 1)]) for p in points] + [0.0, 10.0]
    assert np.array_equal(steps_at(grid, times), np.flatnonzero(np.isin(grid[:-1], times)))


def test_grid_flags_refresh_at_switches(paper):

    inp = prepare(paper)
    flagged = inp.grid[:-1][(inp.step_flags & kstep.REFRESH) > 0]
    assert flagged.tolist() == pytest.approx([0.8, 1.0])


def test_component_validation():
    with pytest.raises(manipctl.ConfigError, match="reference.0.joints"):
        manipctl.scenario.from_table({"reference": [
            {"type": "sine", "joints": [3], "amplitude": 1.0, "omega": 1.0}]})
    with pytest.raises(manipctl.ConfigError, match="unknown component"):
        manipctl.scenario.from_table({"reference": [{"type": "square"}]})
    with pytest.raises(manipctl.ConfigError, match="stop"):
        manipctl.scenario.from_table({"reference": [
            {"type": "step", "value": 1.0, "start": 2.0, "stop": 1.0}]})


def test_every_joints_T_s_is_a_grid_point(paper):
    """The finite-time funnel kinks at each joint's own T_s: each is a step boundary."""

    s = paper.with_overrides(["ppf.T_s=[0.7, 1.3]", "sim.horizon=2.0"])
    assert s.breakpoints() == pytest.approx([0.7, 0.8, 1.0, 1.3])
    inp = prepare(s)
    for t_s in (0.7, 1.3):
        assert np.min(np.abs(inp.grid - t_s)) == 0.0
    flagged = inp.grid[:-1][(inp.step_flags & kstep.REFRESH) > 0]
    assert flagged.tolist() == pytest.approx([0.7, 0.8, 1.0, 1.3])
    exponential = paper.with_overrides(["ppf.kind='exponential'", "ppf.T_s=[0.7, 1.3]"])
    assert exponential.breakpoints() == pytest.approx([0.8, 1.0])


def test_component_rules_and_stop_inf():
    base = {"type": "sine", "amplitude": 1.0, "omega": 1.0}
    with pytest.raises(manipctl.ConfigError, match=r"reference\.0\.joints: must not list"):
        manipctl.scenario.from_table({"reference": [{**base, "joints": [2, 1, 2]}]})
    with pytest.raises(manipctl.ConfigError,
                       match=r"reference\.0\.omega: expected 1 value, or one per listed "
                             r"joint \(1\) \(got 2\)"):
        manipctl.scenario.from_table({"reference": [{**base, "joints": [2],
                                                     "omega": [1.0, 2.0]}]})
    # stop = inf is "never", as when omitted (the one key where inf means something)
    s = manipctl.scenario.from_table({"reference": [{**base, "stop": float("inf")}]})
    assert s.reference == manipctl.scenario.from_table({"reference": [base]}).reference
    assert "stop" not in s.to_table()["reference"][0]
    assert issubclass(comp.Step, comp.Constant) and comp.TYPES["step"] is comp.Step
