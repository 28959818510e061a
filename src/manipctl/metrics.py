"""Metrics of a closed-loop run: plain functions of recorded arrays, plus ``compute``.

Per joint where it applies. Integrals use the rectangle rule on the record grid (every
step by default). Definitions:

- errors after T_s: max and RMS of |x1_i| for t >= T_s (the funnel's final width is rho_T);
- funnel margin: min over t of rho_i(t) - |x1_i(t)|;
- settling time: the first instant after which |x1_i| stays below the settling band;
- overshoot: how far x1_i goes past zero to the side opposite its initial sign;
- torque: peak and RMS of the commanded tau_n, control energy int |tau_n|^2 dt, total
  variation sum |tau_n(t_k+1) - tau_n(t_k)| and its rate per second (chattering);
- the lumped disturbance w of eq. (2) and the performance vector z = [w1 x1; w2 xi] (eq. 21);
  the running L2 ratio (int |z|^2 / int |w|^2)^(1/2) against gamma, and the Lemma-1 bound
  (int |z|^2 <= gamma^2 int |w|^2 + 2 V(0) + 2 beta t, notes section 7);
- fault window: max |x1_i| over [t_f, t_f + 1 s], t_f the last fault onset (robustness).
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


def max_abs(x: np.ndarray, mask: np.ndarray) -> list:
    if not mask.any():
        return [None] * x.shape[1]
    return np.max(np.abs(x[mask]), axis=0).tolist()


def rms(x: np.ndarray, w: np.ndarray, mask: np.ndarray) -> list:
    if not mask.any() or w[mask].sum() <= 0:
        return [None] * x.shape[1]
    return np.sqrt(np.sum(w[mask, None] * x[mask] ** 2, axis=0) / w[mask].sum()).tolist()


def settling_time(t: np.ndarray, e: np.ndarray, band: float) -> list:
    """First instant after which |e_i| <= band for the rest of the record (None if never)."""
    out = []
    for i in range(e.shape[1]):
        outside = np.nonzero(np.abs(e[:, i]) > band)[0]
        if outside.size == 0:
            out.append(float(t[0]) if t.size else None)
        elif outside[-1] + 1 < t.size:
            out.append(float(t[outside[-1] + 1]))
        else:
            out.append(None)
    return out


def overshoot(e: np.ndarray) -> list:
    """max(0, max_t -sgn(e_i(0)) e_i(t)): excursion past zero opposite to the initial error."""
    if not e.shape[0]:
        return [None] * e.shape[1]
    sign = np.sign(e[0])
    sign[sign == 0] = 1.0
    return np.maximum(0.0, np.max(-sign * e, axis=0)).tolist()


def total_variation(x: np.ndarray) -> np.ndarray:
    return np.sum(np.abs(np.diff(x, axis=0)), axis=0) if x.shape[0] > 1 else np.zeros(x.shape[1])


def cumulative_energy(w_t: np.ndarray, x: np.ndarray) -> np.ndarray:
    """int_0^t |x|^2 at every record instant (rectangle rule, weights w_t)."""
    return np.cumsum(w_t * np.sum(x * x, axis=1))


def _ratio(ez: np.ndarray, ew: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(ez / ew)


def _bound(ew: np.ndarray, gamma, v0, beta, t_elapsed) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(gamma**2 + (2.0 * v0 + 2.0 * beta * t_elapsed) / ew)


def running_l2_ratio(w_t: np.ndarray, z: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(int_0^t |z|^2 / int_0^t |w|^2)^(1/2) at every record instant (after the first)."""
    return _ratio(cumulative_energy(w_t, z), cumulative_energy(w_t, w))


def lemma1_bound(w_t, w, gamma, v0, beta, t_elapsed) -> np.ndarray:
    """(gamma^2 + (2 V(0) + 2 beta t) / int |w|^2)^(1/2): the ratio that Lemma 1 allows."""
    return _bound(cumulative_energy(w_t, w), gamma, v0, beta, t_elapsed)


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


def performance_vector(result, w1: float, w2: float) -> np.ndarray:
    """z = [w1 x1; w2 aux] with aux = xi for the backstepping laws, x2 otherwise."""
    return np.hstack([w1 * result.e, w2 * result.aux])


def letter_weights(result):
    """(w1, w2, gamma, beta) of the letter's law as configured in the scenario."""
    g = result.scenario.gains("ftnhc-ppc")
    own = result.scenario.gains(result.controller)
    if hasattr(own, "gamma") and hasattr(own, "w1"):
        g = own
    return g.w1, g.w2, g.gamma, g.beta


SERIES = ("z_norm", "w_norm", "l2_ratio", "l2_bound", "gamma")


@dataclass(frozen=True, eq=False)
class L2Terms:
    """The L2-gain terms of one run, computed once (``SimulationResult.l2``): the record
    weights, |z|^2, gamma and the series of ``SERIES`` (read-only: they are shared)."""

    weights: np.ndarray
    z_sq: np.ndarray
    gamma: float
    series: dict[str, np.ndarray]


