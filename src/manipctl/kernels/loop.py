"""The closed loop: fixed-step classical RK4 of plant and controller state.

State y = [q, q', s] with s the controller's own state (eta for the letter's law).

Continuous control (the letter's setting): the law is evaluated at every RK4 stage and
s is integrated with the plant. Sampled-data control: at the steps whose
``step_flags`` carry SAMPLE the law is evaluated once on the measured state (noise, quantization),
s is advanced by forward Euler over the sample period, and the command is held (ZOH)
until the next sample, optionally one sample late (computation delay).

The applied torque is  tau = L(t) o sat(tau_n) + tau_bar(t),  and the arm obeys eq. (1):
    H(q) q'' + C(q, q') q' + G(q) = tau + d(t).

Every signal is evaluated with the step's midpoint as its activity time, so a grid aligned
to the scenario's discontinuities sees each piece of a piecewise signal on its own steps.

The kernel advances steps [k_begin, k_end) and keeps everything it needs to continue in
``y``, ``held``, ``counters``, ``fcarry`` and the workspace ``work`` (the last step's end
point signals, the trig tables), so the caller may run it in chunks with the same buffers.

Record row layout (width 8 n + m), one row per ``record_every`` steps, at the step start:
    q, q', q_d, q_d', tau_n (commanded), w (lumped disturbance, eq. (2)), aux, rho, s
"""

import numpy as np

from . import control, funnel, plant, signals
from .jit import entry_no_refcount, kernel
from .linalg import cholesky_solve

OK = 0
LEFT_FUNNEL = 1
DIVERGED = 2

# counters (int64): status, event step, event joint, sample index,
#                   first violation step, first violation joint
C_STATUS, C_EVENT_STEP, C_EVENT_JOINT, C_SAMPLE, C_FIRST_STEP, C_FIRST_JOINT = range(6)
N_COUNTERS = 6
# fcarry (float64): event x1, event rho, first-violation x1, first-violation rho,
#                   step length the sine terms are rotated by (set at each synchronisation)
F_EVENT_X1, F_EVENT_RHO, F_FIRST_X1, F_FIRST_RHO, F_SYNC_H = range(5)
N_FCARRY = 5
# held (float64, 3 x n): applied command, pending (delayed) command, aux at the last sample
H_APPLIED, H_PENDING, H_AUX = range(3)

DIVERGENCE_LIMIT = 1e8

# step flags (bits)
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

# rows of a time-signal slot: everything that depends on t alone
_QR, _VR, _AR, _D, _L, _TBAR, _RHO = range(7)
N_SIGNAL_ROWS = 7


@kernel
def _time_signals(t, t_act, ref_rows, dist_rows, loe_rows, add_rows, trig, funnel_table,
                  slots, j):
    """Everything that depends on time alone, into ``slots[j]`` (once per distinct time);
    the sine terms come from the step's ``trig`` tables at stage time ``j``."""
    sl = slots[j]
    ref_trig, dist_trig, loe_trig, add_trig = trig
    signals.value_and_derivatives_at_stage(ref_rows, ref_trig, j, t, t_act,
                                           sl[_QR], sl[_VR], sl[_AR])
    signals.value_at_stage(dist_rows, dist_trig, j, t, t_act, sl[_D])
    signals.value_at_stage(loe_rows, loe_trig, j, t, t_act, sl[_L])
    signals.value_at_stage(add_rows, add_trig, j, t, t_act, sl[_TBAR])
    funnel.rho(funnel_table, t, sl[_RHO])


@kernel
def _step_trig(ref_rows, dist_rows, loe_rows, add_rows, trig, exact, t0, hk, h_rot):
    ref_trig, dist_trig, loe_trig, add_trig = trig
    if exact:
        signals.trig_exact(ref_rows, t0, hk, h_rot, ref_trig)
        signals.trig_exact(dist_rows, t0, hk, h_rot, dist_trig)
        signals.trig_exact(loe_rows, t0, hk, h_rot, loe_trig)
        signals.trig_exact(add_rows, t0, hk, h_rot, add_trig)
    else:
        signals.trig_advance(ref_rows, ref_trig)
        signals.trig_advance(dist_rows, dist_trig)
        signals.trig_advance(loe_rows, loe_trig)
        signals.trig_advance(add_rows, add_trig)


