"""The claims of the letter's Section IV and abstract, as small named checks that can fail.

Each ``Claim`` names the metric that tests it and the rule that turns the measured values
into a verdict: HOLDS, FAILS ("does not hold"), CAVEAT ("holds only with a caveat", the
caveat stated) or NOT_CHECKED (the comparison it needs is empty: never "holds"). Checks
read only metrics dictionaries (the entries of metrics.json and the robustness studies'
runs) gathered in an ``Evidence``, so they are testable without
simulating, and each has a test in which it fails.

``CONSISTENCY`` holds checks of the implementation rather than of the letter: identities
that any correct implementation satisfies whatever the plant (the integrated Lemma 1 of the
letter's law, the dissipation identity of hinf-chen1994). They are reported in a section of
their own: passing them is evidence about the code, not about the claims.

This module holds the claims' text (statement, where the letter says it, metric, rule) and
binds each to its check; the checks are in ``checks``, what they read and return in
``verdicts`` (re-exported here: ``claims.Evidence``, ``claims.HOLDS``...).
Layer: ``manipctl.paper``, above ``checks`` and ``verdicts``. Used by the report.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .checks import (
    IDENTITY_TOLERANCE,
    SAME_SPEED,
    TOLERANCE,
    chen_dissipation,
    control_effort,
    faster_convergence,
    funnel_kept,
    gamma_more_effort,
    gamma_smaller_z,
    l2_raw,
    lemma1_bound,
    prescribed_accuracy,
    robust_to_faults,
    tracking_accuracy,
)
from .verdicts import CAVEAT, FAILS, HOLDS, NOT_CHECKED, Evidence, Verdict

__all__ = ["CAVEAT", "CLAIMS", "CONSISTENCY", "FAILS", "HOLDS", "NOT_CHECKED", "Claim",
           "Evidence", "Verdict", "evaluate"]


@dataclass(frozen=True)
class Claim:
    key: str
    statement: str        # the letter's words
    where: str            # where the letter says it
    metric: str
    rule: str
    check: Callable[[Evidence], Verdict]


CLAIMS: tuple[Claim, ...] = (
    Claim("funnel", "the prescribed performance for the tracking error is provided by the "
          "proposed controller by satisfying the constraint -rho_i(t) < x1_i(t) < rho_i(t)",
          "Section IV, Figs. 3-6",
          "status of the run, of a 40 s run, of the Monte Carlo draws and of sampled-data "
          "control at 10, 5, 2, 1 and 0.5 kHz; min_t (rho_i - |x1_i|)",
          "fails if ftnhc-ppc leaves the funnel in the scenario's run, or within 40 s at "
          "both dt and dt/2; caveat if some Monte Carlo draw or some sampling rate leaves it, "
          "if the 40 s run leaves it at dt only (the step's limit, not the law's), or if the "
          "margin is under 10% of rho_T", funnel_kept),
    Claim("a-priori", "the desired convergence time and steady-state tracking error can be "
          "specified a priori", "Section IV; abstract",
          "for rho_T in {0.001, 0.01, 0.05} x T_s in {0.5, 1, 2} s: status and "
          "max_i max_{t>=T_s} |x1_i|",
          "holds if every run keeps the funnel to the horizon and ends within its own rho_T "
          "after its own T_s", prescribed_accuracy),
    Claim("faster", "the proposed controller leads to a faster convergence rate",
          "Section IV, Figs. 1-2", "the time from which max_i |x1_i| <= 2 rho_T for good "
          "(max over joints; the funnel itself reaches 2 rho_T only just before T_s, so it "
          "does not decide this time), runs that reached the horizon",
          f"holds if ftnhc-ppc is faster than every comparison law by more than "
          f"{SAME_SPEED:.0%}; fails if a comparison law is faster by more than {SAME_SPEED:.0%}; "
          "caveat within that either way; not checked without a comparison run",
          faster_convergence),
    Claim("effort", "Although the novel control leads to better convergence behavior, it does "
          "not require large control effort", "Section IV, Figs. 7-8",
          "control energy int |tau_n|^2 dt on [0, T_s) and on [T_s, end] (sum over joints); "
          "peak |tau_n| and its instant",
          f"holds if within {TOLERANCE:g}x the median of the comparison laws that kept the "
          "funnel (one value per law family) in both windows; caveat if in one; fails if in "
          "neither; not checked when no comparison law kept the funnel",
          control_effort),
    Claim("l2", "the closed-loop L2 gain is less than a pre-specified value (gamma); the "
          "effect of the lumped disturbance on the performance vector is attenuated by the "
          "level gamma", "abstract; Section IV, Fig. 10",
          "raw running ratio (int |z|^2 / int |w|^2)^(1/2) of ftnhc-ppc, z = [w1 x1; w2 xi], "
          "every gamma, at the scenario's horizon and over a longer one (20 s)",
          "holds if below gamma at all times on both horizons; caveat if it ends below gamma "
          "on the longer horizon but above it at the scenario's (the verdict depends on the "
          "horizon: it holds in the limit only), or exceeds it early; fails if it ends above "
          "gamma on the longer horizon", l2_raw),
    Claim("gamma-z", "the less the parameter gamma, the less ||z|| and the better "
          "performance", "Section IV, Fig. 9", "RMS |z| (whole run, after T_s) per gamma",
          "holds if RMS |z| grows with gamma on both spans", gamma_smaller_z),
    Claim("gamma-effort", "a small value of gamma gives rise to a higher control effort",
          "Section IV", "peak |tau_n| and control energy per gamma",
          "holds if both grow as gamma shrinks; caveat if not monotone but the smallest "
          "gamma costs the most", gamma_more_effort),
    Claim("faults", "robustness (to the loss of effectiveness from 0.8 s and the additive "
          "fault from 1 s)", "Section IV; abstract",
          "fault sensitivity per law: max|x1| in the 1 s after the last fault onset, with the "
          "faults over the same window of the same run without them (the window is also "
          "[T_s, T_s + 1]: the ordinary error there is not the faults' effect)",
          f"holds if ftnhc-ppc keeps the funnel and is the least sensitive of the laws that "
          f"kept it; caveat if within {TOLERANCE:g}x of the least sensitive; "
          "fails otherwise; not checked without faults or fault-free runs", robust_to_faults),
    Claim("superior", "the proposed control framework possesses substantial superiority over "
          "the FTHC and ATNTSM in terms of tracking accuracy", "Section IV, last sentence",
          "max_i max_{t>=T_s} |x1_i|",
          "holds if smallest of all; caveat if better than the stand-ins only; not checked "
          "when no stand-in reached the horizon",
          tracking_accuracy),
)

#: checks of the implementation, not of the letter (module docstring)
CONSISTENCY: tuple[Claim, ...] = (
    Claim("l2-lemma1", "Lemma 1 (integrated): int |z|^2 <= gamma^2 int |w|^2 + 2 V(0) + "
          "2 beta t", "Section III, Lemma 1; docs/reading/letter.md, section 7",
          "raw running ratio against (gamma^2 + (2 V(0) + 2 beta t)/int |w|^2)^(1/2)",
          "holds if the ratio never exceeds the bound in any run of ftnhc-ppc (an algebraic "
          "consequence of the closed loop: it fails only for a wrong implementation)",
          lemma1_bound),
    Claim("chen-dissipation", "Theorem 1 of Chen, Lee and Feng (1994): int |z*|^2 <= gamma^2 "
          "int |d|^2 + 2 V(0)", "hinf-chen1994's source, Theorem 1 and (38)",
          "relative residual of the dissipation identity along the run",
          f"holds if below {IDENTITY_TOLERANCE:g} on a plant whose C0 is skew-consistent; "
          "caveat (not applicable) on one whose C0 is not", chen_dissipation),
)


def evaluate(ev: Evidence, claims=CLAIMS) -> list[tuple[Claim, Verdict]]:
    """Every claim's verdict; none when the letter's law was not among the runs."""
    if ev.reference not in ev.controllers:
        return []
    return [(c, c.check(ev)) for c in claims]
