"""``manipctl.policy``: the law as a stateful policy reproduces the compiled sampled loop
(in a plain Python RK4/ZOH loop and in the compiled loop driven from Python), its state is
forward Euler at the call period, and bad arguments are a ValueError naming them."""

import re
from pathlib import Path

import numpy as np
import pytest

import manipctl
from manipctl import engine
from manipctl.kernels import signals as ks
from manipctl.kernels import step as kstep
from manipctl.scenario import load
from manipctl.simulation import prepare
from manipctl.simulation.policy import LeftFunnel, Policy
from manipctl.simulation.sampled import CompiledPlant, drive

LAWS = Path(__file__).parents[1] / "examples" / "laws"


def python_zoh_loop(scenario, policy):
    """The sampled closed loop written plainly: classical RK4 of the arm on the
    scenario's grid, d(t), L(t), tau_bar(t) at the stage times (the step's midpoint as
    activity time), the policy called at each sample instant, its command held."""
    inputs = prepare(scenario)
    mod = engine.plant_loop(inputs.actual).module
    plant = inputs.actual.bundle()
    n = inputs.actual.dof
    sig = inputs.signals
    h_mat, bias = np.zeros((n, n)), np.zeros(n)
    sampled = inputs.step_flags & kstep.SAMPLE

    def signal(rows, t, t_act):
        out = np.zeros(n)
        ks.value(rows, t, t_act, out)
        return out

    def f(t, t_act, y, command):
        q, v = y[:n], y[n:]
        mod.dynamics(plant, q, v, h_mat, bias)
        u = (signal(sig["effectiveness"], t, t_act)
             * np.clip(command, -inputs.tau_limit, inputs.tau_limit)
             + signal(sig["additive"], t, t_act) + signal(sig["disturbance"], t, t_act))
        return np.concatenate([v, np.linalg.solve(h_mat, u - bias)])

    grid = inputs.grid
    y = inputs.y0[:2 * n].copy()
    q, tau, state = [], [], []
    command = np.zeros(n)
    for k in range(grid.size - 1):
        t0, h = grid[k], grid[k + 1] - grid[k]
        tm = t0 + 0.5 * h
        if sampled[k]:
            command = policy(t0, y[:n], y[n:])
        q.append(y[:n].copy())
        tau.append(command)
        state.append(policy.state)
        k1 = f(t0, tm, y, command)
        k2 = f(tm, tm, y + 0.5 * h * k1, command)
        k3 = f(tm, tm, y + 0.5 * h * k2, command)
        k4 = f(t0 + h, tm, y + h * k3, command)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(q), np.array(tau), np.array(state)


@pytest.mark.parametrize("name, overrides", [
    ("paper", ["sim.horizon=1.5"]),
    ("panda", ["sim.horizon=0.4"]),
])
def test_a_plain_python_zoh_loop_with_the_policy_reproduces_simulate(name, overrides):
    """The letter's law, disturbances and faults: the same trajectory as the compiled
    loop with control.rate_hz to 1e-9 rad. The loops differ in rounding only: the kernel
    advances the sine terms by rotations (1e-12 relative), solves by Cholesky."""
    if name == "panda":
        pytest.importorskip("pinocchio")
    s = load(name, [*overrides, "control.rate_hz=1000"])
    ref = manipctl.simulate(s, record_every=1)
    assert ref.status == "ok"
    q, tau, state = python_zoh_loop(s, manipctl.policy(s))
    assert np.abs(q - ref.q).max() < 1e-9
    assert np.abs(tau - ref.tau).max() < 1e-8 * max(1.0, np.abs(ref.tau).max())
    assert np.abs(state - ref.state).max() < 1e-9 * np.abs(ref.state).max()


def test_the_loop_comparison_fails_for_a_policy_at_the_wrong_period():
    s = load("paper", ["sim.horizon=0.5", "control.rate_hz=1000"])
    ref = manipctl.simulate(s, record_every=1)
    q, _, state = python_zoh_loop(s, manipctl.policy(s, rate_hz=2000))   # called at 1 kHz
    assert np.abs(state - ref.state).max() > 0.1 * np.abs(ref.state).max()
    assert np.abs(q - ref.q).max() > 1e-6