@kernel
def _stage(t, q, v, s, stages, st, sampled, slots, j, act, nom,
           ctrl_kind, ctrl_p, check_funnel, stop_outside_funnel, tau_limit, held, vecs, mats,
           sv, ds, aux):
    """stages[st] = f(t, y) for y = [q, v, s], with the time signals ``slots[j]``.

    All arrays are allocated once by ``run`` (``vecs``, ``mats``: tuples of work arrays): no
    view or temporary is created per stage. Returns the first joint outside the funnel
    (looked for only when ``check_funnel``), or -1.
    """
    act_i, act_f, act_ws = act
    nom_i, nom_f, nom_ws = nom
    qr, vr, ar, rho, tau_n, b, b0, rhs, qdd, tmp = vecs
    h, h0, chol, sm = mats
    n = q.size
    m = s.size
    for i in range(n):
        qr[i] = slots[j, _QR, i]
        vr[i] = slots[j, _VR, i]
        ar[i] = slots[j, _AR, i]
        rho[i] = slots[j, _RHO, i]
    outside = -1
    if check_funnel:
        for i in range(n):
            if abs(q[i] - qr[i]) >= rho[i]:
                outside = i
                break
    if outside >= 0 and stop_outside_funnel:
        return outside

    if sampled:
        for i in range(n):
            tau_n[i] = held[H_APPLIED, i]
        for i in range(m):
            stages[st, 2 * n + i] = 0.0
        plant.mass_matrix_and_bias(act_i, act_f, q, v, act_ws, h, b)
    else:
        plant.mass_matrix_and_bias_pair(act_i, act_f, act_ws, nom_i, nom_f, nom_ws, q, v,
                                        h, b, h0, b0)
        control.evaluate(ctrl_kind, ctrl_p, t, q, v, qr, vr, ar, rho, s, h0, b0,
                         nom_i, nom_f, nom_ws, sv, sm, tau_n, ds, aux)
        for i in range(m):
            stages[st, 2 * n + i] = ds[i]

    for i in range(n):
        cmd = min(max(tau_n[i], -tau_limit[i]), tau_limit[i])
        rhs[i] = slots[j, _L, i] * cmd + slots[j, _TBAR, i] + slots[j, _D, i] - b[i]
    cholesky_solve(h, rhs, chol, qdd)
    for i in range(n):
        stages[st, i] = v[i]
        stages[st, n + i] = qdd[i]

    return outside


@kernel
def _record(rec, rec_k, q, v, s, sampled, nom, held, vecs, mats, aux):
    """Row ``rec_k`` of the record, from what stage 0 of the step left in the buffers.

    Kept out of ``_stage`` so that the stage is compiled once, not once with and once
    without recording (the copy then crowds the instruction cache)."""
    nom_i, nom_f, nom_ws = nom
    qr, vr, ar, rho, tau_n, b, b0, rhs, qdd, tmp = vecs
    h, h0, chol, sm = mats
    n = q.size
    if sampled:                 # the stage used the held command: no nominal terms, no aux
        for i in range(n):
            aux[i] = held[H_AUX, i]
        plant.mass_matrix_and_bias(nom_i, nom_f, q, v, nom_ws, h0, b0)
    for i in range(n):
        rhs[i] = tau_n[i] - b0[i]
    cholesky_solve(h0, rhs, chol, tmp)
    for i in range(n):
        rec[rec_k, i] = q[i]
        rec[rec_k, n + i] = v[i]
        rec[rec_k, 2 * n + i] = qr[i]
        rec[rec_k, 3 * n + i] = vr[i]
        rec[rec_k, 4 * n + i] = tau_n[i]
        rec[rec_k, 5 * n + i] = qdd[i] - tmp[i]
        rec[rec_k, 6 * n + i] = aux[i]
        rec[rec_k, 7 * n + i] = rho[i]
    for i in range(s.size):
        rec[rec_k, 8 * n + i] = s[i]


