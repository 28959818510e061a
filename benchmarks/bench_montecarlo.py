"""Monte Carlo throughput: N runs of the paper scenario (10 s, ftnhc-ppc), one run at a time
and in lock-step batches (``--batch``), measured side by side in one invocation, in turns.

    PYTHONPATH=src python benchmarks/bench_montecarlo.py --runs 1000 [--repeats 3]
        [--batch 32] [--jobs 2] [--serial] [--per-core-repeats 5]

1. The whole study (``study.run``: build each drawn scenario, simulate, metrics, envelope,
   store), per-run and batched, on ``--jobs`` processes (and serially with ``--serial``):
   the median wall time and runs/s of each, and the ratio.
2. Per core (one process, no study around it): the closed loop of one run
   (``SimulationResult.wall_time`` of ``simulate``) against the loop of a batch of
   ``--batch`` runs (``simulate_many``'s loop time over the runs), medians in turns: the
   throughput per core of the batch kernel against the single-run kernel.

The engines are compiled (and cached) before anything is timed. The machine's load is
printed before and after: other processes on the machine change every number, the ratios
less.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import manipctl
from manipctl.engine.vectorize import register_doubles
from manipctl.simulation import batch
from manipctl.studies import builders, study

#: the per-core speed-up the batch engine is held to, by doubles per vector register
TARGETS = {8: 4.0, 4: 2.5}


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def once(spec, jobs, root: Path, tag: str) -> tuple[float, object]:
    out = root / f"{tag}-{time.perf_counter_ns()}"
    start = time.perf_counter()
    study.run(spec, out, jobs=jobs, figures=False)
    return time.perf_counter() - start, manipctl.load_study(out)


def whole_study(args, root: Path) -> None:
    import dataclasses

    from manipctl.studies.executor import default_jobs

    per_run = builders.montecarlo("paper", (), runs=args.runs, seed=0,
                                  record_every=args.record_every)
    batched = dataclasses.replace(per_run, batch=args.batch)
    jobs = args.jobs or default_jobs()
    modes = [("per-run", per_run, jobs), ("batch", batched, jobs)]
    if args.serial:
        modes += [("per-run", per_run, 1), ("batch", batched, 1)]
    times: dict[tuple, list[float]] = {(m, j): [] for m, _, j in modes}
    frames = {}
    for _ in range(args.repeats):
        for mode, spec, j in modes:
            wall, frames[mode, j] = once(spec, j, root, f"{mode}-{j}")
            times[mode, j].append(wall)
    print(f"\n1. {args.runs} Monte Carlo runs of the paper scenario (10 s, dt 1e-4, "
          f"ftnhc-ppc), record_every {args.record_every}, batch {args.batch}, "
          f"medians of {args.repeats} in turns")
    for j in sorted({j for _, _, j in modes}, reverse=True):
        a, b = (statistics.median(times[m, j]) for m in ("per-run", "batch"))
        print(f"  {j} worker(s): per-run {a:7.2f} s ({args.runs / a:6.1f} runs/s)   "
              f"batch {b:7.2f} s ({args.runs / b:6.1f} runs/s)   per-run / batch "
              f"{a / b:.2f}x")
        for mode in ("per-run", "batch"):
            df = frames[mode, j]
            print(f"    {mode:7s} per run (median): {df['wall_s'].median() * 1e3:6.1f} ms, "
                  f"of which loop {df['kernel_s'].median() * 1e3:6.1f} ms; funnel kept "
                  f"{df['funnel_kept'].mean():.1%}")
        same = (frames["per-run", j]["status"] == frames["batch", j]["status"]).mean()
        print(f"    same status per run: {same:.1%}")


def per_core(args) -> None:
    spec = builders.montecarlo("paper", (), runs=args.batch, seed=0)
    scenarios = [spec.build(k)[0] for k in range(args.batch)]
    single, lanes = [], []
    for _ in range(args.per_core_repeats):
        single.append(manipctl.simulate(scenarios[0], record_every=args.record_every)
                      .wall_time)
        results = batch.simulate_many(scenarios, record_every=args.record_every,
                                      lanes=args.batch)
        lanes.append(sum(r.wall_time for r in results) / len(results))
    a, b = statistics.median(single), statistics.median(lanes)
    doubles, isa = register_doubles()
    target = TARGETS.get(doubles)
    verdict = (f"target at least {target}x for {doubles}-lane double vectors: "
               f"{'met' if a / b >= target else 'NOT met'}" if target else
               f"no target for {doubles}-lane double vectors")
    print(f"\n2. per core, the closed loop alone (medians of {args.per_core_repeats} in "
          f"turns): single-run kernel {a * 1e3:.1f} ms per run ({1 / a:.1f} runs/s); "
          f"batch of {args.batch} {b * 1e3:.1f} ms per run ({1 / b:.1f} runs/s): "
          f"{a / b:.2f}x\n   vector width: {doubles} doubles ({isa}); {verdict}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--batch", type=int, default=batch.DEFAULT_LANES)
    ap.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")
    ap.add_argument("--serial", action="store_true", help="also on one process")
    ap.add_argument("--record-every", type=int, default=20)
    ap.add_argument("--per-core-repeats", type=int, default=5)
    ap.add_argument("--skip-study", action="store_true")
    args = ap.parse_args()
    print(f"load average before: {load()} ({os.cpu_count()} cores)")
    warm = builders.montecarlo("paper", ["sim.horizon=0.2"], runs=1, seed=0)
    warm.compile_engines()
    import dataclasses

    dataclasses.replace(warm, batch=1).compile_engines()
    per_core(args)
    if not args.skip_study:
        with tempfile.TemporaryDirectory() as tmp:
            whole_study(args, Path(tmp))
    print(f"load average after: {load()}")


if __name__ == "__main__":
    main()
