"""Wall time of `manipctl compare paper` (seven controllers + the gamma study + the report),
split into its phases; run twice so that the second run has the compiled code cached.

    PYTHONPATH=src python benchmarks/compare_wall_time.py [--models printed,lagrange]
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

from manipctl import io
from manipctl.comparison.compare import run_study, write_study
from manipctl.reports import build as report
from manipctl.scenario import load


def once(models) -> dict:
    start = time.perf_counter()
    studies = [run_study(load("paper", [f'plant.model="{m}"'])) for m in models]
    simulated = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, io.staged_directory(Path(tmp) / "out") as st:
        paths = {s.model: write_study(st / s.model, s) for s in studies}
        report.write(st, studies, paths, {s.model: f"{s.model}/" for s in studies})
    end = time.perf_counter()
    out = {"simulate": simulated - start, "figures+report": end - simulated,
           "total": end - start}
    for s in studies:
        for k, v in s.seconds.items():
            out[f"{s.model}:{k}"] = v
    return out


def main(argv):
    models = argv[argv.index("--models") + 1].split(",") if "--models" in argv else ["printed"]
    runs = [once(models) for _ in range(3)]
    print(f"compare on {models} (3 runs; the first may include compilation)")
    for key in runs[0]:
        vals = [r[key] for r in runs]
        print(f"  {key:28s} first {vals[0]:7.2f} s   median {statistics.median(vals):7.2f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
