"""A large Monte Carlo study's time and peak memory: memory for its lanes, not its records.

    PYTHONPATH=src python benchmarks/bench_montecarlo_memory.py --runs 100000 [--batch 32]
        [--jobs 2] [--horizon 10] [--sizes 0.25,1]

Runs ``study montecarlo paper`` (ftnhc-ppc, the letter's scenario) through ``study.run``
with the lock-step batch engine, each size in a fresh process, and prints, per size: the
wall time, runs/s, the peak resident memory of the study's own process, of its largest
worker and of all its workers together (psutil, sampled), and the store's size. The
metrics are counted at every step by the loop (``kernels.online``): a run keeps only its
decimated record while it runs, so the peak memory stays that of the lanes in flight as
the number of runs grows (the printed sizes show it: a fraction of ``--runs`` and all of
them). The engines are compiled before
anything is timed. The machine's load is printed: other processes change every number.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


class Peaks(threading.Thread):
    """The peak resident memory of this process's workers (every process below it, read
    every 0.2 s with psutil: a study's workers are not its direct children), and of their
    sum."""

    def __init__(self):
        super().__init__(daemon=True)
        self.worker = self.total = 0
        self.done = threading.Event()

    def run(self) -> None:
        import psutil

        me = psutil.Process()
        while not self.done.wait(0.2):
            sizes = []
            for p in me.children(recursive=True):
                try:
                    sizes.append(p.memory_info().rss)
                except psutil.Error:             # it ended between the listing and the read
                    pass
            self.worker = max(self.worker, max(sizes, default=0))
            self.total = max(self.total, sum(sizes))


def one(runs: int, batch: int, jobs: int, horizon: float, out: Path) -> dict:
    """One study of ``runs`` runs in this process (called in a child of ``main``)."""
    from manipctl.studies import builders, study

    spec = builders.montecarlo("paper", [f"sim.horizon={horizon}"], runs=runs, seed=0)
    spec = dataclasses.replace(spec, batch=batch)
    peaks = Peaks()
    peaks.start()
    start = time.perf_counter()
    directory, _ = study.run(spec, out, jobs=jobs, figures=False)
    wall = time.perf_counter() - start
    peaks.done.set()
    peaks.join()
    mib = 2**20
    store = sum(p.stat().st_size for p in Path(directory).rglob("*") if p.is_file())
    return {"runs": runs, "wall_s": wall,
            "peak_rss_main_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "peak_rss_worker_mib": peaks.worker / mib,
            "peak_rss_workers_mib": peaks.total / mib, "store_mib": store / mib}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100_000)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--horizon", type=float, default=10.0)
    ap.add_argument("--sizes", default="0.25,1",
                    help="fractions of --runs to measure, each in a fresh process")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(one(args.runs, args.batch, args.jobs, args.horizon, Path(args.out))))
        return
    from manipctl.simulation import batch
    from manipctl.studies import builders

    warm = builders.montecarlo("paper", [f"sim.horizon={args.horizon}"], runs=1, seed=0)
    batch.simulate_many([warm.build(0)[0]], lanes=args.batch)        # compiled, cached
    print(f"load before: {load()}  (batch {args.batch}, jobs {args.jobs}, "
          f"horizon {args.horizon:g} s)")
    print(f"{'runs':>8} {'wall s':>8} {'runs/s':>7} {'main MiB':>9} {'worker MiB':>11} "
          f"{'all workers':>12} {'store MiB':>10}")
    for fraction in (float(f) for f in args.sizes.split(",")):
        runs = max(1, round(fraction * args.runs))
        with tempfile.TemporaryDirectory() as tmp:
            line = subprocess.run(
                [sys.executable, __file__, "--child", "--runs", str(runs), "--batch",
                 str(args.batch), "--jobs", str(args.jobs), "--horizon", str(args.horizon),
                 "--out", str(Path(tmp) / "mc")], check=True, capture_output=True,
                text=True).stdout.strip().splitlines()[-1]
        got = json.loads(line)
        print(f"{got['runs']:>8} {got['wall_s']:>8.1f} {got['runs'] / got['wall_s']:>7.1f} "
              f"{got['peak_rss_main_mib']:>9.0f} {got['peak_rss_worker_mib']:>11.0f} "
              f"{got['peak_rss_workers_mib']:>12.0f} {got['store_mib']:>10.1f}")
    print(f"load after: {load()}")


if __name__ == "__main__":
    main()
