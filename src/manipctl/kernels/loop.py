"""The closed loop: fixed-step classical RK4 of plant and controller state.

``advance`` is a template: the functions on the law's call path (``TEMPLATE``) call the
control law and the plant dynamics by the global names of ``OPS``, which this module leaves
unbound. ``bind(jit, law=..., ...)`` rebuilds them from their code in a namespace where
those names are an engine's dispatch functions (``manipctl.engine``: compiled, so numba
inlines the law into the RK4 stage whether it ships with manipctl or lives in a user's
file) or plain Python functions (the interpreted loop of a Python law). One source, both
loops.

State y = [q, q', s] with s the controller's own state (the letter's eta, for example).

Continuous control (the letter's setting): the law is evaluated at every RK4 stage and
s is integrated with the plant. Sampled-data control: at the steps whose
``Schedule.flags`` carry SAMPLE the law is evaluated once on the measured state (noise,
quantization), s is advanced by forward Euler over the sample period, and the command is
held (ZOH) until the next sample, optionally one sample late (computation delay).

The applied torque is  tau = L(t) o sat(tau_n) + tau_bar(t),  and the arm obeys eq. (1):
    H(q) q'' + C(q, q') q' + G(q) = tau + d(t).

Every signal is evaluated with the step's midpoint as its activity time, so a grid aligned
to the scenario's discontinuities sees each piece of a piecewise signal on its own steps.

``advance`` runs steps [k_begin, k_end) and keeps everything it needs to continue in the
``Carry`` and the ``Work`` buffers (the last step's end point signals, the trig tables), so
the caller may run it in chunks with the same buffers.

The record (one row per ``Record.every`` steps, at the step start) is laid out by
``record_layout``: blocks of n columns q, q', q_d, q_d', tau_n (commanded), w (the lumped
disturbance of eq. (2)), rho, then the law's k recorded signals, then its m state values.
The row is built at every step (``Record.row``) and, once the step is taken, committed to
the run's metrics (``online.commit``): the metrics do not depend on how often a row is
kept.

The step's bookkeeping and formulas (the carry's layout, the step flags, the re-sync of the
trig tables, the RK4 update, the divergence test, the events) are ``kernels.step``'s, shared
with the lock-step batch loop (the drivers import them from there); the signal terms and the
funnel are those of ``kernels.signals`` and ``kernels.funnel``.

Imports: numpy and ``kernels`` (bundles, funnel, jit, linalg, online, signals, step) only.
Used by the engines ``manipctl.engine`` generates (``bind``), ``kernels.batch_loop``,
``kernels.policy`` and the drivers (``manipctl.simulation`` and its siblings: the
constants, ``workspace``, ``record_layout``; the template bound in Python for a Python
law).
"""

import types
from collections import namedtuple

import numpy as np

from . import funnel, online, signals
from .bundles import NEEDS_CORIOLIS, NEEDS_GRAVITY, LawInput, LawOutput, Scratch
from .jit import kernel, rebind
from .linalg import cholesky_solve
from .online import (  # the record's blocks: laid out where the metrics read them
    N_RECORD_BLOCKS,
    R_DQ,
    R_DQD,
    R_Q,
    R_QD,
    R_RHO,
    R_TAU,
    R_W,
)
from .step import (  # the carry, the flags and the step's formulas, for the drivers too
    C_SAMPLE,
    C_STEP,
    DIVERGED,
    F_SYNC_H,
    H_APPLIED,
    H_PENDING,
    H_SIGNALS,
    LEFT_FUNNEL,
    SAMPLE,
    diverged,
    divergence_joint,
    event,
    first_violation,
    measured,
    next_sync,
    resync,
    rk4_stage,
    rk4_update,
    sync_length,
)
from .vmath import clamp

# rows of a time-signal slot: everything that depends on t alone (the reference and its
# two rates, the disturbance, the effectiveness, the additive torque, the funnel and its rate)
S_QR, S_VR, S_AR, S_D, S_L, S_TBAR, S_RHO, S_DRHO = range(8)
N_SIGNAL_ROWS = 8



@kernel
def record_columns(n, k):
    """(first column of the law's k signals, first column of its state) in a record row of
    an n-joint run: the one definition of the layout, for ``record`` and the reader."""
    signals_at = N_RECORD_BLOCKS * n
    return signals_at, signals_at + k * n


