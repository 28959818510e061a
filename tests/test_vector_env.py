"""``manipctl.envs.TrackingVectorEnv``: N copies in one compiled call are N single
environments stepped alone (``SyncVectorEnv`` over ``TrackingEnv``, compared to the bit:
observations, rewards, terminations, truncations and infos, through non-finite actions,
funnel exits, truncation and gymnasium's NEXT_STEP autoreset), with a delay, noise and
quantization; masked and seeded resets; threads; the registration; the refusals."""

import inspect
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from manipctl.scenario import load

gymnasium = pytest.importorskip("gymnasium")

from manipctl import envs  # noqa: E402

#: a short horizon: episodes both truncate (kept inside) and terminate (pushed out)
SHORT = ["sim.horizon=0.25"]
NOISY = ["control.rate_hz=1000", "control.delay_samples=1", "control.noise_q_std=1e-5",
         "control.seed=2", "control.quantization_q=1e-6"]


def pair(n, overrides, threads=1, **kwargs):
    scenario = load("paper", SHORT + overrides)
    vector = envs.TrackingVectorEnv(n, scenario, rate_hz=1000, threads=threads, **kwargs)
    sync = gymnasium.vector.SyncVectorEnv(
        [lambda: envs.TrackingEnv(scenario, rate_hz=1000, **kwargs) for _ in range(n)])
    return vector, sync


def actions(k, n, rng):
    """Torques that keep copies 0 and 3 inside (small: their episodes truncate) and push
    copy 2 out (large), with a NaN and an inf now and then in copy 1."""
    scale, push = np.array([[0.1, 0.0], [5.0, 0.0], [50.0, 1000.0], [0.0, 0.0]])[
        np.arange(n) % 4].T
    a = rng.normal(0.0, 1.0, (n, 2)) * scale[:, None] + push[:, None]
    if k % 37 == 5:
        a[1, 0] = np.nan
    if k % 53 == 7:
        a[1, 1] = np.inf
    return a


def assert_same(got, want):
    for x, y in zip(got[:-1], want[:-1], strict=True):
        np.testing.assert_array_equal(x, y)
    assert sorted(got[-1]) == sorted(want[-1])
    for key, value in want[-1].items():
        np.testing.assert_array_equal(got[-1][key], value, err_msg=key)


@pytest.mark.parametrize("base_law", [None, "ftnhc-ppc"])
@pytest.mark.parametrize("overrides", [[], NOISY], ids=["exact", "delay-noise-quantized"])
def test_the_copies_are_single_environments_stepped_alone(overrides, base_law):
    vector, sync = pair(6, overrides, base_law=base_law)
    assert vector.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    assert vector.observation_space == sync.observation_space
    assert vector.action_space == sync.action_space
    assert_same(vector.reset(seed=4), sync.reset(seed=4))
    rng = np.random.default_rng(1)
    seen = set()
    for k in range(600):
        a = actions(k, 6, rng)
        got, want = vector.step(a), sync.step(a)
        assert_same(got, want)
        seen.update(want[-1]["status"][want[2]])
        if want[3].any():
            seen.add("truncated")
    # every way an episode ends happened, each followed by an autoreset
    assert seen == {"invalid_action", "left_funnel", "truncated"}


@pytest.mark.parametrize("base_law", [None, "ftnhc-ppc"])
def test_a_masked_reset_threads_and_clipped_actions(base_law):
    limits = dict(action_limit=[40.0, 20.0], reward_weights=(0.5, 0.1), torque_scale=7.0,
                  base_law=base_law)
    vector, sync = pair(5, NOISY, **limits)
    threaded, _ = pair(5, NOISY, threads=2, **limits)
    for env in (vector, sync, threaded):
        env.reset(seed=0)
    rng = np.random.default_rng(2)
    for k in range(30):
        a = actions(k, 5, rng)
        got, want, other = vector.step(a), sync.step(a), threaded.step(a)
        assert_same(got, want)
        assert_same(other, want)
    mask = np.array([True, False, True, False, False])
    assert_same(vector.reset(options={"reset_mask": mask}),
                sync.reset(options={"reset_mask": mask}))
    for k in range(30):
        a = actions(k, 5, rng)
        assert_same(vector.step(a), sync.step(a))


def test_a_seeded_reset_replays():
    one, _ = pair(3, NOISY)
    two, _ = pair(3, NOISY)
    runs = []
    for env in (one, two, one):
        obs, _ = env.reset(seed=11)
        env.action_space.seed(11)
        steps = [obs] + [env.step(env.action_space.sample() * 0 + env.np_random.normal(
            0, 20, (3, 2)))[0] for _ in range(50)]
        runs.append(np.array(steps))
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])


