"""N copies of the tracking task stepped in one compiled call: a gymnasium ``VectorEnv``
(``manipctl.envs.TrackingVectorEnv``; ``gymnasium.make_vec("manipctl/Tracking-v0",
num_envs=N)`` makes it, the registration's ``vector_entry_point``).

Each copy is a ``TrackingEnv`` with the same arguments (joint torques, or with
``base_law`` residuals on that law's command):
its observations, rewards, terminations, truncations and infos are those of N single
environments stepped alone (``gymnasium.vector.SyncVectorEnv`` over them;
tests/test_vector_env.py checks it to the bit). One ``step`` is one call of the compiled
``envs.vector_step.step``, which samples each copy's base law (the engine's compiled
``policy_step``, as ``Policy`` does), advances every copy one control period by the loop
of the arm's kind (the single environment's compiled plant), and computes the observations
and rewards; nothing per copy runs in Python.

Autoreset: gymnasium's ``NEXT_STEP`` mode (``metadata["autoreset_mode"]``, as
``SyncVectorEnv`` by default): a copy whose episode ended (terminated or truncated) is
reset by the next ``step``, which ignores its action and returns its first observation
with reward 0, ``terminated`` and ``truncated`` False, and no ``tau`` in the info (the
``_tau`` mask False). ``reset(seed=..., options={"reset_mask": mask})`` resets all the copies
or those of the mask. An episode depends on the scenario only, as a single environment's;
``reset(seed=...)`` seeds the vector environment's ``np_random``.

Not vectorized (one line, ``ValueError``; use ``gymnasium.make_vec(...,
vectorization_mode="sync")``): a plain Python ``base_law`` (it runs in the interpreter) and
a MuJoCo plant. A compiled law that raises stops the whole step with its error.

``threads`` > 1 steps the copies in that many slices at once (the compiled step releases
the GIL).

Layer: ``manipctl.envs`` (imports ``engine``, ``kernels``, ``plants.kinds``,
``simulation.loop``, ``extras`` and ``envs.tracking``, ``envs.vector_step``). Used by
gymnasium's registry and users.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .. import engine
from ..extras import require
from ..kernels.bundles import Carry, Record
from ..kernels.loop import Work
from ..plants.kinds import kind_of
from ..simulation.loop import new_carry, new_workspace
from . import vector_step
from .tracking import TrackingEnv

gymnasium = require("gym", "gymnasium")

from gymnasium.vector import AutoresetMode  # noqa: E402
from gymnasium.vector.utils import batch_space  # noqa: E402

STEP, RESET, SKIP = vector_step.STEP, vector_step.RESET, vector_step.SKIP


def _stacked(a: np.ndarray, copies: int) -> np.ndarray:
    return np.broadcast_to(a, (copies, *a.shape)).copy()   # writable even when empty


class TrackingVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` copies of ``TrackingEnv(scenario, **kwargs)``; see the module
    docstring."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 8, scenario="paper", *, threads: int = 1, **kwargs):
        if not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1):
            raise ValueError(f"num_envs: a positive integer (got {num_envs!r})")
        if not (isinstance(threads, (int, np.integer)) and threads >= 1):
            raise ValueError(f"threads: a positive integer (got {threads!r})")
        single = TrackingEnv(scenario, **kwargs)
        if single.base is not None and not single.base.controller.compiled:
            raise ValueError(f"base_law: '{single.base.controller.name}' is a Python law; the "
                             "vector environment samples compiled laws only (use "
                             "gymnasium.make_vec(..., vectorization_mode='sync'))")
        if single.scenario.plant.engine == "mujoco":
            raise ValueError("plant.engine = 'mujoco': the vector environment steps "
                             "manipctl's compiled plant; use gymnasium.make_vec(..., "
                             "vectorization_mode='sync')")
        self.prototype = single
        self.scenario = single.scenario
        self.observation_names = single.observation_names
        self.num_envs = int(num_envs)
        self.threads = int(min(threads, num_envs))
        self.single_action_space = single.action_space
        self.single_observation_space = single.observation_space
        self.action_space = batch_space(single.action_space, self.num_envs)
        self.observation_space = batch_space(single.observation_space, self.num_envs)
        self._setup(single)

    def _setup(self, single: TrackingEnv) -> None:
        plant, copies = single.plant, self.num_envs
        inputs = plant.inputs
        n, self.n = plant.n, plant.n
        # a slice's own plants (their workspace is written by the dynamics)
        self._bundles = []
        for _ in range(self.threads):
            plants_b, ctrl_b, sig_b, sched_b = inputs.bundles(engine.stand_in_address())
            self._bundles.append((plants_b, ctrl_b._replace(uses_funnel=plant.stops), sig_b,
                                  sched_b))
        self._base = self._base_of(single, copies)
        self._base_state = single.base.state if single.base is not None else None
        self._fresh_carry = new_carry(inputs.y0, n, plant.k)
        self._fresh_work = new_workspace(inputs)
        self._carry = Carry(*(_stacked(a, copies) for a in self._fresh_carry))
        work = self._fresh_work
        self._work = Work(**{name: tuple(_stacked(b, copies) for b in a) if name == "trig"
                             else _stacked(a, copies) for name, a in work._asdict().items()})
        # one record row per copy: the vector environment keeps no record (its copies'
        # metrics are counted and never read)
        width = plant.rows.shape[1]
        self._record = Record(np.zeros((copies, 1, width)), np.int64(inputs.grid.size),
                              np.zeros((copies, width)),
                              _stacked(plant.record.metrics, copies), inputs.metric_constants)
        space = single.action_space
        self._task = vector_step.Task(
            plant.sample_steps.astype(np.int64), inputs.grid, inputs.noise,
            inputs.quantization, inputs.signals["reference"], inputs.funnel,
            space.low.astype(float), space.high.astype(float), single.tau_scale.astype(float),
            np.asarray(single.reward_weights, float), np.int64(inputs.delay),
            bool(single.exact))
        width = 7 * n
        self._j = np.zeros(copies, np.int64)
        self._ended = np.ones(copies, bool)
        self._last = np.zeros((copies, width))
        self._autoreset = np.zeros(copies, bool)
        self._started = False
        self._out = (np.zeros((copies, width)), np.zeros(copies), np.zeros(copies, bool),
                     np.zeros(copies, bool), np.zeros(copies), np.zeros(copies, np.int64),
                     np.zeros((copies, n)))
        self._no_action = np.zeros((copies, n))
        loop = engine.plant_loop(inputs.actual)
        kind = kind_of(inputs.actual).name
        title = f"{loop.title}, copies stepped together"
        module = engine.load_module("manipctl", f"loop-vector-{kind}",
                                    vector_step.source(loop.module.__name__, title),
                                    [vector_step])
        part = engine.Part(f"vector-{kind}", title, module, "step")
        self._step_fn = module.step
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        todo = np.full(copies, SKIP, np.int64)
        engine.first_call(engine.Engine(part.family, title, module, (part,)),
                          lambda: self._call(self._no_action, todo, 0, 0))

    @staticmethod
    def _base_of(single: TrackingEnv, copies: int) -> vector_step.Base:
        """The base law's policy of every copy (``vector_step.Base``): the single
        environment's buffers, copied per copy; without a base law, empty ones of the same
        types (the compiled step then never samples a law)."""
        policy = single.base
        if policy is None:
            inputs = single.plant.inputs
            n = single.plant.n
            plant = inputs.nominal.bundle()
            empty = {"y": 1, "held": 2, "ws": plant.ws.ndim, "vec": 2, "mat": 3,
                     "scratch": 2, "slots": 3, "ds": 1, "law_signals": 2, "regressor": 2}
            return vector_step.Base(
                False, gains=inputs.gains, flags=np.zeros(3, np.int64), header=plant.header,
                params=plant.params, reference=inputs.signals["reference"],
                funnel=inputs.funnel, zeros=np.zeros((1, 2 * n)), period=0.0,
                **{name: np.zeros((0,) * (dims + 1)) for name, dims in empty.items()})
        args = dict(zip(vector_step.Base._fields[1:], policy.step_arguments(), strict=True))
        for name in vector_step.BASE_PER_COPY:
            args[name] = _stacked(args[name], copies)
        return vector_step.Base(True, **args)

    # ------------------------------------------------------------------ the copies
    def _call(self, actions, todo, begin, end, slice_=0) -> None:
        self._step_fn(*self._bundles[slice_], self._carry, self._work, self._record,
                      self._task, self._base, begin, end, actions, todo,
                      self._j, self._ended, self._last, *self._out)

    def _run(self, actions, todo) -> None:
        if self._pool is None:
            self._call(actions, todo, 0, self.num_envs)
            return
        bounds = np.linspace(0, self.num_envs, self.threads + 1).astype(int)
        jobs = [self._pool.submit(self._call, actions, todo, int(a), int(b), k)
                for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True))]
        for job in jobs:
            job.result()

    def _reset_copies(self, mask: np.ndarray) -> None:
        """The buffers of the copies of ``mask`` as a fresh run's (``CompiledPlant.reset``)."""
        for stacked, fresh in zip(self._carry, self._fresh_carry, strict=True):
            stacked[mask] = fresh
        work, fresh = self._work, self._fresh_work
        for name in work._fields:
            pairs = (zip(work.trig, fresh.trig, strict=True) if name == "trig"
                     else [(getattr(work, name), getattr(fresh, name))])
            for stacked, one in pairs:
                stacked[mask] = one
        self._j[mask] = 0
        self._ended[mask] = False
        base = self._base
        if base.on:                                   # Policy.reset
            n = self.n
            base.y[mask] = 0.0
            base.y[np.ix_(mask, np.arange(2 * n, base.y.shape[1]))] = self._base_state
            base.ds[mask] = 0.0
            base.held[mask] = 0.0

    # ------------------------------------------------------------------ gymnasium
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        mask = np.ones(self.num_envs, bool)
        if options and options.get("reset_mask") is not None:
            mask = np.asarray(options["reset_mask"])
            if mask.dtype != bool or mask.shape != (self.num_envs,):
                raise ValueError(f"reset_mask: a boolean array of shape ({self.num_envs},) "
                                 f"(got {mask.dtype} {mask.shape})")
        self._reset_copies(mask)
        self._run(self._no_action, np.where(mask, RESET, SKIP))
        self._autoreset[mask] = False
        self._started = True
        obs = self._out[0]
        obs[~mask] = self._last[~mask]
        info = {"t": np.zeros(self.num_envs), "_t": mask.copy(),
                "status": np.where(mask, "ok", None).astype(object), "_status": mask.copy()}
        return obs.copy(), info

    def step(self, actions):
        if not self._started:
            raise RuntimeError("step before reset(): call reset() first")
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, self.n):
            raise ValueError(f"actions: expected shape ({self.num_envs}, {self.n}) "
                             f"(got {a.shape})")
        todo = np.where(self._autoreset, RESET, STEP)
        if self._autoreset.any():
            self._reset_copies(self._autoreset)
        self._run(a, todo)
        obs, rewards, terminated, truncated, times, status, tau = self._out
        self._autoreset = terminated | truncated
        stepped = todo == STEP
        every = np.ones(self.num_envs, bool)
        info = {"t": times.copy(), "_t": every,
                "status": np.array(vector_step.STATUS_NAMES, object)[status],
                "_status": every.copy()}
        if stepped.any():           # as SyncVectorEnv: no key that no copy's info has
            info.update(tau=tau.copy(), _tau=stepped)
        return obs.copy(), rewards.copy(), terminated.copy(), truncated.copy(), info

    def close_extras(self, **kwargs) -> None:
        if self._pool is not None:
            self._pool.shutdown()


__all__ = ["TrackingVectorEnv"]