def record_layout(n: int, k: int, m: int) -> tuple[int, int, int]:
    """(first column of the law's signals, first column of its state, row width) of a
    record of an n-joint run whose law records k signals and has m state values."""
    signals_at, state_at = record_columns.py_func(n, k)
    return signals_at, state_at, state_at + m


# Work.vec rows and Work.mat slices
(V_QR, V_VR, V_AR, V_RHO, V_DRHO, V_TAU, V_B, V_B0, V_G0, V_RHS, V_QDD, V_TMP, V_QM,
 V_VM) = range(14)
N_VEC = 14
M_H, M_H0, M_CHOL, M_C0, M_LAW = range(5)
N_MAT = 5

#: The buffers ``advance`` works in (``workspace`` allocates them once per run).
Work = namedtuple("Work", ["stages", "yt", "slots", "vec", "mat", "scratch", "ds",
                           "law_signals", "trig", "y"])


def workspace(n: int, m: int, k: int, scratch_rows: int, signal_tables,
              regressor: int = 0) -> Work:
    """The buffers of one run: n joints, m controller states, k law signals,
    ``scratch_rows`` rows of law scratch; ``signal_tables`` the reference, disturbance,
    effectiveness and additive tables (each gets its trig table); ``regressor`` the
    columns of the law's regressor buffer ``y`` (n x p; 0 for a law without one)."""
    size = 2 * n + m
    trig = tuple(np.zeros((rows.shape[0], signals.TRIG_WIDTH)) for rows in signal_tables)
    return Work(stages=np.zeros((4, size)), yt=np.zeros(size),
                slots=np.zeros((3, N_SIGNAL_ROWS, n)), vec=np.zeros((N_VEC, n)),
                mat=np.zeros((N_MAT, n, n)), scratch=np.zeros((max(scratch_rows, 1), n)),
                ds=np.zeros(m), law_signals=np.zeros((k, n)), trig=trig,
                y=np.zeros((n, regressor)))


#: the functions the template calls by name, bound by ``bind``:
#:   law(kind, g, inp, s, out, work) and law_routine (the same, compiled once and called:
#:   the sampled-data path), dynamics(plant, q, v, H, b) (H and C q' + G), dynamics_pair(a,
#:   b, q, v, Ha, ba, Hb, bb) (the actual and nominal plants together), coriolis(plant, q,
#:   v, C), gravity(plant, q, G)
OPS = ("law", "law_routine", "dynamics", "dynamics_pair", "coriolis", "gravity")
#: the template's functions (those on the law's call path), rebuilt by ``bind``
TEMPLATE = ("law_terms", "stage", "record", "sample", "advance")


def _unbound(*args):
    raise RuntimeError("kernels.loop: the template is unbound; use bind(...).advance")


law = law_routine = dynamics = dynamics_pair = coriolis = gravity = _unbound


def bind(jit=None, **ops) -> types.SimpleNamespace:
    """The template's functions with ``ops`` (every name of ``OPS``) as their globals,
    each passed through ``jit`` (a numba decorator; None: plain Python)."""
    return rebind(globals(), TEMPLATE, OPS, ops, jit)


# ---------------------------------------------------------------------- the step
@kernel
def _time_signals(t, t_act, sig, trig, slots, j):
    """Everything that depends on time alone, into ``slots[j]`` (once per distinct time);
    the sine terms come from the step's ``trig`` tables at stage time ``j``."""
    sl = slots[j]
    ref_trig, dist_trig, loe_trig, add_trig = trig
    signals.value_and_derivatives_at_stage(sig.reference, ref_trig, j, t, t_act,
                                           sl[S_QR], sl[S_VR], sl[S_AR])
    signals.value_at_stage(sig.disturbance, dist_trig, j, t, t_act, sl[S_D])
    signals.value_at_stage(sig.effectiveness, loe_trig, j, t, t_act, sl[S_L])
    signals.value_at_stage(sig.additive, add_trig, j, t, t_act, sl[S_TBAR])
    funnel.rho_and_rate(sig.funnel, t, sl[S_RHO], sl[S_DRHO])