def l2_terms(result) -> L2Terms:
    """Compute the L2-gain terms of ``result`` (use ``result.l2``: the cached value)."""
    t, e = result.t, result.e
    w1, w2, gamma, beta = letter_weights(result)
    wt = weights(t, result.final_time)
    z = performance_vector(result, w1, w2)
    z_sq = np.sum(z * z, axis=1)
    ew = cumulative_energy(wt, result.w)
    v0 = 0.5 * float(np.sum(e[0] ** 2) + np.sum(result.aux[0] ** 2)) if t.size else 0.0
    series = {
        "z_norm": np.linalg.norm(z, axis=1),
        "w_norm": np.linalg.norm(result.w, axis=1),
        "l2_ratio": _ratio(np.cumsum(wt * z_sq), ew),
        "l2_bound": _bound(ew, gamma, v0, beta, t + wt),
        "gamma": np.full(t.size, gamma),
    }
    for arr in series.values():
        arr.setflags(write=False)
    return L2Terms(weights=wt, z_sq=z_sq, gamma=gamma, series=series)


def compute(result) -> dict:
    """The metrics dictionary of one run (the keys of metrics.json)."""
    s = result.scenario
    t, e, tau = result.t, result.e, result.tau
    n = e.shape[1]
    t_s = s.settle_time()
    l2 = result.l2
    wt, z_sq, gamma = l2.weights, l2.z_sq, l2.gamma
    ratio, bound = l2.series["l2_ratio"], l2.series["l2_bound"]
    late = after(t, t_s)
    margin = result.rho - np.abs(e)
    tv = total_variation(tau)
    duration = max(result.final_time - (t[0] if t.size else 0.0), 1e-300)
    kept = result.status == "ok" and result.first_violation is None
    final_ratio = float(ratio[-1]) if ratio.size and np.isfinite(ratio[-1]) else None
    final_bound = float(bound[-1]) if bound.size and np.isfinite(bound[-1]) else None
    tv_rate = (tv / duration).tolist()
    chattering = bool(np.max(tv / duration) > s.metrics.chatter_tv_rate) if n else False
    finite = np.isfinite(ratio) & np.isfinite(bound)
    onsets = fault_onsets(s)
    if onsets:
        window = (t >= onsets[-1] - 1e-12) & (t < onsets[-1] + FAULT_WINDOW)
        fault_window = max_abs(e, window)
    else:
        fault_window = [None] * n
    out = {
        "status": result.status,
        "event": result.event,
        "first_violation_time": (result.first_violation or {}).get("time"),
        "first_violation": result.first_violation,
        "max_abs_error_after_Ts": max_abs(e, late),
        "rms_error_after_Ts": rms(e, wt, late),
        "max_abs_error": max_abs(e, np.ones(t.size, bool)),
        "min_funnel_margin": float(np.min(margin)) if t.size else None,
        "min_funnel_margin_per_joint": np.min(margin, axis=0).tolist() if t.size else None,
        "settling_time": settling_time(t, e, s.metrics.settling_band),
        "settling_band": s.metrics.settling_band,
        "overshoot": overshoot(e),
        "max_abs_torque": max_abs(tau, np.ones(t.size, bool)),
        "rms_torque": rms(tau, wt, np.ones(t.size, bool)),
        "control_energy": np.sum(wt[:, None] * tau**2, axis=0).tolist(),
        "torque_total_variation": tv.tolist(),
        "torque_tv_rate": tv_rate,
        "chattering": chattering,
        "final_eta": result.state[-1].tolist() if result.state.shape[1] and t.size else None,
        "l2_gain_ratio": final_ratio,
        "l2_gain_ratio_max_after_Ts": (float(np.nanmax(ratio[late])) if late.any() else None),
        "l2_lemma1_bound": final_bound,
        "gamma": gamma,
        "l2_ratio_above_gamma_until": last_time(t, finite & (ratio > gamma)),
        "l2_ratio_exceeds_bound_at": first_time(t, finite & (ratio > bound)),
        "z_rms": float(np.sqrt(np.sum(wt * z_sq) / wt.sum())) if wt.sum() > 0 else None,
        "z_rms_after_Ts": (float(np.sqrt(np.sum(wt[late] * z_sq[late]) / wt[late].sum()))
                           if late.any() and wt[late].sum() > 0 else None),
        "fault_onsets": onsets,
        "max_abs_error_fault_window": fault_window,
        "claims": {
            "funnel_kept": kept,
            "l2_ratio_below_gamma": bool(final_ratio is not None and final_ratio <= gamma),
            "l2_ratio_within_lemma1_bound": bool(final_ratio is not None and final_bound
                                                 is not None and final_ratio <= final_bound),
        },
        "horizon_reached": result.steps_done == result.steps,
        "final_time": result.final_time,
        "dt": result.dt,
        "steps": result.steps_done,
        "sim_wall_time_s": result.wall_time,
    }
    return out


def series(result) -> dict[str, np.ndarray]:
    """Derived time series for figures and the time-series files: |z|, |w|, the running
    ratio, its Lemma-1 bound and gamma (``SERIES``; the arrays cached on ``result.l2``)."""
    return dict(result.l2.series)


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
