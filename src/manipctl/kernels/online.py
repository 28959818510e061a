"""A run's metrics accumulated at every step: the one definition of the tracking, torque
and L2 metrics, whatever the record keeps.

Every loop (the compiled single run, the lock-step batch lane by lane, the interpreted
loop of a Python law, MuJoCo's driver) builds the step's record row at the step's start
(``loop.record``) and, once the step is taken (not stopped by the funnel, not diverged),
``commit``\\ s it: the step from t_k, of length h_k, counts with weight h_k (the rectangle
rule on the step grid). A study that keeps every 20th row in its record therefore has the
same metrics as ``simulate`` with every row: its memory is its lanes', not their records'.

The accumulator is one float64 vector per run (``size(n)``): ``JOINT_ROWS`` blocks of n
values, then ``SCALARS``. The metric constants (``CONSTANTS``: T_s, the settling band, the
fault window, the performance weights) are another, made once per run by the driver.
``decode`` turns an accumulator into the named values of ``manipctl.metrics``.

The record row's first blocks (``RECORD_BLOCKS``: n columns each) are laid out here, where
the metrics read them; ``loop`` adds the law's signals and state after them.

Imports: numpy and ``kernels.jit`` only. Used by ``loop`` and ``batch_loop`` (the
template's ``commit``), the drivers (``constants``, ``blank``, ``decode``) and MuJoCo's loop.
"""

import math

import numpy as np

from .jit import kernel

# the record row: blocks of n columns (then the law's signals, then its state: ``loop``)
RECORD_BLOCKS = ("q", "dq", "q_ref", "dq_ref", "tau", "w", "rho")
R_Q, R_DQ, R_QD, R_DQD, R_TAU, R_W, R_RHO = range(len(RECORD_BLOCKS))
N_RECORD_BLOCKS = len(RECORD_BLOCKS)

# per-joint blocks of the accumulator
JOINT_ROWS = ("max_late", "sq_late", "max_all", "margin", "overshoot", "sign0", "tau_max",
              "tau_peak_at", "tau_sq", "tau_tv", "tau_last", "fault_max", "last_outside")
(A_MAX_LATE, A_SQ_LATE, A_MAX, A_MARGIN, A_OVER, A_SIGN0, A_TAU_MAX, A_TAU_AT, A_TAU_SQ,
 A_TV, A_TAU_LAST, A_FAULT, A_OUTSIDE) = range(len(JOINT_ROWS))
# then the scalars
SCALARS = ("steps", "weight", "weight_late", "steps_late", "steps_fault", "z_sq", "z_sq_late",
           "w_sq")
S_STEPS, S_W, S_W_LATE, S_N_LATE, S_N_FAULT, S_Z2, S_Z2_LATE, S_W2 = range(len(SCALARS))
# the constants of a run's metrics
CONSTANTS = ("late_from", "band", "fault_from", "fault_to", "w1", "w2")
K_LATE, K_BAND, K_FAULT_FROM, K_FAULT_TO, K_W1, K_W2 = range(len(CONSTANTS))

#: how much earlier than T_s (or a fault's onset) a step still counts as after it: the
#: grid's floating-point times land a rounding error either side of the instants
TIME_SLACK = 1e-12


def size(n: int) -> int:
    """The accumulator's length for an n-joint run."""
    return len(JOINT_ROWS) * n + len(SCALARS)


def blank(n: int) -> np.ndarray:
    """A fresh accumulator (nothing committed): maxima at -1 (every tracked value is >= 0,
    so the first step sets them), the margin at +inf, no step outside the band (-1)."""
    acc = np.zeros(size(n))
    joint = acc[:len(JOINT_ROWS) * n].reshape(len(JOINT_ROWS), n)
    joint[[A_MAX_LATE, A_MAX, A_TAU_MAX, A_FAULT, A_OUTSIDE]] = -1.0
    joint[A_MARGIN] = np.inf
    joint[A_TAU_AT] = np.nan
    return acc


def constants(settle_time: float, band: float, fault_onset: float | None,
              fault_window: float, weights) -> np.ndarray:
    """The metric constants of a run: T_s, the settling band, the window of
    ``fault_window`` seconds from the last fault's onset (None: no fault, an empty window)
    and the performance weights (w1, w2) of z = [w1 x1; w2 x2]."""
    out = np.zeros(len(CONSTANTS))
    out[K_LATE] = settle_time - TIME_SLACK
    out[K_BAND] = band
    if fault_onset is None:
        out[K_FAULT_FROM], out[K_FAULT_TO] = np.inf, -np.inf
    else:
        out[K_FAULT_FROM], out[K_FAULT_TO] = fault_onset - TIME_SLACK, fault_onset + fault_window
    out[K_W1], out[K_W2] = weights
    return out


