"""``manipctl.envs.TrackingEnv``: gymnasium's checker, the registration, the letter's law
through the environment (residual zero, or its torques as actions) reproducing the closed
loop, the reward, termination and truncation."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import manipctl
from manipctl.scenario import load

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from manipctl import envs  # noqa: E402

SHORT = ["sim.horizon=0.6"]


def rollout(env, actions=None):
    """Run an episode; ``actions(obs)`` gives each action (default zeros)."""
    obs, _ = env.reset()
    rewards, infos = [], []
    while True:
        action = np.zeros(env.action_space.shape) if actions is None else actions(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            return np.array(rewards), infos, terminated, truncated


@pytest.mark.parametrize("base_law", [None, "ftnhc-ppc"])
def test_gymnasiums_checker_passes(base_law):
    env = envs.TrackingEnv(load("paper", SHORT), rate_hz=1000, base_law=base_law)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # its advice on unbounded spaces
        check_env(env, skip_render_check=True)


def test_the_panda_in_mujoco_passes_the_checker():
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    s = load("panda", ['plant.engine="mujoco"', "control.rate_hz=500", "sim.horizon=0.1"])
    env = envs.TrackingEnv(s, base_law="ftnhc-ppc")
    np.testing.assert_array_equal(env.action_space.high, [87] * 4 + [12] * 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    rewards, infos, terminated, truncated = rollout(env)
    assert truncated and not terminated and len(rewards) == 50
    assert env.result().loop == "mujoco"


def test_registered_and_made_by_gymnasium():
    env = gymnasium.make(envs.ID, scenario=load("paper", SHORT), base_law="ftnhc-ppc")
    assert isinstance(env.unwrapped, envs.TrackingEnv)
    assert env.unwrapped.plant.inputs.sample_period == pytest.approx(1e-3)
    obs, info = env.reset(seed=3)
    assert obs.shape == (14,) and info["status"] == "ok"
    assert env.unwrapped.observation_names[:3] == ["q_1", "q_2", "dq_1"]


@pytest.mark.parametrize("overrides", [[], ["control.delay_samples=1",
                                            "control.noise_q_std=1e-5", "control.seed=2"]],
                         ids=["plain", "delay-noise"])
def test_the_letters_law_through_the_env_is_the_closed_loop(overrides):
    """Residual zero on the base law, and the base law's torques as the agent's actions:
    both the compiled loop with control.rate_hz (to 1e-10 rad: the kernel's samples read
    rotated sines, 1e-12 relative)."""
    s = load("paper", [*SHORT, "control.rate_hz=1000", *overrides])
    ref = manipctl.simulate(s)
    env = envs.TrackingEnv(s, base_law="ftnhc-ppc")
    rewards, infos, terminated, truncated = rollout(env)
    assert truncated and not terminated and len(rewards) == 600
    r = env.result()
    assert np.abs(r.q - ref.q).max() < 1e-10
    assert np.all(rewards <= 1.0) and np.all(rewards > 0.0)

    policy = manipctl.policy(s)                     # the agent: the same law, outside
    times = iter(np.arange(600) * 1e-3)
    torque = envs.TrackingEnv(s)
    n = 2
    rewards2, *_ = rollout(torque, lambda obs: policy(next(times), obs[:n], obs[n:2 * n]))
    if not overrides:                                # (with a delay the agent's torque
        assert np.abs(torque.result().q - ref.q).max() < 1e-10   # is delayed once more)
        np.testing.assert_allclose(rewards2, rewards, rtol=1e-9)


def test_the_reward_is_the_documented_one():
    s = load("paper", [*SHORT, "control.rate_hz=1000"])
    env = envs.TrackingEnv(s, action_limit=[200.0, 50.0], reward_weights=(1.0, 0.1))
    env.reset()
    action = np.array([30.0, -10.0])
    obs, reward, *_ = env.step(action)
    q, t = env.plant.true_state()[0], 1e-3
    qd = env.plant.reference(t)[0]
    rho = s.rho(t)
    expected = 1 - np.mean(((q - qd) / rho) ** 2) - 0.1 * np.mean((action / [200, 50]) ** 2)
    assert reward == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(obs[4:6], qd)           # the observation's reference
    np.testing.assert_allclose(obs[10:12], rho)
    # clipped to the action space
    env.step(np.array([1e6, -1e6]))
    np.testing.assert_array_equal(env.plant.carry.held[0], [200.0, -50.0])


def test_leaving_the_funnel_terminates_with_the_penalty():
    env = envs.TrackingEnv(load("paper", [*SHORT, "control.rate_hz=1000"]))
    rewards, infos, terminated, truncated = rollout(env)          # no torque: it falls
    assert terminated and not truncated and rewards[-1] == -1.0
    assert infos[-1]["status"] == "left_funnel" and 0.05 < infos[-1]["t"] < 0.6
    assert np.all(rewards[:-1] > -1.0)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(2))


def test_bad_arguments():
    s = load("paper", SHORT)
    with pytest.raises(ValueError, match="rate_hz: an environment step is one control"):
        envs.TrackingEnv(s)
    env = envs.TrackingEnv(s, rate_hz=1000)
    env.reset()
    with pytest.raises(ValueError, match=r"action: expected shape \(2,\)"):
        env.step(np.zeros(3))


def test_the_gym_rollout_example_matches_the_closed_loop():
    root = Path(__file__).parents[1]
    env = {**os.environ, "PYTHONPATH": str(root / "src")}
    res = subprocess.run([sys.executable, str(root / "examples" / "gym_rollout.py"),
                          "sim.horizon=0.3"], capture_output=True, text=True, env=env,
                         timeout=600)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.strip().splitlines()
    assert len(lines) == 2 and all("300 steps" in line and "ok" in line for line in lines)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("base_law", [None, "ftnhc-ppc"])
def test_a_non_finite_action_ends_the_episode_inside_the_observation_space(bad, base_law):
    """Clipping passes NaN through (the arm then integrated NaN and the observation was
    NaN, outside the Box): nothing is applied, the episode ends on the last observation."""
    env = envs.TrackingEnv(load("paper", SHORT), rate_hz=1000, base_law=base_law)
    env.reset()
    for _ in range(3):
        last, *_ = env.step(np.zeros(2))
    obs, reward, terminated, truncated, info = env.step(np.array([0.0, bad]))
    assert terminated and not truncated and reward == -1.0
    assert info["status"] == "invalid_action"
    assert env.observation_space.contains(obs) and np.array_equal(obs, last)
    assert np.isfinite(env.plant.true_state()[0]).all()
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(2))
    obs, _ = env.reset()
    assert env.observation_space.contains(obs)


def test_made_by_gymnasium_without_importing_manipctl_envs():
    """gymnasium 1.x loads no plugins: the module-qualified id imports the module itself,
    in a process that imported nothing of manipctl."""
    code = ("import gymnasium; env = gymnasium.make('manipctl.envs:manipctl/Tracking-v0', "
            "scenario='paper', overrides=['sim.horizon=0.01']); obs, _ = env.reset(); "
            "print(type(env.unwrapped).__name__, obs.shape)")
    root = Path(__file__).parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(root / "src")}, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["TrackingEnv", "(14,)"]