@kernel
def _step_trig(sig, trig, exact, t0, hk, h_rot):
    ref_trig, dist_trig, loe_trig, add_trig = trig
    if exact:
        signals.trig_exact(sig.reference, t0, hk, h_rot, ref_trig)
        signals.trig_exact(sig.disturbance, t0, hk, h_rot, dist_trig)
        signals.trig_exact(sig.effectiveness, t0, hk, h_rot, loe_trig)
        signals.trig_exact(sig.additive, t0, hk, h_rot, add_trig)
    else:
        signals.trig_advance(sig.reference, ref_trig)
        signals.trig_advance(sig.disturbance, dist_trig)
        signals.trig_advance(sig.effectiveness, loe_trig)
        signals.trig_advance(sig.additive, add_trig)


@kernel
def law_bundles(t, q, v, tau, work, model):
    """The law's input, output and scratch bundles at time t and state (q, v): views of
    ``work`` (the signals of the time slot loaded, the nominal terms computed) and the
    nominal plant ``model``, its torque into ``tau``."""
    vec, mat = work.vec, work.mat
    inp = LawInput(t, q, v, vec[V_QR], vec[V_VR], vec[V_AR], vec[V_RHO], vec[V_DRHO],
                   mat[M_H0], vec[V_B0], mat[M_C0], vec[V_G0], model)
    return (inp, LawOutput(tau, work.ds, work.law_signals),
            Scratch(work.scratch, mat[M_LAW], work.y))


@kernel
def _load_slot(slots, j, vec):
    """The reference, its rates and the funnel of time slot ``j`` into ``vec``."""
    for i in range(vec.shape[1]):
        vec[V_QR, i] = slots[j, S_QR, i]
        vec[V_VR, i] = slots[j, S_VR, i]
        vec[V_AR, i] = slots[j, S_AR, i]
        vec[V_RHO, i] = slots[j, S_RHO, i]
        vec[V_DRHO, i] = slots[j, S_DRHO, i]


def law_terms(nominal, ctrl, q, v, vec, mat):
    """The nominal terms beyond H0 and b0 that the law declared it needs."""
    if ctrl.needs & NEEDS_CORIOLIS:
        coriolis(nominal, q, v, mat[M_C0])
    if ctrl.needs & NEEDS_GRAVITY:
        gravity(nominal, q, vec[V_G0])


def stage(plants, ctrl, t, q, v, s, stages, st, sampled, slots, j, check_funnel,
          tau_limit, held, work):
    """stages[st] = f(t, y) for y = [q, v, s], with the time signals ``slots[j]``.

    No view or temporary is created per stage but the law's input and output bundles
    (structs of views of ``work``). Returns the first joint outside the funnel (looked for
    only when ``check_funnel``), or -1.
    """
    vec, mat = work.vec, work.mat
    qr, rho = vec[V_QR], vec[V_RHO]
    tau_n, b, b0, rhs, qdd = vec[V_TAU], vec[V_B], vec[V_B0], vec[V_RHS], vec[V_QDD]
    h, h0 = mat[M_H], mat[M_H0]
    n = q.size
    m = s.size
    _load_slot(slots, j, vec)
    outside = -1
    if check_funnel:
        for i in range(n):
            if abs(q[i] - qr[i]) >= rho[i]:
                outside = i
                break
    if outside >= 0 and ctrl.uses_funnel:
        return outside

    if sampled:
        for i in range(n):
            tau_n[i] = held[H_APPLIED, i]
        for i in range(m):
            stages[st, 2 * n + i] = 0.0
        dynamics(plants.actual, q, v, h, b)
    else:
        dynamics_pair(plants.actual, plants.nominal, q, v, h, b, h0, b0)
        law_terms(plants.nominal, ctrl, q, v, vec, mat)
        inp, out, scratch = law_bundles(t, q, v, tau_n, work, plants.nominal)
        law(ctrl.kind, ctrl.gains, inp, s, out, scratch)
        for i in range(m):
            stages[st, 2 * n + i] = work.ds[i]

    for i in range(n):
        cmd = clamp(tau_n[i], -tau_limit[i], tau_limit[i])
        rhs[i] = slots[j, S_L, i] * cmd + slots[j, S_TBAR, i] + slots[j, S_D, i] - b[i]
    cholesky_solve(h, rhs, mat[M_CHOL], qdd)
    for i in range(n):
        stages[st, i] = v[i]
        stages[st, n + i] = qdd[i]

    return outside


