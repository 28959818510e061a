"""A scenario and a law turned, once per run, into everything the compiled loop reads.

``prepare(scenario, controller)`` resolves the law, builds the plant models, checks the
run's budget and lays out the grid, the signal tables, the funnel and the measurement
noise as arrays (``KernelInputs``): each driver (the compiled and interpreted loops, the
policy, the sampled-data plants, the batch) starts from them, and what they hold (the
models, the law) travels with the run up to its result.

Layer: simulation (imports ``controllers``, ``plants``, ``scenario``, ``errors``,
``metrics`` and ``kernels``). Used by the other drivers of ``simulation``.
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass

import numpy as np

from .. import controllers, metrics, plants
from ..errors import ConfigError
from ..kernels import bundles, online
from ..kernels import step as kstep
from ..plants import access
from ..plants.kinds import kind_of
from ..scenario import Scenario
from ..scenario.budget import check_budget
from ..scenario.components import per_joint


def time_grid(horizon: float, dt: float, breakpoints, refine: int = 1) -> np.ndarray:
    """Fixed-step grid on [0, horizon] with every breakpoint on a grid point.

    Each interval between breakpoints gets ceil(length/dt) equal steps (so no step exceeds
    dt), times ``refine``: grids for ``refine = 1, 2, 4 ...`` are nested, which is what a
    step-halving convergence check needs. Each caller gets its own copy of a grid made
    once (the runs of a study share their grids).
    """
    key = tuple(float(b) for b in np.asarray(breakpoints, float).ravel())
    return _grid(float(horizon), float(dt), key, int(refine)).copy()


@functools.lru_cache(maxsize=4)        # a long horizon's grid is megabytes: a few kept
def _grid(horizon: float, dt: float, breakpoints: tuple, refine: int) -> np.ndarray:
    edges = np.unique(np.concatenate([[0.0], np.asarray(breakpoints, float), [horizon]]))
    edges = edges[(edges >= 0.0) & (edges <= horizon)]
    pieces = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        steps = max(1, math.ceil((b - a) / dt - 1e-9)) * refine
        pieces.append(np.linspace(a, b, steps + 1)[:-1])
    pieces.append([horizon])
    return np.concatenate(pieces)


def steps_at(grid: np.ndarray, times) -> np.ndarray:
    """The steps of ``grid`` (its points but the last) that start at one of ``times``
    exactly, in order: ``np.flatnonzero(np.isin(grid[:-1], times))``, found by bisection
    (a run's grid has 10^5 points, its breakpoints a handful)."""
    times = np.unique(np.asarray(times, float))
    starts = grid[:-1]
    idx = np.searchsorted(starts, times)
    inside = idx < starts.size
    idx, times = idx[inside], times[inside]
    return idx[starts[idx] == times]


def _integer(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def check_arguments(function: str, scenario, *, refine=1, dt=None, record_every=None,
                    chunks=1, progress=None) -> None:
    """The Python arguments of ``simulate``/``prepare``: a TypeError for a wrong type, a
    ValueError for a value out of range, each naming the function and the argument (a
    bad value inside the scenario is a ConfigError when it is loaded)."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f"{function}: scenario must be a Scenario (manipctl.load_scenario), "
                        f"not {type(scenario).__name__}")
    for name, value in (("refine", refine), ("chunks", chunks), ("record_every", record_every)):
        if value is None and name == "record_every":
            continue
        if not _integer(value):
            raise TypeError(f"{function}: {name} must be an integer, not "
                            f"{type(value).__name__}")
        if value < 1:
            raise ValueError(f"{function}: {name} must be >= 1 (got {value})")
    if dt is not None:
        if isinstance(dt, bool) or not isinstance(dt, numbers.Real):
            raise TypeError(f"{function}: dt must be a number of seconds, not "
                            f"{type(dt).__name__}")
        if not (math.isfinite(dt) and 0 < dt <= scenario.sim.horizon):
            raise ValueError(f"{function}: dt must be > 0 and at most the horizon "
                             f"({scenario.sim.horizon:g} s) (got {dt!r})")
        if scenario.control.rate_hz is not None and dt * scenario.control.rate_hz > 1 + 1e-9:
            raise ValueError(f"{function}: dt = {dt:g} s is longer than the sample period "
                             f"of control.rate_hz = {scenario.control.rate_hz:g} Hz")
    if progress is not None and not callable(progress):
        raise TypeError(f"{function}: progress must be a function of the fraction done, not "
                        f"{type(progress).__name__}")


@dataclass(frozen=True)
class KernelInputs:
    """Everything the compiled loop reads, as arrays: a new scenario is new data."""

    actual: plants.PlantModel
    nominal: plants.PlantModel
    law: controllers.Configured
    gains: np.ndarray                 # the law's gains, packed (n_fields x n)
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
    every: int                        # the record interval in steps
    metric_constants: np.ndarray      # what the metrics count as late, settled, faulted

    @property
    def controller(self) -> controllers.Controller:
        return self.law.controller

    @property
    def parameter_count(self) -> int:
        """p, the length of the nominal arm's parameter vector (0: no regressor)."""
        return access.parameter_count(self.nominal)

    @property
    def regressor_columns(self) -> int:
        """The columns of the law's regressor buffer: p when it needs the regressor."""
        return self.parameter_count if "regressor" in self.controller.needs else 0

    @property
    def state_size(self) -> int:
        return self.controller.state_size(self.actual.dof, self.parameter_count)

    def bundles(self, kind: int):
        """The fixed bundles of a run: (plants, controller, signals, schedule)."""
        sig = self.signals
        ctrl = self.controller
        return (bundles.Plants(self.actual.bundle(), self.nominal.bundle()),
                bundles.Law(np.int64(kind), self.gains, ctrl.uses_funnel,
                            np.int64(ctrl.needs_bits)),
                bundles.Signals(sig["reference"], sig["disturbance"], sig["effectiveness"],
                                sig["additive"], self.funnel),
                bundles.Schedule(self.grid, self.step_flags, float(self.sample_period),
                                 self.noise, self.quantization, np.int64(self.delay),
                                 self.tau_limit))


def prepare(scenario: Scenario, controller=None, *, refine: int = 1,
            dt: float | None = None, record_every: int | None = None,
            record: bool = False) -> KernelInputs:
    """The kernel's inputs for ``scenario`` run with ``controller`` (default: the
    scenario's ``control.controller``), its arguments checked (``check_arguments``)."""
    check_arguments("prepare", scenario, refine=refine, dt=dt, record_every=record_every)
    return inputs_for(scenario, controller, refine=refine, dt=dt, record_every=record_every,
                      record=record)


def inputs_for(scenario: Scenario, controller=None, *, refine: int = 1,
               dt: float | None = None, record_every: int | None = None,
               record: bool = True, every_key: str = "sim.record_every") -> KernelInputs:
    """``prepare`` for arguments already checked: the law resolved and the plants built
    once, the budget checked once (with the record when ``record``; ``every_key`` is what
    a message calls the record interval)."""
    if controller is None or isinstance(controller, str):
        law = scenario.configured(controller or scenario.control.controller)
    else:
        law = controllers.resolve(controller, scenario)
    every = record_every or scenario.sim.record_every * refine
    check_budget(scenario, law, refine=refine, dt=dt, record_every=every,
                 record=record, every_key=every_key)
    actual, nominal = scenario.models()
    kind_of(actual), kind_of(nominal)          # a kind outside plants.kinds.KINDS: an error
    ctrl = law.controller
    if "regressor" in ctrl.needs or ctrl.uses_parameters:
        access.check_regressor(nominal, f"controller '{law.name}'")
    n = actual.dof
    cfg = scenario.control
    step = dt or scenario.sim.dt
    switches = scenario.breakpoints()
    sample_period = 0.0
    samples = np.zeros(0)
    if cfg.rate_hz is not None:
        sample_period = 1.0 / cfg.rate_hz
        n_samples = int(math.floor(scenario.sim.horizon / sample_period + 1e-9))
        samples = np.arange(n_samples + 1) * sample_period
        samples = samples[samples < scenario.sim.horizon]
    grid = time_grid(scenario.sim.horizon, step, sorted(set(switches) | set(samples[1:])),
                     refine)
    step_flags = np.zeros(grid.size - 1, np.int64)
    step_flags[steps_at(grid, switches)] = kstep.REFRESH
    if sample_period > 0:
        sampled = steps_at(grid, samples)               # the sample instants are grid points
        step_flags[sampled] |= kstep.SAMPLE
        rng = np.random.default_rng(cfg.seed)
        scale = np.concatenate([np.full(n, cfg.noise_q_std), np.full(n, cfg.noise_dq_std)])
        noise = rng.standard_normal((sampled.size, 2 * n)) * scale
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
            raise ConfigError("control.saturate: this plant has no effort limits; "
                              "set control.torque_limit")
    else:
        tau_limit = np.full(n, np.inf)
    p = access.parameter_count(nominal)
    theta0 = access.nominal_parameters(nominal) if p else None
    y0 = np.concatenate([scenario.initial.q, scenario.initial.dq,
                         ctrl.state_at_start(n, p, theta0)])
    return KernelInputs(
        actual=actual, nominal=nominal, law=law,
        gains=law.gains.pack(n, f"controllers.{law.name}"),
        funnel=scenario.funnel_table(n), signals=scenario.signal_tables(n),
        grid=grid, step_flags=step_flags, sample_period=sample_period,
        noise=np.ascontiguousarray(noise), quantization=quantization,
        delay=int(cfg.delay_samples), tau_limit=tau_limit, y0=y0, every=every,
        metric_constants=metric_constants(scenario))


def metric_constants(scenario: Scenario) -> np.ndarray:
    """The constants of a run's online metrics (``kernels.online.constants``): T_s, the
    settling band, the fault window after the last fault's onset, the weights of z."""
    onsets = metrics.fault_onsets(scenario)
    return online.constants(scenario.settle_time(), scenario.metrics.settling_band,
                            onsets[-1] if onsets else None, metrics.FAULT_WINDOW,
                            scenario.metrics.performance_weights)