@pytest.mark.parametrize("overrides", [
    [],
    ["control.delay_samples=1", "control.noise_q_std=1e-5", "control.noise_dq_std=1e-4",
     "control.quantization_q=1e-5", "control.seed=4"],
    ["control.torque_limit=[150, 60]"],             # saturates joint 2 8 % of the time
], ids=["plain", "delay-noise-quantization", "saturation"])
def test_the_compiled_loop_driven_from_python_is_the_compiled_sampled_loop(overrides):
    """The kernel's samples replaced by the policy's, called from Python between chunks:
    the same run to 1e-10 rad (the kernel's sample reads the reference's sines advanced
    by rotations, 1e-12 relative; the policy's come from libm)."""
    s = load("paper", ["sim.horizon=1.5", "control.rate_hz=1000", *overrides])
    ref = manipctl.simulate(s)
    plant = CompiledPlant(s)
    drive(plant, manipctl.policy(s))
    r = plant.result("compiled")
    assert r.status == ref.status == "ok" and r.q.shape == ref.q.shape
    assert np.abs(r.q - ref.q).max() < 1e-10
    assert np.abs(r.tau - ref.tau).max() < 1e-9 * np.abs(ref.tau).max()
    np.testing.assert_allclose(r.law_signals["xi"], ref.law_signals["xi"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.state, ref.state, rtol=1e-11)


def test_leaving_the_funnel_stops_like_the_compiled_loop():
    s = load("paper", ["control.rate_hz=500", "sim.horizon=3"])   # leaves at 1.99 s
    ref = manipctl.simulate(s)
    plant = CompiledPlant(s)
    drive(plant, manipctl.policy(s))
    r = plant.result("compiled")
    assert r.status == ref.status == "left_funnel"
    assert r.steps_done == ref.steps_done
    for key in ("time", "step", "joint"):
        assert r.event[key] == ref.event[key]
    assert r.event["x1"] == pytest.approx(ref.event["x1"], rel=1e-6)   # after an unstable
    assert r.event["rho"] == ref.event["rho"]                          # growth


def test_state_is_forward_euler_at_the_call_period_and_reset_clears_it():
    s = load("paper")
    p = manipctl.policy(s, rate_hz=250)
    assert p.period == 0.004 and p.dof == 2
    q, dq = np.array([1.0, 0.5]), np.array([0.5, 1.0])
    rho0 = p.funnel(0.0)[0]
    qd0 = p.reference(0.0)[0]
    p(0.0, q, dq)
    sigma = 1.0 / (rho0 - np.abs(q - qd0))                 # eta' of the letter's law
    assert np.all(p.state == 0.0)            # the first command is computed from eta(0)
    tau = p(0.004, q, dq)                    # ... the second from eta(0) + T eta'(0)
    np.testing.assert_allclose(p.state, 0.004 * sigma, rtol=1e-15)
    np.testing.assert_allclose(p.state_blocks["eta"], p.state)
    before = p.state
    p(0.008, q, dq)
    rho, _ = p.funnel(0.004)
    np.testing.assert_allclose(p.state - before, 0.004 / (rho - np.abs(q - p.reference(
        0.004)[0])), rtol=1e-12)
    assert tau.shape == (2,) and set(p.signals) == {"xi"}
    np.testing.assert_allclose(p.funnel(0.3)[0], s.rho(0.3), rtol=1e-15)
    p.reset()
    assert np.all(p.state == 0.0)


def test_a_barrier_law_outside_its_funnel_raises_and_changes_nothing():
    """A call that raises LeftFunnel leaves the policy as the last command left it (as a
    call with a bad argument does): its state is not advanced by the held step, and a call
    back inside the funnel gives what it gives without the failed calls. (It took the held
    step before: the sampled loop takes it at the sample that stops, but that run ends
    there; a policy goes on, and its caller may retry.)"""
    p = manipctl.policy(load("paper"), rate_hz=1000)
    p(0.0, [1.0, 0.5], [0.5, 1.0])
    p(0.001, [1.0, 0.5], [0.5, 1.0])
    state = p.state
    for t in (0.002, 0.003):
        with pytest.raises(LeftFunnel) as err:
            p(t, [3.0, 0.5], [0.5, 1.0])
        assert err.value.joint == 1 and abs(err.value.x1) >= err.value.rho
        np.testing.assert_array_equal(p.state, state)
    back = p(0.002, [1.0, 0.5], [0.5, 1.0])
    clean = manipctl.policy(load("paper"), rate_hz=1000)
    clean(0.0, [1.0, 0.5], [0.5, 1.0])
    clean(0.001, [1.0, 0.5], [0.5, 1.0])
    np.testing.assert_array_equal(back, clean(0.002, [1.0, 0.5], [0.5, 1.0]))
    np.testing.assert_array_equal(p.state, clean.state)
    ctc = manipctl.policy(load("paper"), "ctc")           # no state, no barrier
    assert np.all(np.isfinite(ctc(0.0, [3.0, 0.5], [0.5, 1.0])))


@pytest.mark.parametrize("args, message", [
    ((0.0, [1.0], [0.5, 1.0]), "q: expected shape (2,)"),
    ((0.0, [1.0, 0.5], np.zeros((2, 1))), "dq: expected shape (2,)"),
    ((0.0, [1.0, np.nan], [0.5, 1.0]), "q: must be finite (entry 2 is nan)"),
    ((0.0, [1.0, 0.5], [np.inf, 1.0]), "dq: must be finite (entry 1 is inf)"),
    ((np.nan, [1.0, 0.5], [0.5, 1.0]), "t: must be finite"),
    (("soon", [1.0, 0.5], [0.5, 1.0]), "t: expected a number"),
    ((0.0, "up", [0.5, 1.0]), "q: expected 2 real numbers"),
    ((0.0, [True, False], [0.5, 1.0]), "q: expected 2 real numbers"),
    ((0.0, np.array([1 + 2j, 0.5]), [0.5, 1.0]), "q: expected 2 real numbers"),
    ((True, [1.0, 0.5], [0.5, 1.0]), "t: expected a number"),
    (("0.5", [1.0, 0.5], [0.5, 1.0]), "t: expected a number"),
])
def test_bad_arguments_are_a_value_error_naming_them(args, message):
    p = manipctl.policy(load("paper"), rate_hz=1000)
    with pytest.raises(ValueError, match=re.escape(message)):
        p(*args)
    assert np.all(p.state == 0.0)                       # nothing was advanced


def test_a_law_with_state_needs_a_rate():
    with pytest.raises(ValueError, match="rate_hz: the law 'ftnhc-ppc' has state"):
        manipctl.policy(load("paper"))
    with pytest.raises(ValueError, match="rate_hz: must be a positive number"):
        manipctl.policy(load("paper"), rate_hz=-5)
    assert manipctl.policy(load("paper"), "ctc").period == 0.0


@pytest.mark.parametrize("rate", [True, np.bool_(True), "1000", float("nan"), 0])
def test_a_rate_that_is_not_a_positive_number_is_refused(rate):
    """A truth value is not a rate (True is not 1 Hz), nor a string, NaN or zero."""
    with pytest.raises(ValueError, match="rate_hz: must be a positive number"):
        manipctl.policy(load("paper"), rate_hz=rate)


@pytest.mark.parametrize("rate", [np.float32(1000), np.int64(1000), 1000, 1000.0])
def test_a_rate_may_be_any_real_number_a_numpy_scalar_too(rate):
    assert manipctl.policy(load("paper"), rate_hz=rate).period == pytest.approx(1e-3)


@pytest.mark.usefixtures("registry_as_it_was")
def test_user_laws_compiled_and_pure_python_give_the_same_commands():
    from manipctl import controllers

    compiled = controllers.load_laws(str(LAWS / "pd_gravity.py"))[0]
    python = controllers.load_laws(str(LAWS / "pd_gravity_python.py"))[0]
    assert compiled.compiled and not python.compiled
    s = load("paper")
    a, b = Policy(s, compiled), Policy(s, python)
    rng = np.random.default_rng(0)
    for t in (0.0, 0.3, 1.7):
        q, dq = rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_allclose(a(t, q, dq), b(t, q, dq), rtol=1e-14)