def record(plants, row, q, v, s, sampled, held, work):
    """The step's record ``row`` (its start: ``record_layout``), from what stage 0 of the
    step left in the buffers: built at every step, for the metrics (``online.commit``),
    and kept in the record at the steps it keeps.

    Kept out of ``stage`` so that the stage is compiled once, not once with and once
    without recording (the copy then crowds the instruction cache)."""
    vec, mat = work.vec, work.mat
    law_signals = work.law_signals
    tau_n, b0, rhs, qdd, tmp = vec[V_TAU], vec[V_B0], vec[V_RHS], vec[V_QDD], vec[V_TMP]
    h0 = mat[M_H0]
    n = q.size
    k = law_signals.shape[0]
    if sampled:                 # the stage used the held command: no nominal terms, no law
        for r in range(k):
            for i in range(n):
                law_signals[r, i] = held[H_SIGNALS + r, i]
        dynamics(plants.nominal, q, v, h0, b0)
    for i in range(n):
        rhs[i] = tau_n[i] - b0[i]
    cholesky_solve(h0, rhs, mat[M_CHOL], tmp)
    for i in range(n):
        row[R_Q * n + i] = q[i]
        row[R_DQ * n + i] = v[i]
        row[R_QD * n + i] = vec[V_QR, i]
        row[R_DQD * n + i] = vec[V_VR, i]
        row[R_TAU * n + i] = tau_n[i]
        row[R_W * n + i] = qdd[i] - tmp[i]
        row[R_RHO * n + i] = vec[V_RHO, i]
    signals_at, state_at = record_columns(n, k)
    for r in range(k):
        for i in range(n):
            row[signals_at + r * n + i] = law_signals[r, i]
    for i in range(s.size):
        row[state_at + i] = s[i]


def sample(plants, ctrl, t, y, slots, sched, j_noise, held, work, s):
    """One controller sample on the measured state (noise, quantization), from slot 0.
    ``s`` is the view of the controller state in ``y``: it first takes the forward-Euler
    step of the last sample's rate (kept in ``work.ds``, zero before the first sample), so
    that it is held, like the command, from one sample to the next (the record shows the
    state the command was computed from). Returns a joint outside the funnel (measured) or
    -1."""
    vec, mat = work.vec, work.mat
    qm, vm, qr, rho = vec[V_QM], vec[V_VM], vec[V_QR], vec[V_RHO]
    b0, cmd = vec[V_B0], vec[V_TMP]
    h0 = mat[M_H0]
    noise, quantization = sched.noise, sched.quantization
    law_signals = work.law_signals
    n = qm.size
    for i in range(s.size):
        s[i] += sched.sample_period * work.ds[i]
        work.ds[i] = 0.0                  # taken (a sample that stops takes no other)
    for i in range(n):
        qm[i] = measured(y[i], noise[j_noise, i], quantization[i])
        vm[i] = measured(y[n + i], noise[j_noise, n + i], quantization[n + i])
    _load_slot(slots, 0, vec)
    if ctrl.uses_funnel:
        for i in range(n):
            if abs(qm[i] - qr[i]) >= rho[i]:
                return i
    dynamics(plants.nominal, qm, vm, h0, b0)
    law_terms(plants.nominal, ctrl, qm, vm, vec, mat)
    inp, out, scratch = law_bundles(t, qm, vm, cmd, work, plants.nominal)
    law_routine(ctrl.kind, ctrl.gains, inp, s, out, scratch)
    for i in range(n):
        if sched.delay > 0:
            held[H_APPLIED, i] = held[H_PENDING, i]
            held[H_PENDING, i] = cmd[i]
        else:
            held[H_APPLIED, i] = cmd[i]
        for r in range(law_signals.shape[0]):
            held[H_SIGNALS + r, i] = law_signals[r, i]
    return -1


