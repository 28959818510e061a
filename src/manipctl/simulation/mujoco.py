"""MuJoCo as the plant, in its own integrator: ``plant.engine = "mujoco"``.

``simulate(scenario)`` (``manipctl.simulate`` dispatches here) steps ``mujoco.mj_step``
on the scenario's actual arm as MuJoCo compiles its URDF (``mujoco_plant.build(...,
native=True)``): the model's own integrator and timestep h (MuJoCo's defaults for a
URDF without ``<mujoco><option>``: semi-implicit Euler, h = 2 ms), the URDF's joint
damping and friction, MuJoCo's armature and joint-limit constraints, the actual arm's
bodies (the uncertainty draw and the payload) and the scenario's gravity. The law runs as
a ``Policy`` at ``control.rate_hz`` (required: its period must be a whole number of
timesteps), sampled and held as in manipctl's sampled loop (``sampled.SampledPlant``:
measurement noise, quantization, delay).

What is applied where, per MuJoCo step [t, t + h]: the generalized force
``qfrc_applied = L(t) o sat(tau_n) + tau_bar(t) + d(t)`` of eq. (1), each signal evaluated
at the step start with the step's midpoint as activity time (as manipctl's loop does) and
held over the step; tau_n is the command held since the last sample, sat the scenario's
torque limit. MuJoCo adds its own damping, friction loss and limit forces.

The record (the compiled loop's layout, every ``sim.dt * sim.record_every`` seconds or
every step when h is longer) holds at each step start q, q', q_d, q_d', the held command,
w = q''_mujoco - H0^-1 (tau_n - C0 q' - G0) (q'' of the step from ``data.qacc``: the
start-of-step acceleration for Euler), rho, the law's signals and state. A run stops where
the compiled loop stops it: a barrier law with its measured error outside the funnel at
a sample, or the arm outside it at a step start ("left_funnel"); a state beyond 1e8 or
MuJoCo's own bad-acceleration reset ("diverged"). ``result.loop`` is "mujoco". As in the
compiled loop, the row is built at every step and, once the step is taken, counted in the
run's metrics (``kernels.online.commit``), whatever the record keeps.

Layer: simulation (imports ``plants``, ``extras``, ``errors``, ``kernels`` and the drivers
``inputs``, ``policy`` and ``sampled`` beside it). Used by ``simulation.runs`` (when a
scenario asks for MuJoCo), ``envs`` and the MuJoCo examples.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import ConfigError
from ..extras import require
from ..kernels import funnel as kfunnel
from ..kernels import loop as kloop
from ..kernels import online
from ..kernels import signals as ksignals
from ..kernels import step as kstep
from ..plants import mujoco_plant
from .inputs import prepare
from .loop import PLANT_OPS
from .policy import Policy
from .sampled import SampledPlant, drive

ENGINE = "mujoco"
# rows of the per-step signal buffer
_D, _L, _TBAR, _QD, _VD, _AD, _RHO, _DRHO = range(8)


def model(scenario):
    """The scenario's actual arm as a native MuJoCo model (``mujoco_plant.MujocoArm``)."""
    return mujoco_plant.build(scenario.models()[0], native=True)


