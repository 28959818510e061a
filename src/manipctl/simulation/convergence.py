"""The step-halving check of a run: the same run at dt and dt/2 (nested grids), compared at
common instants.

Layer: simulation (imports ``controllers``, ``result``, ``scenario``). Used by the command
line (``--check-convergence``), the comparison and the API (``manipctl.convergence_check``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import controllers
from ..result import SimulationResult
from ..scenario import Scenario
from .inputs import check_arguments
from .runs import simulate


@dataclass(frozen=True)
class ConvergenceReport:
    """The same run at dt and dt/2 (nested grids), compared at common instants."""

    dt: float
    max_error_after_Ts: np.ndarray
    max_error_after_Ts_half: np.ndarray
    relative_change: float        # max over joints of |m(dt) - m(dt/2)| / m(dt/2)
    max_state_difference: float   # max |q(dt) - q(dt/2)| over common instants
    status: tuple[str, str]
    #: max over joints of |TV(dt) - TV(dt/2)| / TV(dt/2) of the torque's total variation
    #: rate: a loop that chatters at the step (a boundary layer faster than dt resolves)
    #: moves it by multiples while its error does not move
    tv_rate_change: float = math.nan

    def describe(self) -> str:
        """One line: how much halving the step moves the results, or why it cannot say (a
        run that stopped before T_s has no error after T_s to compare)."""
        if math.isfinite(self.relative_change):
            moved = f"changes max|x1| after T_s by {self.relative_change:.3%}"
        else:
            moved = (f"leaves max|x1| after T_s uncompared (run at dt: {self.status[0]}, at "
                     f"dt/2: {self.status[1]}; no joint has it in both)")
        diff = (f"max |q(dt) - q(dt/2)| = {self.max_state_difference:.3g} rad"
                if math.isfinite(self.max_state_difference) else "no instant recorded by both")
        tv = (f"; the torque's TV rate by {self.tv_rate_change:.3%}"
              if math.isfinite(self.tv_rate_change) else "")
        return f"convergence: halving dt = {self.dt:g} {moved}; {diff}{tv}"

    def as_dict(self) -> dict:
        return {"dt": self.dt, "max_abs_error_after_Ts": self.max_error_after_Ts.tolist(),
                "max_abs_error_after_Ts_half_step": self.max_error_after_Ts_half.tolist(),
                "relative_change": self.relative_change,
                "max_position_difference": self.max_state_difference,
                "tv_rate_change": self.tv_rate_change,
                "status": list(self.status)}


def convergence_check(scenario: Scenario, controller=None,
                      base: SimulationResult | None = None, *,
                      on_compile=None) -> ConvergenceReport:
    """Halve the step and report how much the headline metric and the trajectory move
    (``on_compile``: see ``engine.first_call``)."""
    check_arguments("convergence_check", scenario)
    if base is not None and not isinstance(base, SimulationResult):
        raise TypeError(f"convergence_check: base must be a SimulationResult of the scenario, "
                        f"not {type(base).__name__}")
    if base is not None and controller is None:
        controller = controllers.Configured(base.law, base.gains)
    coarse = base or simulate(scenario, controller, on_compile=on_compile)
    fine = simulate(scenario, controller, refine=2,      # records the same instants
                    on_compile=on_compile)
    rows = min(coarse.t.size, fine.t.size)
    a, rel = _change(coarse.metrics, fine.metrics, "max_abs_error_after_Ts")
    b = _joints(fine.metrics, "max_abs_error_after_Ts")
    diff = float(np.max(np.abs(coarse.q[:rows] - fine.q[:rows]))) if rows else float("nan")
    return ConvergenceReport(dt=coarse.dt, max_error_after_Ts=a, max_error_after_Ts_half=b,
                             relative_change=rel, max_state_difference=diff,
                             status=(coarse.status, fine.status),
                             tv_rate_change=_change(coarse.metrics, fine.metrics,
                                                    "torque_tv_rate")[1])


def _joints(metrics: dict, key: str) -> np.ndarray:
    return np.asarray([np.nan if v is None else v for v in metrics.get(key) or []], float)


def _change(coarse: dict, fine: dict, key: str) -> tuple[np.ndarray, float]:
    """(metric ``key`` per joint at dt, max over joints of its relative change at dt/2;
    nan where no joint has it at both)."""
    a, b = _joints(coarse, key), _joints(fine, key)
    both = np.isfinite(a) & np.isfinite(b) if a.size == b.size else np.zeros(0, bool)
    if not both.any():
        return a, float("nan")
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(a[both] - b[both]) / np.abs(b[both])      # 0/0: nan, left out
    return a, float(np.nanmax(rel)) if not np.isnan(rel).all() else float("nan")
