"""Sampled-data loops driven from Python: a plant advanced one control period at a time
between the samples of a ``Policy`` (or of an agent: ``manipctl.envs``).

A ``SampledPlant`` does what the compiled loop does around its samples
(``kernels.loop.advance`` with ``control.rate_hz``), in the same buffers and record:

- ``measure(j)``: the state at sample j as the controller sees it: plus the seeded
  measurement noise row j of the scenario, rounded to the encoder steps (the noise and
  quantization of ``simulation.inputs.prepare``);
- ``hold(command, signals, state)``: the command applied until the next sample, one
  sample late with ``control.delay_samples = 1``; the law's signals and state go into
  the record;
- ``advance(j)``: integrate the arm over sample period j with the command held (ZOH);
- the status, event and first violation as the compiled loop keeps them (``Carry``), and
  ``result()``, a ``SimulationResult`` with the compiled loop's record layout.

``CompiledPlant`` is manipctl's own compiled loop run in chunks: the kernel's
sampled-data path with its samples taken out of the step schedule, so that between two
chunks the command comes from Python (``Carry.held``). With the policy of the scenario's
law it is the compiled sampled loop itself (``drive``; tests/test_policy.py checks it),
with an agent's torques it is the gymnasium environment's plant. ``simulation.mujoco``
has the other plant, MuJoCo in its own integrator.

Layer: simulation (imports ``engine``, ``kernels`` and the drivers ``inputs``, ``loop`` and
``policy`` beside it). Used by ``simulation.mujoco`` and ``envs``.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .. import engine
from ..kernels import loop as kloop
from ..kernels import step as kstep
from .inputs import prepare
from .loop import new_carry, new_record, new_workspace, result_of
from .policy import LeftFunnel, funnel_at, reference_at


class SampledPlant:
    """The common part of a plant between samples (see the module docstring).

    ``inputs`` the run's ``KernelInputs`` on the plant's own grid, ``sample_steps`` the
    grid step of each sample, ``every`` the record interval in steps, ``stops`` whether
    leaving the funnel ends the run."""

    def __init__(self, scenario, inputs, sample_steps: np.ndarray, every: int, stops: bool):
        self.scenario = scenario
        self.inputs = inputs = replace(inputs, every=every)
        self.stops = bool(stops)
        law = inputs.controller
        self.n = n = inputs.actual.dof
        self.k = len(law.signals)
        m = inputs.state_size
        self.every = every
        self.sample_steps = np.append(sample_steps, inputs.grid.size - 1)
        self.n_samples = sample_steps.size
        self.signals_at, self.state_at, width = kloop.record_layout(n, self.k, m)
        n_rec = max((inputs.grid.size - 1 + every - 1) // every, 1)
        self.rows = np.empty((n_rec, width))
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        self.carry = new_carry(self.inputs.y0, self.n, self.k)
        self.record = new_record(self.inputs, self.rows)
        self.samples_done = 0
        self.wall = 0.0

    @property
    def status(self) -> int:
        return int(self.carry.counters[kstep.C_STATUS])

    @property
    def running(self) -> bool:
        return self.status == kstep.OK and self.samples_done < self.n_samples

    def sample_time(self, j: int) -> float:
        return float(self.inputs.grid[self.sample_steps[j]])

    @property
    def time(self) -> float:
        """The time of the arm's state now: the next sample's, the horizon, or where the
        run stopped."""
        if self.status != kstep.OK:
            return float(self.inputs.grid[self.carry.counters[kstep.C_EVENT_STEP]])
        return float(self.inputs.grid[self.sample_steps[self.samples_done]])

    def reference(self, t: float):
        """(q_d, q_d', q_d'') at t."""
        return reference_at(self.inputs.signals["reference"], t, self.n)

    def funnel(self, t: float):
        """(rho, rho') at t."""
        return funnel_at(self.inputs.funnel, t)

    def true_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, q') of the arm now (copies)."""
        y = self.carry.y
        return y[:self.n].copy(), y[self.n:2 * self.n].copy()

    def measure(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(q, q') at sample j as measured: noise row j, then the encoder steps."""
        y, noise, step = self.carry.y, self.inputs.noise[j], self.inputs.quantization
        x = np.array([kstep.measured.py_func(float(y[i]), noise[i], step[i])
                      for i in range(2 * self.n)])
        return x[:self.n], x[self.n:]

    def hold(self, command, signals=None, state=None) -> None:
        """Apply ``command`` from the current sample on (one sample late with a delay),
        and record the law's ``signals`` (k x n) and ``state`` with it."""
        held = self.carry.held
        if self.inputs.delay > 0:
            held[kstep.H_APPLIED] = held[kstep.H_PENDING]
            held[kstep.H_PENDING] = command
        else:
            held[kstep.H_APPLIED] = command
        if signals is not None and self.k:
            held[kstep.H_SIGNALS:] = signals
        if state is not None:
            self.carry.y[2 * self.n:] = state

    def left_funnel(self, j: int, err: LeftFunnel) -> None:
        """The measured error at sample j left the funnel (the policy raised): the run
        stops there, as the compiled loop's ``sample`` stops it."""
        c = self.carry
        step, joint = int(self.sample_steps[j]), err.joint - 1
        kstep.first_violation.py_func(c.counters, c.fcarry, step, joint, err.x1, err.rho)
        kstep.event.py_func(c.counters, c.fcarry, kstep.LEFT_FUNNEL, step, joint, err.x1,
                             err.rho)

    def advance(self, j: int) -> None:
        """Integrate sample period j (from sample j to sample j + 1, or the horizon)."""
        start = time.perf_counter()
        self._integrate(int(self.sample_steps[j]), int(self.sample_steps[j + 1]))
        self.samples_done = j + 1
        self.wall += time.perf_counter() - start

    def _integrate(self, k0: int, k1: int) -> None:
        raise NotImplementedError

    def result(self, loop: str):
        """The run so far as a ``SimulationResult`` (``loop`` names the engine)."""
        return result_of(self.scenario, self.inputs, self.carry, self.record, self.wall, loop)


class CompiledPlant(SampledPlant):
    """manipctl's compiled loop, advanced one sample period at a time with the command
    held (the kernel's sampled-data path; its own samples removed from the schedule)."""

    def __init__(self, scenario, controller=None, *, stops: bool | None = None,
                 record_every: int | None = None, on_compile=None):
        """``on_compile``: see ``engine.first_call``."""
        inputs = prepare(scenario, controller, record_every=record_every, record=True)
        if inputs.sample_period <= 0:
            raise ValueError("control.rate_hz: a plant stepped between samples needs a "
                             "sample rate")
        flags = inputs.step_flags
        sample_steps = np.nonzero(flags & kstep.SAMPLE)[0]
        inputs = replace(inputs, step_flags=flags & ~np.int64(kstep.SAMPLE))
        law = inputs.controller
        stops = law.uses_funnel if stops is None else stops
        super().__init__(scenario, inputs, sample_steps, inputs.every, stops)
        # the law is never evaluated in the kernel (no sample steps): the loop of the
        # arm's kind with a stand-in law steps any law's arm; its signals and state come
        # from ``hold``
        self._engine = engine.plant_loop(inputs.actual)
        self._bundles = ()
        engine.first_call(self._engine, lambda: self._integrate(0, 0),   # loads or compiles
                          on_compile=on_compile)

    def reset(self) -> None:
        super().reset()
        self._work = new_workspace(self.inputs)

    def _integrate(self, k0, k1):
        if not self._bundles:           # the stand-in's address: compiled by now
            plants_b, ctrl_b, sig_b, sched_b = self.inputs.bundles(engine.stand_in_address())
            self._bundles = (plants_b, ctrl_b._replace(uses_funnel=self.stops), sig_b, sched_b)
        plants_b, ctrl_b, sig_b, sched_b = self._bundles
        self._engine.run(plants_b, ctrl_b, sig_b, sched_b, self.carry, self.record,
                         self._work, np.int64(k0), np.int64(k1))


def sample(plant: SampledPlant, j: int, policy, extra=None) -> bool:
    """Sample j: the policy's command on the measured state (plus ``extra``, e.g. an
    agent's residual torque) held on the plant. False when the policy found the measured
    error outside its funnel (the plant then stopped)."""
    q, v = plant.measure(j)
    try:
        command = policy(plant.sample_time(j), q, v)
    except LeftFunnel as err:
        plant.left_funnel(j, err)
        return False
    if extra is not None:
        command = command + extra
    signals = policy.signals
    plant.hold(command, np.array([signals[s] for s in policy.controller.signals]),
               policy.state)
    return True


def drive(plant: SampledPlant, policy, progress=None) -> None:
    """The closed loop of ``policy`` on ``plant`` from its first sample to the horizon, or
    until it stops; ``progress(fraction)`` after every hundredth of the samples."""
    policy.reset()
    plant.reset()
    tick = max(plant.n_samples // 100, 1)
    for j in range(plant.n_samples):
        if not sample(plant, j, policy):
            break
        plant.advance(j)
        if progress is not None and (j + 1) % tick == 0:
            progress((j + 1) / plant.n_samples)
        if plant.status != kstep.OK:
            break