def test_made_by_make_vec():
    vector = gymnasium.make_vec(envs.ID, num_envs=3, scenario=load("paper", SHORT))
    assert isinstance(vector.unwrapped, envs.TrackingVectorEnv)
    obs, _ = vector.reset(seed=0)
    assert obs.shape == (3, 14)
    sync = gymnasium.make_vec(envs.ID, num_envs=3, vectorization_mode="sync",
                              scenario=load("paper", SHORT))
    assert isinstance(sync, gymnasium.vector.SyncVectorEnv)


def test_made_by_make_vec_without_importing_manipctl_envs():
    """gymnasium 1.x loads no plugins: the module-qualified id imports the package."""
    code = ("import gymnasium; env = gymnasium.make_vec('manipctl.envs:manipctl/Tracking-v0', "
            "num_envs=4, scenario='paper', overrides=['sim.horizon=0.01']); "
            "obs, _ = env.reset(); print(type(env).__name__, obs.shape)")
    root = Path(__file__).parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(root / "src")}, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["TrackingVectorEnv", "(4,", "14)"]


def test_the_refusals():
    scenario = load("paper", SHORT)
    for bad in (0, 2.5):
        with pytest.raises(ValueError, match="num_envs: a positive integer"):
            envs.TrackingVectorEnv(bad, scenario, rate_hz=1000)
    with pytest.raises(ValueError, match="threads: a positive integer"):
        envs.TrackingVectorEnv(2, scenario, rate_hz=1000, threads=0)
    vector = envs.TrackingVectorEnv(2, scenario, rate_hz=1000)
    with pytest.raises(RuntimeError, match="step before reset"):
        vector.step(np.zeros((2, 2)))
    vector.reset()
    with pytest.raises(ValueError, match=r"actions: expected shape \(2, 2\)"):
        vector.step(np.zeros(2))
    with pytest.raises(ValueError, match="reset_mask: a boolean array"):
        vector.reset(options={"reset_mask": np.array([1, 0])})


def test_a_mujoco_plant_is_refused():
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    s = load("panda", ['plant.engine="mujoco"', "control.rate_hz=500", "sim.horizon=0.1"])
    with pytest.raises(ValueError, match="plant.engine = 'mujoco'"):
        envs.TrackingVectorEnv(2, s)


def test_a_python_base_law_is_refused():
    from manipctl.controllers import plugins

    path = Path(__file__).parent.parent / "examples" / "laws" / "pd_gravity_python.py"
    (controller,) = plugins.laws_in(plugins.module_from_file(path)).values()
    scenario = load("paper", SHORT)
    envs.TrackingEnv(scenario, rate_hz=1000, base_law=controller)     # the single one runs
    with pytest.raises(ValueError, match=f"base_law: '{controller.name}' is a Python law"):
        envs.TrackingVectorEnv(2, scenario, rate_hz=1000, base_law=controller)


def test_a_base_law_that_stops_at_a_sample():
    """Measurement noise of 0.4 rad: the base law finds the measured error outside its
    funnel at a sample (where the true one is inside) and the copy stops there, as the
    single environment's policy raising LeftFunnel stops it."""
    noisy = ["control.rate_hz=1000", "control.noise_q_std=0.4", "control.seed=3"]
    vector, sync = pair(4, noisy, base_law="ftnhc-ppc")
    assert_same(vector.reset(seed=0), sync.reset(seed=0))
    at_samples = 0
    for _ in range(200):
        got, want = vector.step(np.zeros((4, 2))), sync.step(np.zeros((4, 2)))
        assert_same(got, want)
        left = want[-1]["status"] == "left_funnel"
        t = want[-1]["t"][left] * 1000.0
        at_samples += int(np.sum(np.abs(t - np.round(t)) < 1e-9))
    assert at_samples >= 3


def test_the_base_laws_arguments_are_the_policys():
    """The vector env calls the engine's compiled sample with the arguments of
    ``POLICY_ARGS`` (a new one, such as the regressor buffer, must reach it too)."""
    from manipctl.engine.generate import POLICY_ARGS
    from manipctl.envs import vector_step

    assert vector_step.Base._fields[1:] == POLICY_ARGS[3:]
    assert set(vector_step.BASE_PER_COPY) <= set(POLICY_ARGS)
    from manipctl.kernels.loop import Work

    # the copy's own Work, field by field, in the compiled step (a new field must reach it)
    source = inspect.getsource(vector_step.step)
    assert all(f"wk.{name}" in source for name in Work._fields), Work._fields
