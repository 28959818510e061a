"""One step of the closed loop, its bookkeeping and its formulas, shared by the single-run
loop (``kernels.loop``) and the lock-step batch (``kernels.batch_loop``).

What a run carries from step to step (``bundles.Carry``: the status, the events, the first
violation, the sample count, the rotation length of the trig tables; the held command), the
step flags of a ``Schedule``, and the step's formulas as scalar kernels: the
re-synchronisation of the trig tables (``resync``, ``next_sync``, ``sync_length``), the RK4
stages and update (``rk4_stage``, ``rk4_update``), the divergence test (``diverged``,
``divergence_joint``), the events (``event``, ``first_violation``) and a sample's measurement
(``measured``).

Imports: numpy and ``kernels.jit`` only. Used by ``kernels.loop`` (which re-exports the
names for the drivers), ``kernels.batch_loop``, ``kernels.batch_signals``, the
Python-driven plants (``simulation.sampled``) and the vector environment.
"""

import numpy as np

from .jit import kernel

OK = 0
LEFT_FUNNEL = 1
DIVERGED = 2

# Carry.counters (int64): status, event step, event joint, sample index,
#                         first violation step, first violation joint, the step being taken
#                         (what names the time of an exception raised in a law)
(C_STATUS, C_EVENT_STEP, C_EVENT_JOINT, C_SAMPLE, C_FIRST_STEP, C_FIRST_JOINT,
 C_STEP) = range(7)
N_COUNTERS = 7
# Carry.fcarry (float64): event x1, event rho, first-violation x1, first-violation rho,
#                         step length the sine terms are rotated by (set at each sync)
F_EVENT_X1, F_EVENT_RHO, F_FIRST_X1, F_FIRST_RHO, F_SYNC_H = range(5)
N_FCARRY = 5
# Carry.held (float64, (2 + k) x n): applied command, pending (delayed) command, and the
# law's k signals at the last sample
H_APPLIED, H_PENDING, H_SIGNALS = range(3)

DIVERGENCE_LIMIT = 1e8

# Schedule.flags (bits)
SAMPLE = 1     # the controller samples at the start of this step
REFRESH = 2    # a signal switches at the start of this step: re-evaluate the time signals

# The sine terms of the signals are advanced along the grid by the angle-addition formulas
# (signals.trig_advance) and recomputed with libm on every step whose index is a multiple of
# SYNC_EVERY, at every switch (REFRESH) and wherever the step length departs from the one
# the rotations use. That length is the mean step up to the next scheduled synchronisation,
# so the rotated times land on the grid's own (rounded) times to a few ulp of t: a 50 Hz
# sine stays within 1.5e-12 (relative) of libm's at the grid times up to t = 10 s, where
# libm's own argument w t carries an ulp of w t, 5e-13. The schedule depends on the step
# index and the grid only, so a run split into chunks gives the same bits as one call.
SYNC_EVERY = 32
EPS = float(np.finfo(np.float64).eps)


@kernel
def resync(k, flags, t0, hk, h_rot):
    """(refresh, exact) of step k, whose ``Schedule.flags`` are ``flags``, start t0 and
    length hk: whether its signals switch at t0 (re-evaluate them), and whether its trig
    tables are recomputed (at a switch, every SYNC_EVERY steps, and where the step length
    departs from the one ``h_rot`` the rotations use) rather than rotated."""
    refresh = k == 0 or flags & REFRESH
    # the grid's rounding moves a step length by an ulp or two of t
    same_step = abs(hk - h_rot) <= 8.0 * EPS * (abs(t0) + hk)
    return refresh, refresh or k % SYNC_EVERY == 0 or not same_step


@kernel
def next_sync(k, last):
    """The step of the next scheduled synchronisation after step k (at most ``last``, the
    grid's last point)."""
    return min(k + SYNC_EVERY - k % SYNC_EVERY, last)


@kernel
def sync_length(t_sync, t0, k_sync, k):
    """The step length the rotations use from step k (at t0) on: the mean step up to the
    next synchronisation, step k_sync at t_sync."""
    return (t_sync - t0) / (k_sync - k)


@kernel
def rk4_stage(st):
    """(c, j) of RK4 stage st: its state is y + c h k_{st-1} at time t0 + c h, the step's
    time slot j."""
    c = 0.0 if st == 0 else (1.0 if st == 3 else 0.5)
    return c, 0 if st == 0 else (2 if st == 3 else 1)


@kernel
def rk4_update(y, h, k1, k2, k3, k4):
    """The classical RK4 update of y over a step h from its four stage rates."""
    return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@kernel
def diverged(x):
    """Whether a state entry blew up: not finite, or beyond DIVERGENCE_LIMIT."""
    return not (abs(x) < DIVERGENCE_LIMIT)


@kernel
def divergence_joint(blown, tau):
    """The joint a divergence is reported on: the first whose command ``tau`` is not finite
    (a law that produced NaN or inf), else that of state entry ``blown``."""
    n = tau.size
    joint = blown % n
    for i in range(n - 1, -1, -1):
        if not np.isfinite(tau[i]):
            joint = i
    return joint


@kernel
def measured(x, noise, step):
    """A state value as the controller measures it: plus its noise, then rounded to the
    encoder's step (none where the step is 0). The compiled sample, the Python-driven
    plants and the vector environment all measure with it."""
    x += noise
    return np.round(x / step) * step if step > 0.0 else x


@kernel
def first_violation(counters, fcarry, step, joint, x1, rho):
    """Remember the first step at which a joint was found outside the funnel."""
    if counters[C_FIRST_STEP] < 0:
        counters[C_FIRST_STEP] = step
        counters[C_FIRST_JOINT] = joint
        fcarry[F_FIRST_X1] = x1
        fcarry[F_FIRST_RHO] = rho


@kernel
def event(counters, fcarry, status, step, joint, x1, rho):
    """Stop the run with ``status`` at ``step`` on ``joint`` (its error and funnel)."""
    counters[C_STATUS] = status
    counters[C_EVENT_STEP] = step
    counters[C_EVENT_JOINT] = joint
    fcarry[F_EVENT_X1] = x1
    fcarry[F_EVENT_RHO] = rho
