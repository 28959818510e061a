"""What the claim checks read and what they return: the ``Evidence`` (metrics dictionaries
gathered from a comparison study), a ``Verdict`` (HOLDS, FAILS or CAVEAT, the values measured
and the reason) and the small formatting helpers the checks and the report share.

Layer: ``manipctl.paper``, above ``ranking`` (a run's status in words); imports only the
foundation (``metrics``). Used by ``checks``, ``claims`` and the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..metrics import worst_joint
from .ranking import status_text

HOLDS = "holds"
FAILS = "does not hold"
CAVEAT = "holds only with a caveat"
#: the comparison the claim needs is empty (no run to compare with): never "holds"
NOT_CHECKED = "not checked"


@dataclass(frozen=True)
class Evidence:
    """What the checks read: metrics by controller label, by gamma (the letter's law), and
    the robustness studies (``robustness.Robustness``)."""

    model: str
    controllers: dict
    gamma: dict = field(default_factory=dict)
    reference: str = "ftnhc-ppc"
    rho_T: float = 0.001
    settling_band: float = 0.01
    long_run: dict | None = None        # the letter's law over long_horizon
    long_run_fine: dict | None = None   # the same at half the step
    long_horizon: float = 40.0
    montecarlo: dict = field(default_factory=dict)   # label -> {"kept", "simulated", ...}
    ladder: dict = field(default_factory=dict)       # rate (Hz) -> the letter's law's metrics
    apriori: list = field(default_factory=list)      # {"rho_T", "T_s", "metrics"}
    sampled: dict = field(default_factory=dict)      # label -> metrics at the sampled rate
    gamma_long: dict = field(default_factory=dict)   # gamma -> the letter's law over l2_horizon
    l2_horizon: float = 20.0
    faultless: dict = field(default_factory=dict)    # label -> max|x1| per joint in the fault
                                                     # window of the same run without faults

    @property
    def ref(self) -> dict:
        return self.controllers[self.reference]

    def others(self) -> dict:
        return {k: v for k, v in self.controllers.items() if k != self.reference}

    def rivals(self) -> dict:
        """The comparison runs that reached the horizon (a run that stopped or diverged
        has no settled value to compare; it is reported, not ranked)."""
        return {k: v for k, v in self.others().items() if ran(v)}

    def keepers(self) -> dict:
        """The comparison runs that kept the funnel to the horizon (the laws that met the
        specification's constraint: the set effort is compared against)."""
        return {k: v for k, v in self.others().items() if kept(v)}

    def dropped(self) -> str:
        gone = [f"{k} ({status_text(v)})" for k, v in self.others().items() if not ran(v)]
        return (" Not compared (did not reach the horizon): " + ", ".join(gone) + ".") if gone \
            else ""


@dataclass(frozen=True)
class Verdict:
    verdict: str
    values: dict          # label -> measured value (text)
    detail: str


def worst(values) -> float:
    """max over joints; inf when missing (a run that never got there)."""
    return worst_joint(values, missing="inf")


def g(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "never" if x == math.inf else "-"
    return f"{x:.{digits}g}"


def ratio(a, b) -> float:
    """a / b; nan (printed "-") where b is 0, as for runs that stopped at once."""
    return a / b if b else math.nan


def ran(m) -> bool:
    """Reached the horizon and neither diverged nor raised: a run with values to compare."""
    return bool(m.get("horizon_reached")) and m.get("outcome", m.get("status")) not in (
        "error", "diverged")


def family(m) -> str:
    """The law family of a run (``Controller.family``; a law is its own family by default):
    one family counts once in medians and Pareto layers."""
    return m.get("family") or m.get("controller") or ""


def kept(m) -> bool:
    """Kept the funnel to the horizon: status ok (no violation at all)."""
    return m.get("outcome", m.get("status")) == "ok" and bool(m.get("horizon_reached"))