@kernel
def _sample(t, y, slots, sample_period, noise, j_noise, quantization, delay,
            nom_i, nom_f, nom_ws, ctrl_kind, ctrl_p, stop_outside_funnel, held,
            qm, vm, qr, vr, ar, rho, cmd, b0, h0, sm, sv, ds, aux, s):
    """One controller sample on the measured state (noise, quantization), from slot 0.
    ``s`` is the view of the controller state in ``y``. Returns a joint outside the funnel
    (measured) or -1."""
    n = qm.size
    m = s.size
    for i in range(n):
        qm[i] = y[i] + noise[j_noise, i]
        vm[i] = y[n + i] + noise[j_noise, n + i]
        if quantization[i] > 0.0:
            qm[i] = np.round(qm[i] / quantization[i]) * quantization[i]
        if quantization[n + i] > 0.0:
            vm[i] = np.round(vm[i] / quantization[n + i]) * quantization[n + i]
        qr[i] = slots[0, _QR, i]
        vr[i] = slots[0, _VR, i]
        ar[i] = slots[0, _AR, i]
        rho[i] = slots[0, _RHO, i]
    if stop_outside_funnel:
        for i in range(n):
            if abs(qm[i] - qr[i]) >= rho[i]:
                return i
    plant.mass_matrix_and_bias(nom_i, nom_f, qm, vm, nom_ws, h0, b0)
    control.evaluate_routine(ctrl_kind, ctrl_p, t, qm, vm, qr, vr, ar, rho, s, h0, b0,
                             nom_i, nom_f, nom_ws, sv, sm, cmd, ds, aux)
    for i in range(m):
        s[i] += sample_period * ds[i]
    for i in range(n):
        if delay > 0:
            held[H_APPLIED, i] = held[H_PENDING, i]
            held[H_PENDING, i] = cmd[i]
        else:
            held[H_APPLIED, i] = cmd[i]
        held[H_AUX, i] = aux[i]
    return -1


@kernel
def _first_violation(counters, fcarry, step, joint, x1, rho):
    """Remember the first step at which a joint was found outside the funnel."""
    if counters[C_FIRST_STEP] < 0:
        counters[C_FIRST_STEP] = step
        counters[C_FIRST_JOINT] = joint
        fcarry[F_FIRST_X1] = x1
        fcarry[F_FIRST_RHO] = rho


@kernel
def _event(counters, fcarry, status, step, joint, x1, rho):
    counters[C_STATUS] = status
    counters[C_EVENT_STEP] = step
    counters[C_EVENT_JOINT] = joint
    fcarry[F_EVENT_X1] = x1
    fcarry[F_EVENT_RHO] = rho


def workspace(n: int, m: int, signal_tables):
    """The buffers ``run`` works in, allocated once by the caller (``run`` allocates nothing).

    ``signal_tables``: the reference, disturbance, effectiveness and additive tables, in the
    order ``run`` takes them (each gets its trig table)."""
    size = 2 * n + m
    trig = tuple(np.zeros((rows.shape[0], signals.TRIG_WIDTH)) for rows in signal_tables)
    return (np.zeros((4, size)), np.zeros(size), np.zeros((3, N_SIGNAL_ROWS, n)),
            np.zeros((13, n)), np.zeros((4, n, n)), np.zeros((8, n)), np.zeros(m), trig)