class MujocoPlant(SampledPlant):
    """The actual arm in MuJoCo, advanced one control period (a whole number of its
    timesteps) at a time; see the module docstring."""

    def __init__(self, scenario, controller=None, *, stops: bool | None = None,
                 record_every: int | None = None, inputs=None):
        """``inputs``: the scenario's ``simulation.prepare(scenario, controller)``, when the
        caller has it already."""
        mujoco = require("mujoco", "mujoco")
        self._mj = mujoco
        inputs = prepare(scenario, controller) if inputs is None else inputs
        self.arm = arm = mujoco_plant.build(inputs.actual, native=True)
        h = float(arm.model.opt.timestep)
        period = inputs.sample_period
        if period <= 0:
            raise ConfigError("control.rate_hz: plant.engine = 'mujoco' runs the controller "
                              "sampled between MuJoCo's steps: set control.rate_hz")
        self.substeps = round(period / h)
        if self.substeps < 1 or abs(self.substeps * h - period) > 1e-9 * period:
            rates = ", ".join(f"{1.0 / (h * k):g}" for k in (1, 2, 4, 5, 10))
            raise ConfigError(f"control.rate_hz: the MuJoCo model steps h = {h:g} s; the "
                              f"control period 1/rate_hz = {period:g} s must be a whole "
                              f"number of steps (rate_hz = {rates} ...)")
        horizon = scenario.sim.horizon
        n_steps = max(int(math.floor(horizon / h + 1e-9)), 1)
        grid = np.arange(n_steps + 1) * h
        n_samples = inputs.noise.shape[0]
        sample_steps = np.arange(n_samples) * self.substeps
        sample_steps = sample_steps[sample_steps < n_steps]
        inputs = replace(inputs, grid=grid)
        law = inputs.controller
        interval = scenario.sim.dt * scenario.sim.record_every
        every = record_every or max(1, round(interval / h))
        super().__init__(scenario, inputs, sample_steps, every, law.uses_funnel
                         if stops is None else stops)
        sig = inputs.signals
        self._tables = (sig["disturbance"], sig["effectiveness"], sig["additive"])
        self._nominal = inputs.nominal.bundle()
        self._dynamics = PLANT_OPS["dynamics"]
        n = self.n
        self._buf = np.zeros((8, n))
        self._h0 = np.zeros((n, n))
        self._qpos, self._dof = _slice(arm.qpos), _slice(arm.dof)

    def reset(self) -> None:
        super().reset()
        arm = self.arm
        self._mj.mj_resetData(arm.model, arm.data)
        arm.data.qpos[arm.qpos] = self.inputs.y0[:self.n]
        arm.data.qvel[arm.dof] = self.inputs.y0[self.n:2 * self.n]
        self._mj.mj_forward(arm.model, arm.data)

    def _integrate(self, k0, k1):
        # a diverging arm is a result with its status, not MuJoCo's warning on stdout
        mujoco = self._mj
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(_quiet)
        try:
            self._steps(k0, k1)
        finally:
            mujoco.set_mju_user_warning(previous)

    def _steps(self, k0, k1):
        mujoco, arm = self._mj, self.arm
        m, d = arm.model, arm.data
        qpos, dof = self._qpos, self._dof
        n, y, c = self.n, self.carry.y, self.carry
        grid, h = self.inputs.grid, float(m.opt.timestep)
        buf = self._buf
        dist, loe, add, qr, rho = buf[_D], buf[_L], buf[_TBAR], buf[_QD], buf[_RHO]
        limit = self.inputs.tau_limit
        ref, table = self.inputs.signals["reference"], self.inputs.funnel
        command = c.held[kstep.H_APPLIED]
        bad_state = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC,
                                      mujoco.mjtWarning.mjWARN_BADQPOS,
                                      mujoco.mjtWarning.mjWARN_BADQVEL)]
        resets = sum(int(d.warning[w].number) for w in bad_state)
        for k in range(k0, k1):
            t = float(grid[k])
            tm = t + 0.5 * h
            q, v = d.qpos[qpos].copy(), d.qvel[dof].copy()
            y[:n], y[n:2 * n] = q, v
            ksignals.value_and_derivatives(ref, t, tm, qr, buf[_VD], buf[_AD])
            kfunnel.rho_and_rate(table, t, rho, buf[_DRHO])
            outside = np.nonzero(np.abs(q - qr) >= rho)[0]
            if outside.size:
                i = int(outside[0])
                kstep.first_violation.py_func(c.counters, c.fcarry, k, i, q[i] - qr[i],
                                               rho[i])
                if self.stops:
                    kstep.event.py_func(c.counters, c.fcarry, kstep.LEFT_FUNNEL, k, i,
                                         q[i] - qr[i], rho[i])
                    return
            for rows, out in zip(self._tables, (dist, loe, add), strict=True):
                ksignals.value(rows, t, tm, out)
            force = loe * np.clip(command, -limit, limit) + add + dist
            bad = np.nonzero(~np.isfinite(force))[0]
            if bad.size:        # never handed to MuJoCo, which would reset the arm and step
                kstep.event.py_func(c.counters, c.fcarry, kstep.DIVERGED, k, int(bad[0]),
                                     np.nan, np.nan)
                return
            d.qfrc_applied[dof] = force
            mujoco.mj_step(m, d)
            self._row(y, q, v, d.qacc[dof], command)
            # MuJoCo resets the data on a bad position, velocity or acceleration (and steps
            # on from the reset: the clock can still match): its warning counts survive it
            now = sum(int(d.warning[w].number) for w in bad_state)
            reset = now != resets or abs(d.time - (t + h)) > 0.5 * h
            if reset or not (np.abs(d.qpos).max() < kstep.DIVERGENCE_LIMIT
                             and np.abs(d.qvel).max() < kstep.DIVERGENCE_LIMIT):
                kstep.event.py_func(c.counters, c.fcarry, kstep.DIVERGED, k,
                                     int(np.argmax(np.abs(v))), np.nan, np.nan)
                return
            rec = self.record                  # the step is taken: it counts, and is kept
            online.commit(rec.metrics, rec.constants, rec.row, n, k, t, h)
            if k % self.every == 0:
                rec.rows[k // self.every] = rec.row
        y[:n], y[n:2 * n] = d.qpos[qpos], d.qvel[dof]

    def _row(self, y, q, v, qacc, command):
        """The step's record row: the step start's state, the step's q'' (see the module
        docstring)."""
        n, row = self.n, self.record.row
        b0 = np.zeros(n)
        self._dynamics(self._nominal, q, v, self._h0, b0)
        w = qacc - np.linalg.solve(self._h0, command - b0)
        buf = self._buf
        for block, values in ((kloop.R_Q, q), (kloop.R_DQ, v), (kloop.R_QD, buf[_QD]),
                              (kloop.R_DQD, buf[_VD]), (kloop.R_TAU, command),
                              (kloop.R_W, w), (kloop.R_RHO, buf[_RHO])):
            row[block * n:(block + 1) * n] = values
        held = self.carry.held
        row[self.signals_at:self.state_at] = held[kstep.H_SIGNALS:].ravel()
        row[self.state_at:] = y[2 * n:]


def _quiet(message: str) -> None:
    """MuJoCo's warnings, dropped: the loop reports what they mean (diverged)."""


def _slice(addresses: np.ndarray):
    """A slice for consecutive addresses (a view, not a gather, on every step)."""
    a = np.asarray(addresses)
    if a.size and np.array_equal(a, np.arange(a[0], a[0] + a.size)):
        return slice(int(a[0]), int(a[0]) + a.size)
    return a


def simulate(scenario, controller=None, *, refine: int = 1, dt: float | None = None,
             record_every: int | None = None, progress=None, on_compile=None,
             inputs=None):
    """``manipctl.simulate`` for ``plant.engine = "mujoco"``: the law as a ``Policy`` on
    ``MujocoPlant``; returns a ``SimulationResult`` with ``loop = "mujoco"``. ``refine``
    and ``dt`` do not apply (MuJoCo steps its model's own timestep; ``progress`` is told
    after every hundredth of the samples). The run is prepared once, its budget checked
    with the compiled loop's record instants unless ``record_every`` says otherwise
    (``inputs``: prepared by the caller)."""
    if refine != 1 or dt is not None:
        raise ConfigError("plant.engine: the MuJoCo engine steps its model's own timestep "
                          "(no refined or other dt; a convergence check does not apply)")
    if inputs is None:
        inputs = prepare(scenario, controller, record=record_every is None)
    plant = MujocoPlant(scenario, controller, record_every=record_every, inputs=inputs)
    policy = Policy(scenario, plant.inputs.law, inputs=plant.inputs, on_compile=on_compile)
    drive(plant, policy, progress)
    return plant.result(ENGINE)
