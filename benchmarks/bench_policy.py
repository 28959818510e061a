"""The cost of one ``manipctl.policy`` call from Python, two-link arm and Panda.

    python benchmarks/bench_policy.py [--calls 20000] [--turns 5]

For each arm (the letter's law, its state integrated at 1 kHz) two ways of computing one
sample from Python are timed in turns, ``--turns`` blocks of ``--calls`` calls each,
alternating, after compilation; per call: median and p99 over all calls (perf_counter_ns
around each call):

1. ``policy(t, q, dq)``: one compiled call of the engine's ``policy_step`` (flat arrays),
   the argument checks and the returned copy included;
2. the same sample assembled from the engine's routines called one by one from Python
   with the kernels' namedtuple bundles (reference, funnel, nominal dynamics,
   ``law_routine``, the Euler step): what a policy without a dedicated entry would cost
   (numba unboxes every array of every bundle on each call).

The budget of the issue is 20 us per call (2 % of a 1 kHz period) on the 2-core machine.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

import manipctl
from manipctl import engine
from manipctl.kernels import bundles, funnel, signals
from manipctl.simulation import prepare


def assembled(scenario):
    """A sample of the letter's law from the separate routines (way 2)."""
    inputs = prepare(scenario)
    law = inputs.controller
    eng = engine.for_controller(law, inputs.actual)
    mod, kind = eng.module, np.int64(eng.kind_of(law))
    n, m = inputs.actual.dof, inputs.state_size
    nominal = inputs.nominal.bundle()
    ref, table, gains = inputs.signals["reference"], inputs.funnel, inputs.gains
    vec = np.zeros((8, n))
    h0, c0, scratch_m = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    state, ds = np.zeros(m), np.zeros(m)
    out = bundles.LawOutput(np.zeros(n), ds, np.zeros((len(law.signals), n)))
    scratch = bundles.Scratch(np.zeros((law.scratch, n)), scratch_m)
    period = 1.0 / scenario.control.rate_hz

    def step(t, q, dq):
        qr, vr, ar, rho, drho, b0, g0 = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], vec[6]
        signals.value_and_derivatives(ref, t, t, qr, vr, ar)
        funnel.rho_and_rate(table, t, rho, drho)
        mod.dynamics(nominal, q, dq, h0, b0)
        mod.law_routine(kind, gains, bundles.LawInput(t, q, dq, qr, vr, ar, rho, drho, h0,
                                                      b0, c0, g0), state, out, scratch)
        state[:] += period * ds
        return out.tau.copy()

    return step


def timed(fn, q, dq, calls: int) -> np.ndarray:
    out = np.empty(calls)
    clock = time.perf_counter_ns
    for i in range(calls):
        t = 1e-4 * (i % 500)              # inside the funnel at the initial state
        start = clock()
        fn(t, q, dq)
        out[i] = clock() - start
    return out / 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--turns", type=int, default=5)
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}; "
          f"{args.turns} turns of {args.calls} calls, per call (us)")
    print(f"{'arm':10s} {'way':34s} {'median':>8s} {'p99':>8s}")
    for name in ("paper", "panda"):
        scenario = manipctl.load_scenario(name, ["control.rate_hz=1000"])
        policy = manipctl.policy(scenario)
        ways = {"policy(t, q, dq): one policy_step": policy,
                "routines + namedtuple bundles": assembled(scenario)}
        q = np.array(scenario.initial.q, float)
        dq = np.array(scenario.initial.dq, float)
        for fn in ways.values():                     # compiled, loaded, warm
            timed(fn, q, dq, 100)
        samples = {key: [] for key in ways}
        for _ in range(args.turns):
            for key, fn in ways.items():
                policy.reset()
                samples[key].append(timed(fn, q, dq, args.calls))
        medians = {}
        for key, values in samples.items():
            values = np.concatenate(values)
            medians[key] = float(np.median(values))
            print(f"{name:10s} {key:34s} {medians[key]:8.2f} {np.percentile(values, 99):8.2f}")
        first, second = medians.values()
        print(f"{name:10s} {'ratio (2) / (1)':34s} {second / first:8.1f}")


if __name__ == "__main__":
    main()
