"""The result of one closed-loop run: recorded arrays, metrics, plots and tables.

Layer: results (beside ``output`` and ``figures_arm``, above ``figures``); imports ``metrics``
and ``figures`` (its plots), and pandas for its tables. Used by the simulation layer, which
builds it, and the facade (``SimulationResult``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class SimulationResult:
    scenario: Any
    law: Any                         # the Controller that ran
    gains: Any                       # its gains (the validated dataclass)
    status: str                      # "ok" | "left_funnel" | "diverged"
    t: np.ndarray                    # record instants (s)
    q: np.ndarray
    dq: np.ndarray
    q_ref: np.ndarray
    dq_ref: np.ndarray
    tau: np.ndarray                  # commanded tau_n
    w: np.ndarray                    # lumped disturbance of eq. (2)
    rho: np.ndarray                  # funnel radii
    law_signals: dict                # the law's recorded per-joint signals, by name
    state: np.ndarray                # the law's own state (its blocks side by side)
    final_state: np.ndarray
    final_time: float
    event: dict | None               # where the run left the funnel or diverged
    stopped_at: dict | None          # where the run stopped, if it did before the horizon
    first_violation: dict | None     # first instant outside the funnel, if any
    steps: int
    steps_done: int
    dt: float
    wall_time: float
    loop: str = "compiled"           # "compiled" | "python"
    models: tuple = ()               # the (actual, nominal) PlantModels that ran

    @property
    def controller(self) -> str:
        """The name of the law that ran."""
        return self.law.name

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

    @property
    def horizon_reached(self) -> bool:
        return self.steps_done == self.steps

    @property
    def state_blocks(self) -> dict[str, np.ndarray]:
        """The law's state by block name, each (records x the block's length: the joints,
        or its own size, e.g. the arm's parameter count)."""
        n = self.dof
        p = self.law.parameters_of_width(n, self.state.shape[1])
        return {name: self.state[:, where] for name, where in self.law.blocks(n, p).items()}

    @property
    def adaptive_gain(self) -> np.ndarray | None:
        """The state block the law declares as its adaptive gain (None if it has none)."""
        name = self.law.adaptive_gain
        return self.state_blocks[name] if name else None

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
        arrays = [("q", self.q), ("q_ref", self.q_ref), ("x1", self.e), ("dq", self.dq),
                  ("dq_ref", self.dq_ref), ("x2", self.de), ("tau", self.tau),
                  ("rho", self.rho), ("w", self.w), *self.law_signals.items(),
                  *self.state_blocks.items()]
        for name, arr in arrays:
            for j in range(arr.shape[1]):
                cols[f"{name}_{j + 1}"] = arr[:, j]
        cols.update(self.l2.series)
        return cols

    def plot(self, directory=None, **kwargs):
        """The letter's figures for this run; written as PNG when ``directory`` is given,
        else returned as matplotlib figures."""
        from . import figures

        return figures.letter_figures([self], directory, **kwargs)
