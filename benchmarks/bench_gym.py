"""The gymnasium environment's step time: the median of 10,000 ``env.step`` calls on the
two-link arm (the letter's scenario) at 1 kHz, in both action modes: the joint torque (the
letter's law, as a ``manipctl.policy``, choosing it outside the timed call) and a zero
residual on the base law ``ftnhc-ppc`` (the law sampled inside the step).

Then steps per second (environment steps, all copies counted), side by side: one
``TrackingEnv``, ``TrackingVectorEnv`` of N copies (one compiled call per step, on one
thread and on two, and with zero residuals on ``ftnhc-ppc``) and gymnasium's
``SyncVectorEnv`` over N ``TrackingEnv``; each the median of ``--blocks`` timed blocks of
``--vector-steps`` steps, zero torque (the arm falls out of its funnel in about 0.29 s:
the autoresets are in the timing), the machine's load average printed with them.

    python benchmarks/bench_gym.py [--steps 10000] [--copies 64] [--vector-steps 500]

The machine's load moves these numbers: run it on a quiet machine for figures to quote.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium
import numpy as np

import manipctl


def median_step_us(env, act, steps: int) -> tuple[float, float]:
    """(median, 90th percentile) of ``steps`` env.step calls in microseconds, resetting
    whenever an episode ends (the reset is not timed)."""
    obs, info = env.reset(seed=0)
    times = np.empty(steps)
    for k in range(steps):
        a = act(obs, info)
        start = time.perf_counter()
        obs, _, terminated, truncated, info = env.step(a)
        times[k] = time.perf_counter() - start
        if terminated or truncated:
            obs, info = env.reset()
    return float(np.median(times) * 1e6), float(np.percentile(times, 90) * 1e6)


def steps_per_second(env, copies: int, steps: int, blocks: int) -> float:
    """The median over ``blocks`` timed blocks of ``steps`` zero-torque steps of ``env``
    (``copies`` at once: a vector environment, which resets its copies itself; one: a
    single environment, reset in the block when its episode ends)."""
    shape = env.action_space.shape
    zero = np.zeros(shape)
    env.reset(seed=0)
    rates = []
    for _ in range(blocks + 1):                                     # the first: warm-up
        start = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(zero)
            if copies == 1 and (terminated or truncated):
                env.reset()
        rates.append(copies * steps / (time.perf_counter() - start))
    return float(np.median(rates[1:]))


def vector_table(scenario, copies: int, steps: int, blocks: int) -> None:
    from manipctl.envs import TrackingEnv, TrackingVectorEnv

    load = os.getloadavg()
    print(f"\nsteps/s, two-link arm at 1 kHz, zero torque, N = {copies}, median of {blocks} "
          f"blocks;\n{os.cpu_count()} CPUs, load average {load[0]:.1f} "
          f"({'loaded' if load[0] > 0.5 * os.cpu_count() else 'quiet'})")
    rows = [("TrackingEnv (one copy)", lambda: TrackingEnv(scenario), 1, steps * 10),
            (f"TrackingVectorEnv, N = {copies}, 1 thread",
             lambda: TrackingVectorEnv(copies, scenario), copies, steps),
            (f"TrackingVectorEnv, N = {copies}, 2 threads",
             lambda: TrackingVectorEnv(copies, scenario, threads=2), copies, steps),
            (f"TrackingVectorEnv, N = {copies}, residual on ftnhc-ppc",
             lambda: TrackingVectorEnv(copies, scenario, base_law="ftnhc-ppc"), copies, steps),
            (f"SyncVectorEnv of TrackingEnv, N = {copies}",
             lambda: gymnasium.vector.SyncVectorEnv([lambda: TrackingEnv(scenario)] * copies),
             copies, max(steps // 10, 10))]
    rates = {}
    for label, make, n, k in rows:
        rates[label] = steps_per_second(make(), n, k, blocks)
    base = rates[rows[-1][0]]
    for label, rate in rates.items():
        print(f"  {label:50s} {rate:>9,.0f} steps/s ({rate / base:5.1f} x SyncVectorEnv)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--copies", type=int, default=64)
    parser.add_argument("--vector-steps", type=int, default=500)
    parser.add_argument("--blocks", type=int, default=7)
    args = parser.parse_args()
    scenario = manipctl.load_scenario("paper", ["control.rate_hz=1000"])
    n = 2
    policy = manipctl.policy(scenario)
    torque = gymnasium.make("manipctl.envs:manipctl/Tracking-v0", scenario=scenario)
    residual = gymnasium.make("manipctl.envs:manipctl/Tracking-v0", scenario=scenario,
                              base_law="ftnhc-ppc")
    zero = np.zeros(n)
    for label, env, act in (
            ("torque action (policy outside)", torque,
             lambda obs, info: policy(info["t"], obs[:n], obs[n:2 * n])),
            ("residual on ftnhc-ppc (zero)", residual, lambda obs, info: zero)):
        median_step_us(env, act, 200)                               # warm up
        med, p90 = median_step_us(env, act, args.steps)
        print(f"{label:32s} env.step median {med:7.1f} us, p90 {p90:7.1f} us "
              f"({1e6 / med:,.0f} steps/s)")
    vector_table(scenario, args.copies, args.vector_steps, args.blocks)


if __name__ == "__main__":
    main()
