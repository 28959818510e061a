"""Monte Carlo throughput: N runs of the paper scenario (10 s, ftnhc-ppc), serially and on
local processes, measured side by side in one invocation.

    PYTHONPATH=src python benchmarks/bench_montecarlo.py --runs 1000 [--repeats 1]

Prints the wall time and runs/s of each mode (median over repeats), the processes/serial
speed-up, and the per-run overhead beyond the compiled kernel (build the drawn scenario,
metrics, trajectory, store). The kernels are compiled (and cached) before timing.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import manipctl
from manipctl.studies import builders, study


def once(spec, jobs, root: Path, tag: str) -> tuple[float, object]:
    out = root / f"{tag}-{time.perf_counter_ns()}"
    start = time.perf_counter()
    study.run(spec, out, jobs=jobs, figures=False)
    return time.perf_counter() - start, manipctl.load_study(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")
    ap.add_argument("--skip-serial", action="store_true")
    ap.add_argument("--record-every", type=int, default=20)
    ap.add_argument("--keep", default=None, help="copy the last processes store here")
    args = ap.parse_args()
    spec = builders.montecarlo("paper", (), runs=args.runs, seed=0,
                               record_every=args.record_every)
    warm = builders.montecarlo("paper", ["sim.horizon=0.2"], runs=1, seed=0)
    from manipctl.studies.executor import default_jobs

    jobs = args.jobs or default_jobs()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        once(warm, 1, root, "warm")                       # compile / load the kernel cache
        modes = [("processes", jobs)] + ([] if args.skip_serial else [("serial", 1)])
        times: dict[str, list[float]] = {m: [] for m, _ in modes}
        frames = {}
        for _ in range(args.repeats):
            for mode, j in modes:
                wall, frames[mode] = once(spec, j, root, mode)
                times[mode].append(wall)
        print(f"{args.runs} Monte Carlo runs of the paper scenario (10 s, dt 1e-4, ftnhc-ppc),"
              f" record_every {args.record_every}, {args.repeats} repeat(s)")
        for mode, j in modes:
            med = statistics.median(times[mode])
            print(f"  {mode:9s} ({j} worker{'s' if j > 1 else ''}): {med:8.2f} s  "
                  f"{args.runs / med:7.2f} runs/s")
        if "serial" in times:
            ratio = statistics.median(times["serial"]) / statistics.median(times["processes"])
            print(f"  speed-up processes / serial: {ratio:.2f}x")
        df = frames["serial" if "serial" in frames else "processes"]
        kernel = df["kernel_s"].median()
        total = df["wall_s"].median()
        print(f"  per run (median): {total * 1e3:.1f} ms, of which kernel {kernel * 1e3:.1f} ms, "
              f"overhead {(total - kernel) * 1e3:.1f} ms")
        print(f"  funnel kept: {df['funnel_kept'].mean():.1%} of the runs")
        if args.keep:
            import shutil

            last = sorted(root.glob("processes-*"))[-1]
            shutil.copytree(last, args.keep, dirs_exist_ok=True)


if __name__ == "__main__":
    main()
