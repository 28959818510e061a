"""The gymnasium environment's step time: the median of 10,000 ``env.step`` calls on the
two-link arm (the letter's scenario) at 1 kHz, in both action modes: the joint torque (the
letter's law, as a ``manipctl.policy``, choosing it outside the timed call) and a zero
residual on the base law ``ftnhc-ppc`` (the law sampled inside the step).

    python benchmarks/bench_gym.py [--steps 10000]

The machine's load moves these numbers: run it on a quiet machine for figures to quote.
"""

from __future__ import annotations

import argparse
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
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


if __name__ == "__main__":
    main()
