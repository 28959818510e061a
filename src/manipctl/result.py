"""The result of one closed-loop run: recorded arrays, metrics, plots and tables."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class SimulationResult:
    scenario: Any
    controller: str
    status: str                      # "ok" | "left_funnel" | "diverged"
    t: np.ndarray                    # record instants (s)
    q: np.ndarray
    dq: np.ndarray
    q_ref: np.ndarray
    dq_ref: np.ndarray
    tau: np.ndarray                  # commanded tau_n
    w: np.ndarray                    # lumped disturbance of eq. (2)
    aux: np.ndarray                  # xi (backstepping laws) or x2
    rho: np.ndarray                  # funnel radii
    state: np.ndarray                # the controller's own state (eta)
    final_state: np.ndarray
    final_time: float
    event: dict | None               # where the run stopped, if it did
    first_violation: dict | None     # first instant outside the funnel, if any
    steps: int
    steps_done: int
    dt: float
    wall_time: float

    @property
    def e(self) -> np.ndarray:
        """Tracking error x1 = q - q_d."""
        return self.q - self.q_ref

    @property
    def de(self) -> np.ndarray:
        """Velocity error x2 = q' - q_d'."""
        return self.dq - self.dq_ref

    @property
    def dof(self) -> int:
        return self.q.shape[1]

    @cached_property
    def metrics(self) -> dict:
        from . import metrics

        return metrics.compute(self)

    @cached_property
    def l2(self):
        """The L2-gain terms (``metrics.L2Terms``), computed once for the metrics, the
        time-series columns and the figures."""
        from . import metrics

        return metrics.l2_terms(self)

    def to_pandas(self):
        """The recorded time series as a DataFrame indexed by time."""
        import pandas as pd

        return pd.DataFrame(self.columns()).set_index("t")

    def columns(self) -> dict[str, np.ndarray]:
        """The recorded arrays, one column per joint, and the L2 series (``self.l2``)."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for name, arr in (("q", self.q), ("q_ref", self.q_ref), ("x1", self.e),
                          ("dq", self.dq), ("dq_ref", self.dq_ref), ("x2", self.de),
                          ("tau", self.tau), ("rho", self.rho), ("w", self.w),
                          ("aux", self.aux), ("eta", self.state)):
            for j in range(arr.shape[1]):
                cols[f"{name}_{j + 1}"] = arr[:, j]
        cols.update(self.l2.series)
        return cols

    def plot(self, directory=None, **kwargs):
        """The letter's figures for this run; written as PNG when ``directory`` is given,
        else returned as matplotlib figures."""
        from . import figures

        return figures.letter_figures([self], directory, **kwargs)
