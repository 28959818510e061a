"""A large Monte Carlo study's time and peak memory: memory for its lanes, not its records.

    PYTHONPATH=src python benchmarks/bench_montecarlo_memory.py --runs 100000 [--batch 32]
        [--jobs 2] [--horizon 10] [--sizes 0.25,1]

Runs ``study montecarlo paper`` (ftnhc-ppc, the letter's scenario) through ``study.run``
with the lock-step batch engine, each size in a fresh process, and prints, per size: the
wall time, runs/s, the peak resident memory of the study's own process and of its largest
worker (``ru_maxrss``), and the store's size. The metrics are counted at every step by the
loop (``kernels.online``): a run keeps only its decimated record while it runs, so the
peak memory stays that of the lanes in flight as the number of runs grows (the printed
sizes show it: a fraction of ``--runs`` and all of them). The engines are compiled before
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
import time
from pathlib import Path


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def one(runs: int, batch: int, jobs: int, horizon: float, out: Path) -> dict:
    """One study of ``runs`` runs in this process (called in a child of ``main``)."""
    from manipctl.studies import builders, study

    spec = builders.montecarlo("paper", [f"sim.horizon={horizon}"], runs=runs, seed=0)
    spec = dataclasses.replace(spec, batch=batch)
    start = time.perf_counter()
    directory, _ = study.run(spec, out, jobs=jobs, figures=False)
    wall = time.perf_counter() - start
    kib = 1024
    store = sum(p.stat().st_size for p in Path(directory).rglob("*") if p.is_file())
    return {"runs": runs, "wall_s": wall,
            "peak_rss_main_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / kib,
            "peak_rss_worker_mib":
                resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / kib,
            "store_mib": store / 2**20}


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
    print(f"{'runs':>8} {'wall s':>9} {'runs/s':>8} {'main MiB':>9} {'worker MiB':>11} "
          f"{'store MiB':>10}")
    for fraction in (float(f) for f in args.sizes.split(",")):
        runs = max(1, round(fraction * args.runs))
        with tempfile.TemporaryDirectory() as tmp:
            line = subprocess.run(
                [sys.executable, __file__, "--child", "--runs", str(runs), "--batch",
                 str(args.batch), "--jobs", str(args.jobs), "--horizon", str(args.horizon),
                 "--out", str(Path(tmp) / "mc")], check=True, capture_output=True,
                text=True).stdout.strip().splitlines()[-1]
        got = json.loads(line)
        print(f"{got['runs']:>8} {got['wall_s']:>9.1f} {got['runs'] / got['wall_s']:>8.1f} "
              f"{got['peak_rss_main_mib']:>9.0f} {got['peak_rss_worker_mib']:>11.0f} "
              f"{got['store_mib']:>10.1f}")
    print(f"load after: {load()}")


if __name__ == "__main__":
    main()
