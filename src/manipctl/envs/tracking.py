"""The tracking task as a gymnasium environment (extra ``gym``):
``manipctl.envs.TrackingEnv(scenario, ...)``, registered as ``manipctl/Tracking-v0``
(``envs.vector`` has N copies of it stepped in one compiled call).

    >>> import gymnasium, manipctl.envs
    >>> env = gymnasium.make("manipctl/Tracking-v0", scenario="panda", rate_hz=1000,
    ...                      base_law="ftnhc-ppc")
    >>> obs, info = env.reset()
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

(``gymnasium.make("manipctl.envs:manipctl/Tracking-v0", ...)`` imports this module
itself: gymnasium 1.x loads no plugins, so the short id needs this module imported.)

One environment step is one control period T = 1 / rate_hz (``rate_hz``, else the
scenario's ``control.rate_hz``) with the action held (ZOH). The plant is manipctl's own
compiled loop advanced one period at a time (``sampled.CompiledPlant``: the kernel's
sampled-data path, its state kept in the Carry and Work buffers between steps), or MuJoCo
when the scenario sets ``plant.engine = "mujoco"`` (``simulation.mujoco.MujocoPlant``); the
scenario's disturbances, faults, measurement noise, quantization, delay and saturation all
act as in ``manipctl.simulate``.

Action: the joint torque (N m) commanded for the period, or with ``base_law`` (a law's
name, e.g. "ftnhc-ppc") a residual added to that law's command, the law running as a
``Policy`` on the same measurements. The action is clipped to the action space:
``action_limit`` per joint, else the scenario's torque limit, else the arm's effort limits,
else unbounded.

Observation (float64, 7n): q, q' (as measured at the sample: noise and quantization; the
last observation, at the horizon, is the true state), q_d, q_d', q_d'' and rho, rho' at the
observation time (``observation_names``). An episode depends on the scenario only (its
noise is drawn from ``control.seed``); ``reset(seed=...)`` seeds gymnasium's np_random.

Reward, for a step that keeps the arm inside the funnel (x1 = q - q_d at the end of the
period, the true state; tau the torque applied over the period):

    r = 1 - mean_i (x1_i / rho_i)^2 - w_tau mean_i (tau_i / tau_scale_i)^2

with ``reward_weights = (1, w_tau)`` scaling the two terms (default w_tau = 0.01) and
tau_scale the action limit, or ``torque_scale`` on a joint without one (default 100 N m,
the order of the letter's two-link torques). Inside the funnel the tracking
term lies in [0, 1), so staying is worth up to 1 per step. A step that leaves the funnel
(the true error at any RK4 stage or MuJoCo step, or the measured one at a sample of a
``base_law`` that stops there) or diverges gets r = -1 and terminates the episode; the
horizon truncates it. An action with a NaN or inf is not applied: r = -1, the episode
terminates on the last observation (status "invalid_action"). ``info``: t, status ("ok",
"left_funnel", "diverged", "invalid_action"), the applied torque ``tau``. ``result()``
is the episode so far as a ``SimulationResult``.

Layer: ``manipctl.envs``, beside ``studies`` and ``verification`` (independent of both);
imports the simulation layer (``simulation`` and its ``sampled``, ``policy``, ``mujoco``),
``scenario``, ``extras``, ``kernels.step`` and ``envs.vector_step`` (the reward). Used by
``envs.vector``, gymnasium's registry and users; nothing of manipctl imports it.
"""

from __future__ import annotations

import numpy as np

from ..extras import require

gymnasium = require("gym", "gymnasium")

from ..kernels import step as kstep  # noqa: E402
from ..scenario import Scenario, load  # noqa: E402
from ..simulation import STATUS  # noqa: E402
from ..simulation.policy import LeftFunnel, Policy  # noqa: E402
from ..simulation.sampled import CompiledPlant  # noqa: E402
from . import vector_step  # noqa: E402

ID = "manipctl/Tracking-v0"
OBSERVATION = ("q", "dq", "q_ref", "dq_ref", "ddq_ref", "rho", "drho")