@entry_no_refcount
def run(act_i, act_f, act_ws, nom_i, nom_f, nom_ws,
        ctrl_kind, ctrl_p, stop_outside_funnel,
        funnel_table, ref_rows, dist_rows, loe_rows, add_rows,
        t_grid, step_flags, sample_period, noise, quantization, delay, tau_limit,
        y, held, counters, fcarry, k_begin, k_end, record_every, rec, work):
    """Advance steps [k_begin, k_end). ``work`` is ``workspace(n, m, tables)``; a run starts
    at step 0 with fresh buffers and continues from what they hold."""
    n = act_i[1]
    size = y.size
    stages, yt, slots, vw, mw, sv, ds, trig = work
    yq, yv, ys = yt[:n], yt[n:2 * n], yt[2 * n:]
    y_s = y[2 * n:]
    qr, vr, ar, rho, tau_n, b, b0, rhs = vw[0], vw[1], vw[2], vw[3], vw[4], vw[5], vw[6], vw[7]
    qdd, tmp, qm, vm, aux = vw[8], vw[9], vw[10], vw[11], vw[12]
    h, h0, chol, sm = mw[0], mw[1], mw[2], mw[3]
    act = (act_i, act_f, act_ws)
    nom = (nom_i, nom_f, nom_ws)
    vecs = (qr, vr, ar, rho, tau_n, b, b0, rhs, qdd, tmp)
    mats = (h, h0, chol, sm)
    sampled = sample_period > 0.0
    # 4 RK4 stages and 3 stage times, read from the buffers' shapes rather than written as
    # constants: LLVM then keeps one copy of the (large, inlined) stage instead of unrolling
    # it four times, and the loop's hot code fits the instruction cache.
    n_stages, n_slots = stages.shape[0], slots.shape[0]
    for k in range(k_begin, k_end):
        t0 = t_grid[k]
        hk = t_grid[k + 1] - t0
        tm = t0 + 0.5 * hk
        refresh = k == 0 or step_flags[k] & REFRESH
        # the grid's rounding moves a step length by an ulp or two of t
        same_step = abs(hk - fcarry[F_SYNC_H]) <= 8.0 * EPS * (abs(t0) + hk)
        exact = refresh or k % SYNC_EVERY == 0 or not same_step
        if exact:
            k_next = min(k + SYNC_EVERY - k % SYNC_EVERY, t_grid.size - 1)
            fcarry[F_SYNC_H] = (t_grid[k_next] - t0) / (k_next - k)
        _step_trig(ref_rows, dist_rows, loe_rows, add_rows, trig, exact, t0, hk,
                   fcarry[F_SYNC_H])
        first = 0
        if not refresh:
            first = 1                       # t0 is the last step's t0 + h: reuse its signals
            for r in range(N_SIGNAL_ROWS):
                for i in range(n):
                    slots[0, r, i] = slots[2, r, i]
        for jj in range(first, n_slots):
            _time_signals(t0 + 0.5 * jj * hk, tm, ref_rows, dist_rows, loe_rows, add_rows,
                          trig, funnel_table, slots, jj)
        if sampled and step_flags[k] & SAMPLE:
            j = counters[C_SAMPLE]
            bad = _sample(t0, y, slots, sample_period, noise, j, quantization, delay,
                          nom_i, nom_f, nom_ws, ctrl_kind, ctrl_p, stop_outside_funnel, held,
                          qm, vm, qr, vr, ar, rho, tmp, b0, h0, sm, sv, ds, aux, y_s)
            counters[C_SAMPLE] = j + 1
            if bad >= 0:                   # the measured error is outside: the law is undefined
                _first_violation(counters, fcarry, k, bad, qm[bad] - qr[bad], rho[bad])
                _event(counters, fcarry, LEFT_FUNNEL, k, bad, qm[bad] - qr[bad], rho[bad])
                return
        record = k % record_every == 0
        rec_k = k // record_every
        for st in range(n_stages):
            if st == 0:
                for i in range(size):
                    yt[i] = y[i]
                ts = t0
            else:
                c = 1.0 if st == 3 else 0.5
                for i in range(size):
                    yt[i] = y[i] + c * hk * stages[st - 1, i]
                ts = t0 + c * hk
            j = 0 if st == 0 else (2 if st == 3 else 1)
            # every step start is checked (first violation); the other stages only when
            # leaving the funnel stops the run
            bad = _stage(ts, yq, yv, ys, stages, st, sampled, slots, j, act, nom,
                         ctrl_kind, ctrl_p, st == 0 or stop_outside_funnel,
                         stop_outside_funnel, tau_limit, held, vecs, mats, sv, ds, aux)
            if bad >= 0:
                x1 = yt[bad] - qr[bad]
                _first_violation(counters, fcarry, k, bad, x1, rho[bad])
                if stop_outside_funnel:
                    _event(counters, fcarry, LEFT_FUNNEL, k, bad, x1, rho[bad])
                    return
            if record and st == 0:
                _record(rec, rec_k, yq, yv, ys, sampled, nom, held, vecs, mats, aux)
        finite = True
        for i in range(size):
            y[i] += hk / 6.0 * (stages[0, i] + 2.0 * stages[1, i] + 2.0 * stages[2, i]
                                + stages[3, i])
            if not (abs(y[i]) < DIVERGENCE_LIMIT):
                finite = False
        if not finite:
            _event(counters, fcarry, DIVERGED, k, -1, np.nan, np.nan)
            return
