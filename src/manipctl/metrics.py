"""Metrics of a closed-loop run: plain functions of recorded arrays, plus ``compute``.

Per joint where it applies. Integrals use the rectangle rule on the record grid (every
step by default). Definitions:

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

Layer: foundation (pure numpy): imports nothing of manipctl. Used by ``result``, ``figures``,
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
    """The metrics dictionary of one run (the keys of metrics.json)."""
    s = result.scenario
    t, e, tau = result.t, result.e, result.tau
    n = e.shape[1]
    t_s = s.settle_time()
    l2 = result.l2
    wt, z_sq = l2.weights, l2.z_sq
    ratio = l2.series["l2_ratio"]
    late = after(t, t_s)
    margin = result.rho - np.abs(e)
    tv = total_variation(tau)
    duration = max(result.final_time - (t[0] if t.size else 0.0), 1e-300)
    final_ratio = float(ratio[-1]) if ratio.size and np.isfinite(ratio[-1]) else None
    tv_rate = (tv / duration).tolist()
    chattering = bool(np.max(tv / duration) > s.metrics.chatter_tv_rate) if n else False
    onsets = fault_onsets(s)
    if onsets:
        window = (t >= onsets[-1] - 1e-12) & (t < onsets[-1] + FAULT_WINDOW)
        fault_window = max_abs(e, window)
    else:
        fault_window = [None] * n
    reached = result.horizon_reached
    law_state = {name: block[-1].tolist() if t.size else None
                 for name, block in result.state_blocks.items()}
    gain = result.law.adaptive_gain
    out = {
        "status": result.status,
        "event": result.event,
        "horizon_reached": reached,
        "first_violation_time": (result.first_violation or {}).get("time"),
        "first_violation": result.first_violation,
        "funnel_kept": result.status == "ok",
        "max_abs_error_after_Ts": max_abs(e, late),
        "rms_error_after_Ts": rms(e, wt, late),
        "max_abs_error": max_abs(e, np.ones(t.size, bool)),
        "min_funnel_margin": float(np.min(margin)) if t.size else None,
        "min_funnel_margin_per_joint": np.min(margin, axis=0).tolist() if t.size else None,
        # a run that stopped has no settling time: it might have left the band again
        "settling_time": (settling_time(t, e, s.metrics.settling_band) if reached
                          else [None] * n),
        "settling_band": s.metrics.settling_band,
        "overshoot": overshoot(e),
        "max_abs_torque": max_abs(tau, np.ones(t.size, bool)),
        "peak_torque_time": peak_time(t, tau),
        "rms_torque": rms(tau, wt, np.ones(t.size, bool)),
        "control_energy": np.sum(wt[:, None] * tau**2, axis=0).tolist(),
        "torque_total_variation": tv.tolist(),
        "torque_tv_rate": tv_rate,
        "chattering": chattering,
        "performance_vector": PERFORMANCE_VECTOR,
        "l2_gain_ratio": final_ratio,
        "z_rms": float(np.sqrt(np.sum(wt * z_sq) / wt.sum())) if wt.sum() > 0 else None,
        "z_rms_after_Ts": (float(np.sqrt(np.sum(wt[late] * z_sq[late]) / wt[late].sum()))
                           if late.any() and wt[late].sum() > 0 else None),
        "fault_onsets": onsets,
        "max_abs_error_fault_window": fault_window,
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


def peak_time(t: np.ndarray, x: np.ndarray) -> list:
    """Per joint, the first record instant of the peak |x_i| (None without records)."""
    if not t.size:
        return [None] * x.shape[1]
    return [float(t[i]) for i in np.argmax(np.abs(x), axis=0)]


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