@kernel
def commit(acc, consts, row, n, k, t, h):
    """Step k (from time ``t``, of length ``h``) into ``acc``: its record ``row`` (the
    ``RECORD_BLOCKS`` at the step's start) counts with weight h. Steps are committed in
    order, from the run's first."""
    s = len(JOINT_ROWS) * n
    first = acc[s + S_STEPS] == 0.0
    late = t >= consts[K_LATE]
    fault = t >= consts[K_FAULT_FROM] and t < consts[K_FAULT_TO]
    w1, w2 = consts[K_W1], consts[K_W2]
    z_sq = 0.0
    w_sq = 0.0
    for i in range(n):
        e = row[R_Q * n + i] - row[R_QD * n + i]
        de = row[R_DQ * n + i] - row[R_DQD * n + i]
        tau = row[R_TAU * n + i]
        w = row[R_W * n + i]
        a = abs(e)
        if late:
            acc[A_MAX_LATE * n + i] = max(acc[A_MAX_LATE * n + i], a)
            acc[A_SQ_LATE * n + i] += h * e * e
        acc[A_MAX * n + i] = max(acc[A_MAX * n + i], a)
        acc[A_MARGIN * n + i] = min(acc[A_MARGIN * n + i], row[R_RHO * n + i] - a)
        if first:
            acc[A_SIGN0 * n + i] = -1.0 if e < 0.0 else 1.0
        acc[A_OVER * n + i] = max(acc[A_OVER * n + i], -acc[A_SIGN0 * n + i] * e)
        if abs(tau) > acc[A_TAU_MAX * n + i]:         # the first instant of the peak
            acc[A_TAU_MAX * n + i] = abs(tau)
            acc[A_TAU_AT * n + i] = t
        acc[A_TAU_SQ * n + i] += h * tau * tau
        if not first:
            acc[A_TV * n + i] += abs(tau - acc[A_TAU_LAST * n + i])
        acc[A_TAU_LAST * n + i] = tau
        if fault:
            acc[A_FAULT * n + i] = max(acc[A_FAULT * n + i], a)
        if a > consts[K_BAND]:
            acc[A_OUTSIDE * n + i] = k
        z_sq += w1 * w1 * e * e + w2 * w2 * de * de
        w_sq += w * w
    acc[s + S_STEPS] += 1.0
    acc[s + S_W] += h
    acc[s + S_Z2] += h * z_sq
    acc[s + S_W2] += h * w_sq
    if late:
        acc[s + S_W_LATE] += h
        acc[s + S_N_LATE] += 1.0
        acc[s + S_Z2_LATE] += h * z_sq
    if fault:
        acc[s + S_N_FAULT] += 1.0


def _per_joint(values: np.ndarray, present: bool) -> list:
    return values.tolist() if present else [None] * values.size


def _rms(sums: np.ndarray, weight: float) -> list:
    return np.sqrt(sums / weight).tolist() if weight > 0 else [None] * sums.size


def _rms_of_sum(total: float, weight: float):
    return math.sqrt(total / weight) if weight > 0 else None


def decode(acc: np.ndarray, n: int, grid: np.ndarray) -> dict:
    """The metrics of ``manipctl.metrics`` that an accumulator holds, by name (per-joint
    lists; None where no step counted); ``grid`` the run's step times (for settling)."""
    rows = acc[:len(JOINT_ROWS) * n].reshape(len(JOINT_ROWS), n)
    scalar = dict(zip(SCALARS, acc[len(JOINT_ROWS) * n:].tolist(), strict=True))
    steps = int(scalar["steps"])
    some = steps > 0
    z_sq, w_sq = scalar["z_sq"], scalar["w_sq"]
    l2 = math.sqrt(z_sq / w_sq) if w_sq > 0 and math.isfinite(z_sq / w_sq) else None
    settling = [None if not some or last + 1 >= steps else float(grid[last + 1])
                for last in rows[A_OUTSIDE].astype(np.int64).tolist()]
    return {
        "max_abs_error_after_Ts": _per_joint(rows[A_MAX_LATE], scalar["steps_late"] > 0),
        "rms_error_after_Ts": _rms(rows[A_SQ_LATE], scalar["weight_late"]),
        "max_abs_error": _per_joint(rows[A_MAX], some),
        "min_funnel_margin_per_joint": _per_joint(rows[A_MARGIN], some),
        "settling_time": settling,
        "overshoot": _per_joint(rows[A_OVER], some),
        "max_abs_torque": _per_joint(rows[A_TAU_MAX], some),
        "peak_torque_time": _per_joint(rows[A_TAU_AT], some),
        "rms_torque": _rms(rows[A_TAU_SQ], scalar["weight"]),
        "control_energy": rows[A_TAU_SQ].tolist(),
        "torque_total_variation": rows[A_TV].tolist(),
        "l2_gain_ratio": l2,
        "z_rms": _rms_of_sum(z_sq, scalar["weight"]),
        "z_rms_after_Ts": _rms_of_sum(scalar["z_sq_late"], scalar["weight_late"]),
        "max_abs_error_fault_window": _per_joint(rows[A_FAULT], scalar["steps_fault"] > 0),
        "steps_committed": steps,
    }