class TrackingEnv(gymnasium.Env):
    """Track the scenario's reference; see the module docstring."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: Scenario | str = "paper", *, overrides=(),
                 rate_hz: float | None = None, base_law: str | None = None,
                 action_limit=None, reward_weights=(1.0, 0.01), torque_scale=100.0):
        sc = scenario if isinstance(scenario, Scenario) else load(scenario)
        extra = list(overrides) + ([f"control.rate_hz={float(rate_hz)!r}"] if rate_hz else [])
        sc = sc.with_overrides(extra) if extra else sc
        if sc.control.rate_hz is None:
            raise ValueError("rate_hz: an environment step is one control period: give "
                             "rate_hz or set control.rate_hz in the scenario")
        self.scenario = sc
        law = base_law or sc.control.controller
        if sc.plant.engine == "mujoco":
            from ..simulation.mujoco import MujocoPlant

            self.plant = MujocoPlant(sc, law, stops=True)
        else:
            self.plant = CompiledPlant(sc, law, stops=True)
        self.base = Policy(sc, base_law) if base_law else None
        n = self.plant.n
        self.reward_weights = tuple(float(w) for w in reward_weights)
        limit = self._limit(action_limit, n)
        self.action_space = gymnasium.spaces.Box(-limit, limit, (n,), np.float64)
        self.observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (7 * n,), np.float64)
        self.observation_names = [f"{name}_{i + 1}" for name in OBSERVATION
                                  for i in range(n)]
        self.tau_scale = np.where(np.isfinite(limit), limit, float(torque_scale))
        inputs = self.plant.inputs
        self.exact = not (inputs.noise.any() or inputs.quantization.any())
        self._signals = self.base.controller.signals if self.base is not None else ()
        self._obs = np.empty(7 * n)
        self._j, self._ended = 0, False

    def _limit(self, action_limit, n) -> np.ndarray:
        if action_limit is not None:
            limit = np.broadcast_to(np.asarray(action_limit, float), (n,)).copy()
            if not np.all(limit > 0):
                raise ValueError(f"action_limit: must be > 0 (got {action_limit!r})")
            return limit
        limit = self.plant.inputs.tau_limit
        effort = self.plant.inputs.actual.effort_limits
        if not np.all(np.isfinite(limit)) and effort is not None:
            limit = np.asarray(effort, float)
        return np.array(limit, float)

    # ------------------------------------------------------------------ the task
    # A step is a few dozen microseconds: the plant's compiled chunk, the base law's
    # compiled sample, and here as little numpy as the task needs (each measurement taken
    # once, the reference and funnel once per step, no temporary reductions).
    def _measure(self, j: int):
        """(q, q') measured at sample j: the true state where the scenario has neither
        noise nor quantization (most), else the plant's measurement."""
        return self.plant.true_state() if self.exact else self.plant.measure(j)

    def _observe(self, t: float, q, v) -> np.ndarray:
        qd, dqd, ddqd = self.plant.reference(t)
        rho, drho = self.plant.funnel(t)
        n, obs = self.plant.n, self._obs
        for k, x in enumerate((q, v, qd, dqd, ddqd, rho, drho)):
            obs[k * n:(k + 1) * n] = x
        return obs.copy()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.plant.reset()
        if self.base is not None:
            self.base.reset()
        self._j, self._ended = 0, False
        self._measured = self._measure(0)
        self._last = self._observe(0.0, *self._measured)
        return self._last.copy(), {"t": 0.0, "status": "ok"}

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.plant.n,):
            raise ValueError(f"action: expected shape ({self.plant.n},) (got {a.shape})")
        plant, j = self.plant, self._j
        if self._ended or j >= plant.n_samples or plant.status != kstep.OK:
            raise RuntimeError("step after the episode ended: call reset()")
        if not np.isfinite(a).all():
            # NaN or inf: nothing is applied; the episode ends on the last observation
            self._ended = True
            return self._last.copy(), -1.0, True, False, {
                "t": plant.time, "status": "invalid_action",
                "tau": plant.carry.held[kstep.H_APPLIED].copy()}
        a = np.clip(a, self.action_space.low, self.action_space.high)
        if self.base is None:
            plant.hold(a)
            inside = True
        else:
            inside = self._sample(j, a)
        if inside:
            plant.advance(j)
        self._j = j + 1
        status = plant.status
        terminated = status != kstep.OK
        truncated = not terminated and self._j >= plant.n_samples
        tau = plant.carry.held[kstep.H_APPLIED].copy()
        t = plant.time
        if terminated or truncated:
            obs = self._observe(t, *plant.true_state())
        else:
            self._measured = self._measure(self._j)
            obs = self._observe(t, *self._measured)
        reward = -1.0 if terminated else self._reward(obs, tau)
        self._last = obs
        return obs.copy(), reward, terminated, truncated, {"t": t, "status": STATUS[status],
                                                           "tau": tau}

    def _sample(self, j: int, residual) -> bool:
        """The base law's sample j on the measurement already taken for the observation,
        plus the agent's residual (``simulation.sampled.sample``, measuring once)."""
        plant, base = self.plant, self.base
        q, v = self._measured
        try:
            command = base(plant.sample_time(j), q, v)
        except LeftFunnel as err:
            plant.left_funnel(j, err)
            return False
        signals = base.signals
        plant.hold(command + residual, np.array([signals[s] for s in self._signals]),
                   base.state)
        return True

    def _reward(self, obs, tau) -> float:
        """The documented reward (``vector_step.reward``), from the observation's
        reference and funnel and the true state's error."""
        n = self.plant.n
        q = self.plant.carry.y[:n]
        w_error, w_tau = self.reward_weights
        return float(vector_step.reward(q, obs[2 * n:3 * n], obs[5 * n:6 * n], tau,
                                        self.tau_scale, w_error, w_tau))

    def result(self):
        """The episode so far as a ``SimulationResult`` (its ``loop``: the plant's)."""
        return self.plant.result("mujoco" if self.scenario.plant.engine == "mujoco"
                                 else "compiled")


__all__ = ["ID", "OBSERVATION", "TrackingEnv"]
