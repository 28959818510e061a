"""Wall time of the commands whose times the README quotes, each in a fresh process, as a
user runs them (compiled kernels cached on disk by a first, untimed run):

    python benchmarks/bench_cli.py [--repeats 3]

- ``manipctl run paper``: one closed loop, metrics, 10 figures, the run directory;
- ``manipctl compare paper --models printed,lagrange --check-convergence``: 10 laws on both
  models, their robustness studies (1 kHz sampling, 100 Monte Carlo draws each, the letter's
  law's sampling ladder, a-priori settings and 40 s runs), the gamma study, the step-halving
  checks and the report (the command that made docs/comparison; issue 11's budget: 120 s);
- ``manipctl tune paper --jobs 2``: every law (the letter's included) searched by Optuna, 200
  evaluations each (issue 20's budget: 5 minutes).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = {
    "manipctl run paper": ["run", "paper"],
    "manipctl compare paper (2 models, convergence)": [
        "compare", "paper", "--models", "printed,lagrange", "--check-convergence"],
    "manipctl tune paper (every law)": ["tune", "paper", "--jobs", "2"],   # --out: its JSON
}


def timed(args, out: Path) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "manipctl", *args, "--out", str(out)], check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for k, (label, command) in enumerate(COMMANDS.items()):
            timed(command, Path(tmp) / f"warm{k}")              # compile or load the cache
            times = [timed(command, Path(tmp) / f"{k}-{i}") for i in range(args.repeats)]
            shown = ", ".join(f"{t:.2f}" for t in times)
            print(f"{label:48s}: median {statistics.median(times):6.2f} s  ({shown} s)")


if __name__ == "__main__":
    main()
