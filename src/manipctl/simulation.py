"""Run one closed loop: turn a scenario into kernel arrays, call the compiled loop, and
wrap what it records in a ``SimulationResult``."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import controllers, plants
from .kernels import loop as kloop
from .result import SimulationResult
from .scenario import Scenario
from .scenario.components import per_joint

STATUS = {kloop.OK: "ok", kloop.LEFT_FUNNEL: "left_funnel", kloop.DIVERGED: "diverged"}


def time_grid(horizon: float, dt: float, breakpoints, refine: int = 1) -> np.ndarray:
    """Fixed-step grid on [0, horizon] with every breakpoint on a grid point.

    Each interval between breakpoints gets ceil(length/dt) equal steps (so no step exceeds
    dt), times ``refine``: grids for ``refine = 1, 2, 4 ...`` are nested, which is what a
    step-halving convergence check needs.
    """
    edges = np.unique(np.concatenate([[0.0], np.asarray(breakpoints, float), [horizon]]))
    edges = edges[(edges >= 0.0) & (edges <= horizon)]
    pieces = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        steps = max(1, math.ceil((b - a) / dt - 1e-9)) * refine
        pieces.append(np.linspace(a, b, steps + 1)[:-1])
    pieces.append([horizon])
    return np.concatenate(pieces)


@dataclass(frozen=True)
class KernelInputs:
    """Everything the compiled loop reads, as arrays: a new scenario is new data."""

    actual: plants.PlantModel
    nominal: plants.PlantModel
    controller: controllers.Controller
    gains: np.ndarray
    state_size: int
    funnel: np.ndarray
    signals: dict
    grid: np.ndarray
    step_flags: np.ndarray            # bit SAMPLE: controller samples; REFRESH: signals switch
    sample_period: float
    noise: np.ndarray
    quantization: np.ndarray
    delay: int
    tau_limit: np.ndarray
    y0: np.ndarray


def prepare(scenario: Scenario, controller: str | None = None, *, refine: int = 1,
            dt: float | None = None) -> KernelInputs:
    name = controller or scenario.control.controller
    ctrl = controllers.get(name)
    gains = scenario.gains(name)
    actual, nominal = plants.build(scenario.plant)
    n = actual.dof
    cfg = scenario.control
    step = dt or scenario.sim.dt
    switches = scenario.breakpoints()
    sample_period = 0.0
    samples = np.zeros(0)
    if cfg.rate_hz is not None:
        sample_period = 1.0 / cfg.rate_hz
        n_samples = int(math.floor(scenario.sim.horizon / sample_period + 1e-9))
        samples = np.array([i * sample_period for i in range(n_samples + 1)
                            if i * sample_period < scenario.sim.horizon])
    grid = time_grid(scenario.sim.horizon, step, sorted(set(switches) | set(samples[1:])),
                     refine)
    step_flags = np.where(np.isin(grid[:-1], switches), kloop.REFRESH, 0).astype(np.int64)
    if sample_period > 0:
        sample_flag = np.isin(grid[:-1], samples)       # the sample instants are grid points
        step_flags |= np.where(sample_flag, kloop.SAMPLE, 0)
        rng = np.random.default_rng(cfg.seed)
        scale = np.concatenate([np.full(n, cfg.noise_q_std), np.full(n, cfg.noise_dq_std)])
        noise = rng.standard_normal((int(sample_flag.sum()), 2 * n)) * scale
    else:
        noise = np.zeros((1, 2 * n))
    quantization = np.concatenate([np.full(n, cfg.quantization_q),
                                   np.full(n, cfg.quantization_dq)])
    if cfg.saturate or cfg.torque_limit is not None:
        if cfg.torque_limit is not None:
            tau_limit = per_joint(cfg.torque_limit, n, "control.torque_limit")
        elif actual.effort_limits is not None:
            tau_limit = np.array(actual.effort_limits, dtype=float)
        else:
            from .errors import ConfigError

            raise ConfigError("control.saturate: this plant has no effort limits; "
                              "set control.torque_limit")
    else:
        tau_limit = np.full(n, np.inf)
    m = ctrl.state_size(gains, n)
    y0 = np.concatenate([scenario.initial.q, scenario.initial.dq, np.zeros(m)])
    return KernelInputs(
        actual=actual, nominal=nominal, controller=ctrl, gains=ctrl.pack(gains, n),
        state_size=m, funnel=scenario.funnel_table(n), signals=scenario.signal_tables(n),
        grid=grid, step_flags=step_flags, sample_period=sample_period,
        noise=np.ascontiguousarray(noise), quantization=quantization,
        delay=int(cfg.delay_samples), tau_limit=tau_limit, y0=y0)


def simulate(scenario: Scenario, controller: str | None = None, *, refine: int = 1,
             dt: float | None = None, record_every: int | None = None,
             progress: Callable[[float], None] | None = None,
             chunks: int = 40) -> SimulationResult:
    """Simulate ``scenario`` with ``controller`` (default: the scenario's).

    ``refine`` divides every step (nested grids for convergence checks); ``record_every``
    defaults to the scenario's times ``refine`` so that refined runs record the same
    instants. ``progress`` receives the fraction done after each chunk of steps.
    """
    inputs = prepare(scenario, controller, refine=refine, dt=dt)
    every = record_every or scenario.sim.record_every * refine
    n = inputs.actual.dof
    m = inputs.state_size
    n_steps = inputs.grid.size - 1
    n_rec = (n_steps + every - 1) // every
    rec = np.empty((max(n_rec, 1), 8 * n + m))      # the kernel writes every row kept
    y = inputs.y0.copy()
    held = np.zeros((3, n))
    counters = np.zeros(kloop.N_COUNTERS, dtype=np.int64)
    counters[kloop.C_FIRST_STEP] = -1
    counters[kloop.C_EVENT_STEP] = -1
    fcarry = np.full(kloop.N_FCARRY, np.nan)
    a_i, a_f, a_ws = inputs.actual.kernel_arrays()
    n_i, n_f, n_ws = inputs.nominal.kernel_arrays()
    sig = inputs.signals
    work = kloop.workspace(n, m, (sig["reference"], sig["disturbance"], sig["effectiveness"],
                                  sig["additive"]))
    def advance(k0, k1):
        kloop.run(a_i, a_f, a_ws, n_i, n_f, n_ws,
                  inputs.controller.kind, inputs.gains, inputs.controller.requires_funnel,
                  inputs.funnel, sig["reference"], sig["disturbance"], sig["effectiveness"],
                  sig["additive"], inputs.grid, inputs.step_flags, inputs.sample_period,
                  inputs.noise, inputs.quantization, inputs.delay, inputs.tau_limit,
                  y, held, counters, fcarry, int(k0), int(k1), int(every), rec, work)

    advance(0, 0)       # no steps: the first call in a process loads (or compiles) the kernel
    bounds = np.linspace(0, n_steps, (chunks if progress else 1) + 1).astype(np.int64)
    start = time.perf_counter()
    for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True):
        advance(k0, k1)
        if progress:
            progress(float(k1) / n_steps)
        if counters[kloop.C_STATUS] != kloop.OK:
            break
    wall = time.perf_counter() - start
    status = int(counters[kloop.C_STATUS])
    done = n_steps if status == kloop.OK else int(counters[kloop.C_EVENT_STEP])
    rows = (done + every - 1) // every
    rec = rec[:rows]
    t = inputs.grid[:-1][::every][:rows]

    def block(i):
        return rec[:, i * n:(i + 1) * n]

    def event(step_key, joint_key, x1_key, rho_key):
        step = int(counters[step_key])
        if step < 0:
            return None
        joint = int(counters[joint_key])
        return {"time": float(inputs.grid[step]),
                "step": step, "joint": joint + 1 if joint >= 0 else None,
                "x1": _num(fcarry[x1_key]), "rho": _num(fcarry[rho_key])}

    return SimulationResult(
        scenario=scenario, controller=inputs.controller.name,
        status=STATUS[status],
        t=t, q=block(0), dq=block(1), q_ref=block(2), dq_ref=block(3), tau=block(4),
        w=block(5), aux=block(6), rho=block(7), state=rec[:, 8 * n:8 * n + m],
        final_state=y.copy(), final_time=float(inputs.grid[done]),
        event=event(kloop.C_EVENT_STEP, kloop.C_EVENT_JOINT, kloop.F_EVENT_X1,
                    kloop.F_EVENT_RHO) if status != kloop.OK else None,
        first_violation=event(kloop.C_FIRST_STEP, kloop.C_FIRST_JOINT, kloop.F_FIRST_X1,
                              kloop.F_FIRST_RHO),
        steps=n_steps, steps_done=done, dt=float(np.max(np.diff(inputs.grid))),
        wall_time=wall)


def _num(x: float):
    return None if not np.isfinite(x) else float(x)


@dataclass(frozen=True)
class ConvergenceReport:
    """The same run at dt and dt/2 (nested grids), compared at common instants."""

    dt: float
    max_error_after_Ts: np.ndarray
    max_error_after_Ts_half: np.ndarray
    relative_change: float        # max over joints of |m(dt) - m(dt/2)| / m(dt/2)
    max_state_difference: float   # max |q(dt) - q(dt/2)| over common instants
    status: tuple[str, str]

    def as_dict(self) -> dict:
        return {"dt": self.dt, "max_abs_error_after_Ts": self.max_error_after_Ts.tolist(),
                "max_abs_error_after_Ts_half_step": self.max_error_after_Ts_half.tolist(),
                "relative_change": self.relative_change,
                "max_position_difference": self.max_state_difference,
                "status": list(self.status)}


def convergence_check(scenario: Scenario, controller: str | None = None,
                      base: SimulationResult | None = None) -> ConvergenceReport:
    """Halve the step and report how much the headline metric and the trajectory move."""
    coarse = base or simulate(scenario, controller)
    fine = simulate(scenario, controller, refine=2)      # records the same instants
    rows = min(coarse.t.size, fine.t.size)
    a = coarse.metrics["max_abs_error_after_Ts"]
    b = fine.metrics["max_abs_error_after_Ts"]
    a = np.asarray([np.nan if v is None else v for v in a], float)
    b = np.asarray([np.nan if v is None else v for v in b], float)
    rel = float(np.nanmax(np.abs(a - b) / np.abs(b))) if np.isfinite(b).any() else float("nan")
    diff = float(np.max(np.abs(coarse.q[:rows] - fine.q[:rows]))) if rows else float("nan")
    return ConvergenceReport(dt=coarse.dt, max_error_after_Ts=a, max_error_after_Ts_half=b,
                             relative_change=rel, max_state_difference=diff,
                             status=(coarse.status, fine.status))
