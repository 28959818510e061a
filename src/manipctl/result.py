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
    online: dict                     # the metrics counted at every step (kernels.online)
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

    @cached_property
    def horizon_row(self) -> dict[str, np.ndarray] | None:
        """The state at the horizon T, one more row of the time series (each record is
        taken at the start of a step, so the last is before T): q and q' and the law's
        state from the loop's final state, q_d, q_d' and rho at T; tau, w and the law's
        signals NaN (no command is computed at T: the run ends there). Each entry is
        (1, joints); None where the run stopped before the horizon or a record is at T."""
        if not (self.horizon_reached and self.t.size and self.t[-1] < self.final_time):
            return None
        from .kernels import signals

        n, t_end = self.dof, self.final_time
        qd, dqd, ddqd = np.zeros(n), np.zeros(n), np.zeros(n)
        signals.value_and_derivatives(self.scenario.signal_table("reference", n), t_end,
                                      t_end, qd, dqd, ddqd)
        y = self.final_state
        row = {"t": np.array([t_end]), "q": y[:n], "q_ref": qd, "dq": y[n:2 * n],
               "dq_ref": dqd, "tau": np.full(n, np.nan), "rho": self.scenario.rho(t_end),
               "w": np.full(n, np.nan)}
        row.update({name: np.full(n, np.nan) for name in self.law_signals})
        state = y[2 * n:]
        p = self.law.parameters_of_width(n, state.size)       # blocks of any length
        row.update({name: state[at] for name, at in self.law.blocks(n, p).items()})
        return {k: np.asarray(v, dtype=float).reshape(1, -1) for k, v in row.items()}

    def columns(self) -> dict[str, np.ndarray]:
        """The recorded arrays, one column per joint, and the L2 series (``self.l2``); the
        state at the horizon as their last row (``horizon_row``) where the run reached
        it."""
        end = self.horizon_row
        arrays = [("q", self.q), ("q_ref", self.q_ref), ("dq", self.dq),
                  ("dq_ref", self.dq_ref), ("tau", self.tau), ("rho", self.rho),
                  ("w", self.w), *self.law_signals.items(), *self.state_blocks.items()]
        if end is not None:
            arrays = [(name, np.vstack([arr, end[name]])) for name, arr in arrays]
        got = dict(arrays)
        t = self.t if end is None else np.append(self.t, end["t"])
        errors = {"x1": got["q"] - got["q_ref"], "x2": got["dq"] - got["dq_ref"]}
        cols: dict[str, np.ndarray] = {"t": t}
        order = ["q", "q_ref", "x1", "dq", "dq_ref", "x2", *[n for n, _ in arrays[4:]]]
        for name in order:
            arr = errors[name] if name in errors else got[name]
            for j in range(arr.shape[1]):
                cols[f"{name}_{j + 1}"] = arr[:, j]
        if end is None:
            cols.update(self.l2.series)
        else:                          # as ``output.Run`` computes them from the files
            from . import metrics

            w1, w2 = self.scenario.metrics.performance_weights
            z = np.hstack([w1 * errors["x1"], w2 * errors["x2"]])
            cols.update(metrics.l2_series(t, self.final_time, z, got["w"]).series)
        return cols

    def plot(self, directory=None, **kwargs):
        """The letter's figures for this run; written as PNG when ``directory`` is given,
        else returned as matplotlib figures."""
        from . import figures

        return figures.letter_figures([self], directory, **kwargs)
