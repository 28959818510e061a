"""Where a lock-step batch spends its step: each part of the batch engine's step timed on
its own, per lane and step, beside the whole step, on the paper's Monte Carlo.

    PYTHONPATH=src python benchmarks/bench_batch_parts.py [--batch 32] [--start 2000]
        [--steps 2000] [--repeats 5]

A batch of ``--batch`` drawn runs of the paper scenario (ftnhc-ppc, the two-link arm) is
advanced to step ``--start`` (0.2 s: before T_s; 20000 for 2 s, after it), then each part of
``kernels.batch_loop.advance`` is called on its own for ``--steps`` steps, compiled loops
around the engine's own compiled parts: the time signals (``time_lanes``), the four RK4
stages (``stage_lanes``: the law and the dynamics of every lane), the record row, the RK4
update and the metrics' commit; and the whole step (``advance``) over the same steps.
Medians of ``--repeats``, in turns. The parts run on the state they find, so their sum
is close to the step, not equal to it (the step also counts the lanes that run). The
engines are compiled before anything is timed; the machine's load is printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from numba import njit

from manipctl import engine
from manipctl.kernels import batch_loop
from manipctl.simulation import batch
from manipctl.simulation.inputs import inputs_for
from manipctl.studies import builders


def drivers(module):
    """A compiled loop over steps [k0, k1) around each part of the engine ``module``."""
    time_lanes, stage_lanes = module.time_lanes, module.stage_lanes
    record_lanes = module.record_lanes
    update, commit = batch_loop.update_lanes, batch_loop.commit_lanes

    @njit
    def signals(plants, ctrl, sig, sched, carry, rec, work, k0, k1, n):
        for k in range(k0, k1):
            time_lanes(sig, sched, carry.fcarry, work, k)

    @njit
    def stages(plants, ctrl, sig, sched, carry, rec, work, k0, k1, n):
        for k in range(k0, k1):
            for st in range(4):
                stage_lanes(plants, ctrl, sched, carry, work, k, st, True)

    @njit
    def record(plants, ctrl, sig, sched, carry, rec, work, k0, k1, n):
        for k in range(k0, k1):
            record_lanes(plants, sched, carry, rec, work, k)

    @njit
    def rk4_update(plants, ctrl, sig, sched, carry, rec, work, k0, k1, n):
        for k in range(k0, k1):
            update(sched, carry, work, k)

    @njit
    def metrics(plants, ctrl, sig, sched, carry, rec, work, k0, k1, n):
        for k in range(k0, k1):
            commit(sched, carry, rec, k, n)

    return {"time signals": signals, "4 RK4 stages": stages, "record row": record,
            "RK4 update": rk4_update, "metrics commit": metrics}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=batch.DEFAULT_LANES)
    ap.add_argument("--start", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    lanes = batch.width_for(args.batch)
    spec = builders.montecarlo("paper", (), runs=lanes, seed=0)
    inputs = [inputs_for(spec.build(k)[0], None, record_every=20) for k in range(lanes)]
    first = inputs[0]
    eng = engine.batch_engine(first.controller, first.actual.kind, first.actual.dof,
                              first.sample_period > 0.0, lanes)
    runs = batch.Batch(eng, inputs, 20)
    runs.run()                                 # compiled, and every lane checked once
    runs = batch.Batch(eng, inputs, 20)
    k0, k1 = args.start, args.start + args.steps
    runs.advance(0, k0)
    bundles = runs.bundles()
    n = first.actual.dof
    parts = {name: (lambda f=f: f(*bundles, k0, k1, n))
             for name, f in drivers(eng.module).items()}
    parts["the whole step"] = lambda: runs.advance(k0, k1)
    for f in parts.values():
        f()
    times: dict[str, list[float]] = {name: [] for name in parts}
    for _ in range(args.repeats):
        for name, f in parts.items():
            start = time.perf_counter()
            f()
            times[name].append(time.perf_counter() - start)
    per = lanes * args.steps
    whole = statistics.median(times["the whole step"])
    print(f"{lanes} lanes of the paper's Monte Carlo, steps {k0}-{k1} "
          f"(t = {k0 * 1e-4:g}-{k1 * 1e-4:g} s), medians of {args.repeats} in turns:")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"  {name:15s} {m / per * 1e9:7.1f} ns a lane-step ({m / whole:4.0%} of the "
              f"step; {m / args.steps * 1e6:6.2f} us a step of {lanes} lanes)")
    setup(eng, inputs, lanes, args.repeats)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


def setup(eng, inputs, lanes: int, repeats: int) -> None:
    """A batch's construction: its lanes' arrays laid out for the engine (the grids, step
    flags and record: 75 MB for 32 lanes of the paper), per run."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        batch.Batch(eng, inputs, 20)
        times.append(time.perf_counter() - start)
    print(f"building a batch of {lanes} lanes: {statistics.median(times) / lanes * 1e3:.2f} "
          f"ms a run (median of {repeats})")


if __name__ == "__main__":
    main()
