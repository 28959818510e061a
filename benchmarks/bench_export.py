"""The cost of one step of an exported law (``manipctl export``), called from C, beside the
same sample through ``manipctl.policy`` from Python; the two-link arm and the Panda.

    python benchmarks/bench_export.py [--calls 20000] [--turns 5] [--arms paper,panda]

For each arm (the scenario's law, its state integrated at 1 kHz) the library is exported
into a temporary folder and a C program compiled with ``cc -O2`` against it times
``<prefix>_step`` with ``clock_gettime(CLOCK_MONOTONIC)`` around each call: ``--turns``
blocks of ``--calls`` calls, after 1000 warm-up calls, at the times and the initial state
``benchmarks/bench_policy.py`` uses (inside the funnel). The policy's call from Python is
timed in turns with it (perf_counter_ns around each call). Per call: median and p99 over
all calls, and the ratio of the medians. The issue's budget for the C call: 5 us.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

import manipctl
from manipctl.export import export_law

sys.path.insert(0, str(Path(__file__).parent))
from bench_policy import timed  # noqa: E402 - the sibling benchmark's timer

TIMER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "HEADER"
#define N PREFIX_DOF
int main(int argc, char **argv) {
    long calls = atol(argv[1]), i;
    double q[N], dq[N], tau[N];
    double *ns = malloc(sizeof(double) * calls);
    prefix *law = prefix_create();
    struct timespec a, b;
    for (i = 0; i < N; i++) { q[i] = atof(argv[2 + i]); dq[i] = atof(argv[2 + N + i]); }
    for (i = 0; i < 1000; i++)
        if (prefix_step(law, 1e-4 * (i % 500), q, dq, tau) != 0) return 1;
    prefix_reset(law);
    for (i = 0; i < calls; i++) {
        double t = 1e-4 * (i % 500);
        clock_gettime(CLOCK_MONOTONIC, &a);
        int code = prefix_step(law, t, q, dq, tau);
        clock_gettime(CLOCK_MONOTONIC, &b);
        if (code != 0) return 2;
        ns[i] = (b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec);
    }
    fwrite(ns, sizeof(double), calls, stdout);
    prefix_destroy(law);
    return 0;
}
"""


def c_timer(done, where: Path) -> Path:
    source = (TIMER.replace("HEADER", done.header.name).replace("PREFIX", done.prefix.upper())
              .replace("prefix", done.prefix))
    (where / "timer.c").write_text(source)
    exe = where / "timer"
    subprocess.run(done.host_command(where / "timer.c", exe), check=True)
    return exe


def c_calls(exe: Path, q, dq, calls: int) -> np.ndarray:
    args = [str(exe), str(calls), *(repr(float(x)) for x in (*q, *dq))]
    out = subprocess.run(args, check=True, capture_output=True).stdout
    return np.frombuffer(out, dtype=np.float64) / 1e3


def python_calls(policy, q, dq, calls: int) -> np.ndarray:
    policy.reset()
    return timed(policy, q, dq, calls)          # bench_policy's, at the same times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--turns", type=int, default=5)
    ap.add_argument("--arms", default="paper,panda")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load "
          f"average {load:.2f} at the start; {args.turns} turns of {args.calls} calls, per "
          "call (us)")
    print(f"{'arm':8s} {'way':32s} {'median':>8s} {'p99':>8s}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.arms.split(","):
            scenario = manipctl.load_scenario(name, ["control.rate_hz=1000"])
            where = Path(tmp) / name
            where.mkdir()
            done = export_law(scenario, out=where / "lib")
            exe = c_timer(done, where)
            policy = manipctl.policy(scenario)
            q = np.array(scenario.initial.q, float)
            dq = np.array(scenario.initial.dq, float)
            ways = {"C: <prefix>_step": lambda q=q, dq=dq, exe=exe: c_calls(exe, q, dq,
                                                                             args.calls),
                    "Python: policy(t, q, dq)": lambda q=q, dq=dq, policy=policy:
                    python_calls(policy, q, dq, args.calls)}
            python_calls(policy, q, dq, 100)
            samples = {key: [] for key in ways}
            for _ in range(args.turns):
                for key, fn in ways.items():
                    samples[key].append(fn())
            medians = {}
            for key, values in samples.items():
                values = np.concatenate(values)
                medians[key] = float(np.median(values))
                print(f"{name:8s} {key:32s} {medians[key]:8.3f} "
                      f"{np.percentile(values, 99):8.3f}")
            c, py = medians.values()
            print(f"{name:8s} {'ratio Python / C':32s} {py / c:8.1f}")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
