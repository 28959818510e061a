"""What a large trajectory table costs each run of a study, in one process.

    python benchmarks/bench_table_runs.py [--mb 150] [--runs 8]

Writes a CSV of about ``--mb`` MB (t, q_1, q_2 of the two-link arm, ``bench_tables``'s
path), loads it once as a Monte Carlo study's spec, then times per run (medians over
``--runs`` runs, after one untimed run) what a worker does for each run:

- build: ``spec.build(run)``, a new scenario drawn from the spec and validated;
- prepare: ``prepare(scenario)``, the kernel's inputs (the signal tables among them);
- simulate: the whole run (``simulate``: its preparation, the compiled loop, the result);
- store: what storing the run reads of the store's meta (its study id).

Two paths side by side where they differ:

- the signal tables: shared (now, one array for every run of the process) against a copy
  made for each caller (before: ``Scenario.signal_tables`` returned copies; the copy is
  made here by wrapping it, so both paths run the same code otherwise);
- the store: the study id read alone (now, ``Store.study``) against the whole meta parsed,
  the spec with its base64 table included (before).

Also the peak resident memory after each path (``ru_maxrss``: it only grows, so the shared
path runs first). The numba cache is the caller's; compile time is not in any number. The
machine is whatever runs it: on the shared 2-core machine the numbers are those of a
loaded one.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_tables import SCENARIO, write_table  # noqa: E402

from manipctl import simulate  # noqa: E402
from manipctl.scenario import scenario  # noqa: E402
from manipctl.simulation import prepare  # noqa: E402
from manipctl.studies import builders, store  # noqa: E402


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def per_run(spec, runs: int) -> dict[str, float]:
    """Median seconds of each phase over ``runs`` runs (after an untimed first)."""
    times: dict[str, list[float]] = {"build": [], "prepare": [], "simulate": []}
    for run in range(runs + 1):
        start = time.perf_counter()
        sc, _, _ = spec.build(run % spec.n_runs)
        built = time.perf_counter()
        prepare(sc)
        prepared = time.perf_counter()
        simulate(sc, record_every=spec.record_every)
        done = time.perf_counter()
        if run:
            times["build"].append(built - start)
            times["prepare"].append(prepared - built)
            times["simulate"].append(done - prepared)
    return {key: statistics.median(v) for key, v in times.items()}


def store_reads(spec, folder: Path, runs: int) -> tuple[float, float]:
    """Median seconds of reading the study id the two ways, from a store holding the
    spec as a study's does."""
    with store.Store(folder / "results.sqlite", create=True) as db:
        db.set_meta(study="bench", kind=spec.kind, spec=spec.to_json())
        alone, whole = [], []
        for _ in range(runs):
            start = time.perf_counter()
            assert db.study == "bench"
            middle = time.perf_counter()
            assert db.meta()["study"] == "bench"
            whole.append(time.perf_counter() - middle)
            alone.append(middle - start)
    return statistics.median(alone), statistics.median(whole)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mb", type=float, default=150.0)
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--horizon", type=float, default=2.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-table-runs-") as tmp:
        tmp = Path(tmp)
        csv = tmp / "table.csv"
        rows = write_table(csv, args.mb, args.horizon)
        (tmp / "s.toml").write_text(SCENARIO.format(file=csv.name, horizon=args.horizon))
        print(f"{platform.node()}, {os.cpu_count()} cores, load average "
              f"{os.getloadavg()[0]:.1f} (shared: the numbers are those of a loaded machine "
              f"unless it was quiet), Python {platform.python_version()}")
        start = time.perf_counter()
        spec = builders.montecarlo(str(tmp / "s.toml"), runs=args.runs + 1)
        print(f"table: {csv.stat().st_size / 1e6:.1f} MB CSV, {rows} rows, read and its "
              f"kernel table made in {time.perf_counter() - start:.1f} s; horizon "
              f"{args.horizon:g} s, dt 1e-3; medians of {args.runs} runs")
        shared = per_run(spec, args.runs)
        shared_peak = peak_mb()
        real = scenario.Scenario.signal_tables
        scenario.Scenario.signal_tables = lambda self, n: {
            key: table.copy() for key, table in real(self, n).items()}
        try:
            copied = per_run(spec, args.runs)
        finally:
            scenario.Scenario.signal_tables = real
        copied_peak = peak_mb()
        alone, whole = store_reads(spec, tmp, args.runs)
    size = spec.build(0)[0].signal_tables(2)["reference"].nbytes / 1e6
    print(f"kernel signal table of the reference: {size:.0f} MB")
    print(f"{'per run (s)':<22}{'shared (now)':>14}{'copied (before)':>17}{'ratio':>8}")
    for key in ("build", "prepare", "simulate"):
        print(f"{key:<22}{shared[key]:>14.4f}{copied[key]:>17.4f}"
              f"{copied[key] / max(shared[key], 1e-9):>8.1f}")
    print(f"{'store: study id':<22}{alone:>14.4f}{whole:>17.4f}"
          f"{whole / max(alone, 1e-9):>8.0f}")
    print(f"peak resident memory: {shared_peak:.0f} MB after the shared runs, "
          f"{copied_peak:.0f} MB after the copied ones")


if __name__ == "__main__":
    main()
