"""This checkout's compiled loop against an earlier revision's, timed in turns in one process.

    python benchmarks/bench_revisions.py --baseline REV [--scenario paper] [-c ctc]

The package of git revision REV is extracted under the name ``manipctl_base`` (its imports
are relative, its absolute references rewritten) into ``<cache>/baselines/REV`` (so its
kernels compile once, into their own cache, and later invocations reuse them), both are
warmed up, and the same
scenario is simulated by each in turns (A B A B ...), so that a slow spell of the machine
hits both alike. Printed: the median ``wall_time`` of the loop (the result's
``sim_wall_time_s``) and of the whole ``simulate`` call for each, their ratio, and the
largest difference between the two trajectories (the redesign must not change them).
"""

from __future__ import annotations

import argparse
import importlib
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from io import BytesIO
from pathlib import Path

import numpy as np

import manipctl
from manipctl.cache import cache_dir

ROOT = Path(__file__).resolve().parents[1]


def extract(rev: str, into: Path) -> None:
    """The package of ``rev`` as ``manipctl_base`` under ``into``."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src/manipctl"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(into, filter="data")
    package = into / "manipctl_base"
    (into / "src" / "manipctl").rename(package)
    for path in package.rglob("*.py"):
        text = path.read_text()
        new = re.sub(r"\bfrom manipctl\.", "from manipctl_base.", text)
        new = re.sub(r"\bimport manipctl\.", "import manipctl_base.", new)
        new = new.replace('resources.files("manipctl")', 'resources.files("manipctl_base")')
        if new != text:
            path.write_text(new)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, help="git revision to compare with")
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("-c", "--controller", default=None)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--repeats", type=int, default=21)
    args = ap.parse_args()

    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.baseline],
                         check=True, capture_output=True, text=True).stdout.strip()
    home = cache_dir() / "baselines" / rev
    if not (home / "manipctl_base").is_dir():
        with tempfile.TemporaryDirectory(prefix=f"baseline-{rev}-") as tmp:
            extract(rev, Path(tmp))
            home.parent.mkdir(parents=True, exist_ok=True)
            shutil.move(str(Path(tmp) / "manipctl_base"), str(home / "manipctl_base"))
    sys.path.insert(0, str(home))
    base = importlib.import_module("manipctl_base")
    runs = []
    for pkg in (base, manipctl):
        sc = pkg.load_scenario(args.scenario, args.overrides)
        start = time.perf_counter()
        first = pkg.simulate(sc, args.controller)          # compiles or loads the kernel
        print(f"{pkg.__name__}: first call {time.perf_counter() - start:.1f} s", flush=True)
        runs.append((pkg, sc, first))
    difference = float(np.max(np.abs(runs[0][2].q - runs[1][2].q)))
    loops = [[] for _ in runs]
    calls = [[] for _ in runs]
    for _ in range(args.repeats):
        for (pkg, sc, _), loop, call in zip(runs, loops, calls, strict=True):
            start = time.perf_counter()
            result = pkg.simulate(sc, args.controller)
            call.append(time.perf_counter() - start)
            loop.append(result.wall_time)
    med = [statistics.median(x) for x in loops]
    medc = [statistics.median(x) for x in calls]
    print(f"machine: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}, numpy {np.__version__}")
    print(f"scenario {args.scenario} {' '.join(args.overrides)}, controller "
          f"{args.controller or runs[1][1].control.controller}, {runs[1][2].steps} steps; "
          f"medians of {args.repeats} runs in turns")
    print(f"baseline {args.baseline:>10}: loop {med[0] * 1e3:7.1f} ms, simulate "
          f"{medc[0] * 1e3:7.1f} ms")
    print(f"this checkout     : loop {med[1] * 1e3:7.1f} ms, simulate {medc[1] * 1e3:7.1f} ms")
    print(f"this / baseline   : loop {med[1] / med[0]:.3f}x, simulate {medc[1] / medc[0]:.3f}x")
    print(f"max |q_this - q_baseline| = {difference:.1e} rad")


if __name__ == "__main__":
    main()
