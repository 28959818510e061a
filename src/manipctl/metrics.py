"""Metrics of a closed-loop run: ``compute`` (the metrics dictionary), plus the record's
L2 series and the plain functions the laws' own metrics use.

Per joint where it applies. The tracking, torque and L2 metrics are counted by the loop at
every step (``kernels.online``: the one definition, whatever the record keeps); integrals
use the rectangle rule on the step grid. Definitions:

- errors after T_s: max and RMS of |x1_i| for t >= T_s (the funnel's final width is rho_T);
- funnel margin: min over t of rho_i(t) - |x1_i(t)|;
- settling time: the first instant after which |x1_i| stays below the settling band;
- overshoot: how far x1_i goes past zero to the side opposite its initial sign;
- torque: peak and RMS of the commanded tau_n, control energy int |tau_n|^2 dt, total
  variation sum |tau_n(t_k+1) - tau_n(t_k)| and its rate per second (chattering);
- the lumped disturbance w of eq. (2) and one performance vector for every law,
  z = [w1 x1; w2 x2] ([metrics] performance_weights = [w1, w2]); the running L2 ratio
  (int |z|^2 / int |w|^2)^(1/2);
- fault window: max |x1_i| over [t_f, t_f + 1 s], t_f the last fault onset (robustness);
- the law's own state at the end (its adaptive gain, if it declares one), and its own
  metrics (``Controller.metrics``, under "law": for the letter's laws its L2 ratio of
  z = [w1 x1; w2 xi] against gamma and the Lemma-1 bound).

Layer: foundation (numpy): imports nothing of manipctl. Used by ``result``, ``figures``,
``output``, the laws' own metrics (``ftnhc_ppc``), the studies and the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def weights(t: np.ndarray, t_end: float) -> np.ndarray:
    """Rectangle-rule weights of the record instants t on [t0, t_end]."""
    return np.diff(np.append(t, t_end)) if t.size else t


def after(t: np.ndarray, t_from: float) -> np.ndarray:
    return t >= t_from - 1e-12


def cumulative_energy(w_t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """int_0^t |x|^2 at every record instant (rectangle rule, weights w_t); a row of zero
    weight adds nothing, whatever it holds (the horizon's row, whose w is not computed)."""
    terms = w_t * np.sum(x * x, axis=1)
    terms[w_t == 0] = 0.0
    return np.cumsum(terms)


def l2_ratio(energy_z: np.ndarray, energy_w: np.ndarray) -> np.ndarray:
    """(int |z|^2 / int |w|^2)^(1/2) from the two running integrals."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(energy_z / energy_w)


def running_l2_ratio(w_t: np.ndarray, z: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(int_0^t |z|^2 / int_0^t |w|^2)^(1/2) at every record instant (after the first)."""
    return l2_ratio(cumulative_energy(w_t, z), cumulative_energy(w_t, w))


def first_time(t: np.ndarray, mask: np.ndarray):
    """The first record instant where ``mask`` holds (None if never)."""
    idx = np.nonzero(mask)[0]
    return float(t[idx[0]]) if idx.size else None


def last_time(t: np.ndarray, mask: np.ndarray):
    """The last record instant where ``mask`` holds (None if never)."""
    idx = np.nonzero(mask)[0]
    return float(t[idx[-1]]) if idx.size else None


def fault_onsets(scenario) -> list[float]:
    """Switch-on times of the actuator faults (effectiveness and additive)."""
    faults = scenario.faults
    return sorted({c.start for c in (*faults.effectiveness, *faults.additive)})


FAULT_WINDOW = 1.0


PERFORMANCE_VECTOR = "z = [w1 x1; w2 x2]"
SERIES = ("z_norm", "w_norm", "l2_ratio")


def performance_vector(result) -> np.ndarray:
    """z = [w1 x1; w2 x2], the same for every law (weights: [metrics] performance_weights)."""
    w1, w2 = result.scenario.metrics.performance_weights
    return np.hstack([w1 * result.e, w2 * result.de])


@dataclass(frozen=True, eq=False)
class L2Terms:
    """The L2-gain terms of one run, computed once (``SimulationResult.l2``): the record
    weights, |z|^2 and the series of ``SERIES`` (read-only: they are shared)."""

    weights: np.ndarray
    z_sq: np.ndarray
    series: dict[str, np.ndarray]


def l2_terms(result) -> L2Terms:
    """Compute the L2-gain terms of ``result`` (use ``result.l2``: the cached value)."""
    return l2_series(result.t, result.final_time, performance_vector(result), result.w)


def l2_series(t: np.ndarray, t_end: float, z: np.ndarray, w: np.ndarray) -> L2Terms:
    """The L2-gain terms of a performance vector ``z`` and a disturbance ``w`` recorded at
    ``t`` up to ``t_end`` (a run, or a run read back from its files)."""
    wt = weights(t, t_end)
    z_sq = np.sum(z * z, axis=1)
    series = {
        "z_norm": np.sqrt(z_sq),
        "w_norm": np.linalg.norm(w, axis=1),
        "l2_ratio": l2_ratio(np.cumsum(wt * z_sq), cumulative_energy(wt, w)),
    }
    for arr in series.values():
        arr.setflags(write=False)
    return L2Terms(weights=wt, z_sq=z_sq, series=series)


def series(result) -> dict[str, np.ndarray]:
    """The series of Figs. 9-10 for a run: the law's own performance vector where it
    declares one (``Controller.performance``), else the common z of ``l2_terms``."""
    own = result.law.performance
    return own(result) if own is not None else dict(result.l2.series)


def compute(result) -> dict:
    """The metrics dictionary of one run (the keys of metrics.json): the loop's online
    metrics (``result.online``, counted at every step), the run's status and events, and
    the law's own metrics (from the record)."""
    s = result.scenario
    t = result.t
    n = result.dof
    on = result.online
    tv = np.asarray(on["torque_total_variation"])
    duration = max(result.final_time - (t[0] if t.size else 0.0), 1e-300)
    tv_rate = (tv / duration).tolist()
    chattering = bool(np.max(tv / duration) > s.metrics.chatter_tv_rate) if n else False
    margins = on["min_funnel_margin_per_joint"]
    reached = result.horizon_reached
    law_state = {name: block.tolist() for name, block in end_state(result).items()}
    gain = result.law.adaptive_gain
    out = {
        "status": result.status,
        "event": result.event,
        "horizon_reached": reached,
        "first_violation_time": (result.first_violation or {}).get("time"),
        "first_violation": result.first_violation,
        "funnel_kept": result.status == "ok",
        "max_abs_error_after_Ts": on["max_abs_error_after_Ts"],
        "rms_error_after_Ts": on["rms_error_after_Ts"],
        "max_abs_error": on["max_abs_error"],
        "min_funnel_margin": min(margins) if None not in margins else None,
        "min_funnel_margin_per_joint": margins if None not in margins else None,
        # a run that stopped has no settling time: it might have left the band again
        "settling_time": on["settling_time"] if reached else [None] * n,
        "settling_band": s.metrics.settling_band,
        "overshoot": on["overshoot"],
        "max_abs_torque": on["max_abs_torque"],
        "peak_torque_time": on["peak_torque_time"],
        "rms_torque": on["rms_torque"],
        "control_energy": on["control_energy"],
        "torque_total_variation": tv.tolist(),
        "torque_tv_rate": tv_rate,
        "chattering": chattering,
        "performance_vector": PERFORMANCE_VECTOR,
        "l2_gain_ratio": on["l2_gain_ratio"],
        "z_rms": on["z_rms"],
        "z_rms_after_Ts": on["z_rms_after_Ts"],
        "fault_onsets": fault_onsets(s),
        "max_abs_error_fault_window": on["max_abs_error_fault_window"],
        "law_state_at_end": law_state,
        "adaptive_gain": gain,
        "final_adaptive_gain": law_state.get(gain) if gain else None,
        "final_time": result.final_time,
        "dt": result.dt,
        "steps": result.steps_done,
        "loop": result.loop,
        "sim_wall_time_s": result.wall_time,
    }
    if result.law.metrics is not None:
        out["law"] = result.law.metrics(result)
    return out


def end_state(result) -> dict[str, np.ndarray]:
    """The law's state blocks where the run ended (at the horizon, or where it stopped):
    the loop's final state, not the last record row (which a study keeps every 20th step)."""
    n = result.dof
    state = np.asarray(result.final_state)[2 * n:]
    p = result.law.parameters_of_width(n, state.size)
    return {name: state[at] for name, at in result.law.blocks(n, p).items()}


def worst_joint(values, *, missing: str) -> float | None:
    """The worst joint of a per-joint metric (max over joints; a scalar is its own worst).
    ``missing`` says what a missing value (None, for the metric or for a joint) means:

    ``"skip"``  ignore the missing joints; None when no joint has a value
    ``"none"``  the result is missing (None) as soon as one joint is
    ``"inf"``   it counts as +inf (a run that never got there ranks last)
    """
    if missing not in ("skip", "none", "inf"):
        raise ValueError(f"missing={missing!r}: expected 'skip', 'none' or 'inf'")
    vals = list(values) if isinstance(values, list | tuple) else [values]
    if missing == "skip":
        vals = [v for v in vals if v is not None]
    elif any(v is None for v in vals):
        return math.inf if missing == "inf" else None
    if not vals:
        return math.inf if missing == "inf" else None
    return float(max(vals))
