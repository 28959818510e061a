"""What one run takes (steps, record, memory), counted and checked before anything is
allocated: a run too long or too big for this machine is one line naming what to change.

``check_budget`` is called once per run by ``simulation.prepare`` (and, steps only, when a
scenario is loaded: the same limit on any machine); ``available_memory`` is the one reading
of this machine's free memory (the batch's size check uses it too).

Layer: scenario (imports ``controllers``, ``errors`` and ``kernels.loop``). Used by
``scenario.scenario`` and ``simulation``.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass

from ..controllers import resolve
from ..errors import ConfigError
from ..kernels.loop import record_layout
from ..plants import access

#: the most steps one run may take (its grid: the step, the breakpoints and the sample
#: instants): some hours of computing
MAX_STEPS = 50_000_000
#: the share of this machine's available memory that one run's arrays may take
MEMORY_SHARE = 0.5
#: bytes per step of the grid (times, flags) and of what building it takes for a moment
GRID_BYTES = 48


@dataclass(frozen=True)
class Budget:
    """What one run takes, estimated before anything is allocated."""

    steps: int                   # steps of the grid (an upper bound with sampled control)
    records: int                 # instants recorded
    values: int                  # values recorded per instant (the record's row)
    columns: int                 # columns of the time series written (timeseries.npz)
    memory: int                  # bytes: the grid, the record and the arrays made of it
    output: int                  # bytes of timeseries.npz


def grid_steps(scenario, step: float, refine: int = 1) -> int:
    """The steps of the run's ``time_grid`` counted without building it: exact with
    continuous control; with sampled control an upper bound, by at most one step per
    breakpoint and sample instant (each sample period takes ceil(period / step) steps)."""
    horizon = scenario.sim.horizon
    switches = scenario.breakpoints()
    if scenario.control.rate_hz is None:
        edges = [0.0, *switches, horizon]
        count = sum(max(1, math.ceil((b - a) / step - 1e-9))
                    for a, b in zip(edges[:-1], edges[1:], strict=True))
    else:
        period = 1.0 / scenario.control.rate_hz
        last = math.floor(horizon / period + 1e-9)      # the last sample before the horizon
        if last * period >= horizon:
            last -= 1
        count = (last * max(1, math.ceil(period / step - 1e-9)) + len(switches)
                 + max(1, math.ceil((horizon - last * period) / step - 1e-9)))
    return count * refine


def available_memory() -> int | None:
    """Bytes this machine can still give without swapping (Linux: MemAvailable; else its
    free physical pages), None where it cannot say."""
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB" if n >= 1e8 else f"{n / 1e6:.3g} MB"


def check_budget(scenario, controller=None, *, refine: int = 1,
                 dt: float | None = None, record_every: int | None = None,
                 record: bool = True, memory: bool = True,
                 every_key: str = "sim.record_every") -> Budget:
    """The steps, record and memory of one run, checked before anything is allocated: a
    one-line ``ConfigError`` names what to change when the grid has more than
    ``MAX_STEPS`` steps (the step, the breakpoints and the sample instants all count), or
    when the grid and the record (``record=False``: the grid alone) need more than
    ``MEMORY_SHARE`` of the memory this machine has available (``memory=False``: steps
    only, the same on every machine). ``every_key`` is what the message calls
    ``record_every`` (the scenario's ``sim.record_every`` by default)."""
    step = dt or scenario.sim.dt
    # at least horizon / step steps: counted exactly only below the cap (a float above it)
    steps = scenario.sim.horizon / step * refine
    steps = grid_steps(scenario, step, refine) if steps <= MAX_STEPS else steps
    if steps > MAX_STEPS:
        how = "sim.horizon / sim.dt" if dt is None else "sim.horizon / dt"
        pair = f"{scenario.sim.horizon:g} s in steps of {step:g} s"
        if refine > 1:
            pair += f" divided by {refine}"
        if scenario.control.rate_hz is not None:
            pair += f" (and samples at {scenario.control.rate_hz:g} Hz)"
        raise ConfigError(f"{how}: {pair} is {steps:.3g} steps, more than the {MAX_STEPS:.0e} "
                          "one run may take; shorten sim.horizon or lengthen sim.dt")
    every = record_every or scenario.sim.record_every * refine
    n = len(scenario.initial.q)
    records = -(-steps // every) if record else 0
    values = columns = 0
    if record:
        law = resolve(controller if controller is not None
                      else scenario.control.controller, scenario).controller
        p = access.parameter_count(scenario.models()[1]) if law.uses_parameters else None
        k, m = len(law.signals), law.state_size(n, p)
        values = record_layout(n, k, m)[2]
        columns = values + 2 * n + 8           # t, x1, x2 and the L2 series beside it
    samples = steps if scenario.control.rate_hz is not None else 0
    grid = steps * GRID_BYTES + samples * 16 * n       # + the measurement noise
    # the record, the metrics' arrays (about as big) and the columns written (measured:
    # a run's peak is 0.9 of this for the paper's and the planar arm's laws)
    per_record = 8 * (2 * values + columns)
    need = grid + records * per_record
    budget = Budget(steps=steps, records=records, values=values, columns=columns,
                    memory=need, output=records * columns * 8)
    free = available_memory() if memory else None
    if free is None or need <= MEMORY_SHARE * free:
        return budget
    spare = MEMORY_SHARE * free
    head = (f"{every_key}: {steps:.3g} steps recording {records:.3g} instants of {values} "
            f"values ({every_key} = {every}) need about {_gb(need)}, more than this machine "
            f"can spare ({_gb(spare)}, half of the {_gb(free)} available)")
    if grid < spare:
        fit = math.ceil(steps / ((spare - grid) / per_record))
        raise ConfigError(f"{head}; set {every_key} = {fit} or more, or shorten sim.horizon")
    raise ConfigError(f"{head}; the grid alone takes {_gb(grid)}: shorten sim.horizon or "
                      "lengthen sim.dt")
