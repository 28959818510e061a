"""MuJoCo as the plant stops a run whose command MuJoCo cannot use at the step it happens,
first step included, as the compiled loop does: a non-finite command is never handed to
MuJoCo (which resets the arm and steps on), and MuJoCo's own reset on a bad acceleration is
caught by its warning count (its clock can still match after the reset)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import manipctl
from manipctl.lawkit import Controller, Gains
from manipctl.scenario import load

pytest.importorskip("mujoco")


@dataclass(frozen=True)
class _NoGains(Gains):
    pass


def _minus_inf(g, inp, s, out, work):
    out.tau[:] = -np.inf


def _huge_kick(g, inp, s, out, work):               # finite, but MuJoCo's qacc is bad
    out.tau[:] = 1e30 if inp.t < 1e-9 else 0.0


def _nan_after(g, inp, s, out, work):
    out.tau[:] = np.nan if inp.t >= 0.012 - 1e-12 else 0.0


@pytest.mark.parametrize("law, time, step", [(_minus_inf, 0.0, 0), (_huge_kick, 0.0, 0),
                                             (_nan_after, 0.012, 6)])
def test_a_command_mujoco_cannot_use_stops_the_run_at_its_step(law, time, step):
    s = load("panda", ['plant.engine="mujoco"', "control.rate_hz=250", "sim.horizon=0.05"])
    c = Controller(name=law.__name__.strip("_").replace("_", "-"), law=law,
                   gains=_NoGains, title="x")
    r = manipctl.simulate(s, c)
    assert r.status == "diverged" and r.loop == "mujoco"
    assert r.event["step"] == step and r.event["time"] == pytest.approx(time, abs=1e-12)
    assert r.t.size == step and np.all(np.isfinite(r.q))
    if step:                    # the arm was not reset to MuJoCo's q = 0 on the way
        assert np.allclose(r.q[0], s.initial.q)
        compiled = manipctl.simulate(s.with_overrides(['plant.engine="manipctl"']), c)
        assert compiled.status == "diverged"
        assert compiled.event["time"] == pytest.approx(time, abs=1e-12)


def test_a_nan_action_at_the_first_step_of_a_mujoco_episode_terminates_it():
    """The gym environment on MuJoCo: terminated at t = 0 with reward -1 and the arm where it
    was (not reset by MuJoCo near q = 0); the environment refuses the action itself
    (status invalid_action, docs/failure.md) before MuJoCo could see it."""
    pytest.importorskip("gymnasium")
    from manipctl.envs import TrackingEnv

    s = load("panda", ['plant.engine="mujoco"', "control.rate_hz=500", "sim.horizon=0.1"])
    env = TrackingEnv(s)
    obs, _ = env.reset()
    obs, reward, terminated, truncated, info = env.step(np.full(7, np.nan))
    assert (reward, terminated, truncated, info["status"]) == (-1.0, True, False,
                                                               "invalid_action")
    assert info["t"] == 0.0 and np.allclose(obs[:7], s.initial.q)