def advance(plants, ctrl, sig, sched, carry, rec, work, k_begin, k_end):
    """Advance steps [k_begin, k_end) of the run whose buffers are ``carry`` and ``work``
    (``workspace(...)``); a run starts at step 0 with fresh buffers and continues from
    what they hold."""
    y, held, counters, fcarry = carry.y, carry.held, carry.counters, carry.fcarry
    t_grid, step_flags, tau_limit = sched.t, sched.flags, sched.tau_limit
    n = plants.actual.header[1]
    size = y.size
    stages, yt, slots, trig = work.stages, work.yt, work.slots, work.trig
    vec = work.vec
    qr, rho, qm = vec[V_QR], vec[V_RHO], vec[V_QM]
    yq, yv, ys = yt[:n], yt[n:2 * n], yt[2 * n:]
    y_s = y[2 * n:]
    sampled = sched.sample_period > 0.0
    every = rec.every
    # 4 RK4 stages and 3 stage times, read from the buffers' shapes rather than written as
    # constants: LLVM then keeps one copy of the (large, inlined) stage instead of unrolling
    # it four times, and the loop's hot code fits the instruction cache.
    n_stages, n_slots = stages.shape[0], slots.shape[0]
    for k in range(k_begin, k_end):
        counters[C_STEP] = k
        t0 = t_grid[k]
        hk = t_grid[k + 1] - t0
        tm = signals.stage_time(t0, hk, 1)         # the midpoint: the signals' activity time
        refresh, exact = resync(k, step_flags[k], t0, hk, fcarry[F_SYNC_H])
        if exact:
            k_next = next_sync(k, t_grid.size - 1)
            fcarry[F_SYNC_H] = sync_length(t_grid[k_next], t0, k_next, k)
        _step_trig(sig, trig, exact, t0, hk, fcarry[F_SYNC_H])
        first = 0
        if not refresh:
            first = 1                       # t0 is the last step's t0 + h: reuse its signals
            for r in range(N_SIGNAL_ROWS):
                for i in range(n):
                    slots[0, r, i] = slots[2, r, i]
        for jj in range(first, n_slots):
            _time_signals(signals.stage_time(t0, hk, jj), tm, sig, trig, slots, jj)
        if sampled and step_flags[k] & SAMPLE:
            j = counters[C_SAMPLE]
            bad = sample(plants, ctrl, t0, y, slots, sched, j, held, work, y_s)
            counters[C_SAMPLE] = j + 1
            if bad >= 0:                   # the measured error is outside: the law is undefined
                first_violation(counters, fcarry, k, bad, qm[bad] - qr[bad], rho[bad])
                event(counters, fcarry, LEFT_FUNNEL, k, bad, qm[bad] - qr[bad], rho[bad])
                return
        recording = k % every == 0
        rec_k = k // every
        for st in range(n_stages):
            c, j = rk4_stage(st)
            if st == 0:
                for i in range(size):
                    yt[i] = y[i]
                ts = t0
            else:
                for i in range(size):
                    yt[i] = y[i] + c * hk * stages[st - 1, i]
                ts = t0 + c * hk
            # every step start is checked (first violation); the other stages only when
            # leaving the funnel stops the run
            bad = stage(plants, ctrl, ts, yq, yv, ys, stages, st, sampled, slots, j,
                        st == 0 or ctrl.uses_funnel, tau_limit, held, work)
            if bad >= 0:
                x1 = yt[bad] - qr[bad]
                first_violation(counters, fcarry, k, bad, x1, rho[bad])
                if ctrl.uses_funnel:
                    event(counters, fcarry, LEFT_FUNNEL, k, bad, x1, rho[bad])
                    return
            if st == 0:
                record(plants, rec.row, yq, yv, ys, sampled, held, work)
                if recording:
                    for i in range(rec.row.size):
                        rec.rows[rec_k, i] = rec.row[i]
        blown = -1
        for i in range(size):
            y[i] = rk4_update(y[i], hk, stages[0, i], stages[1, i], stages[2, i], stages[3, i])
        for i in range(size):
            if diverged(y[i]) and blown < 0:
                blown = i
        if blown >= 0:
            event(counters, fcarry, DIVERGED, k, divergence_joint(blown, vec[V_TAU]), np.nan,
                  np.nan)
            return
        online.commit(rec.metrics, rec.constants, rec.row, n, k, t0, hk)   # the step counts
