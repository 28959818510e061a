"""The closed loop: fixed-step classical RK4 of plant and controller state.

State y = [q, q', s] with s the controller's own state (eta for the letter's law).

Continuous control (the letter's setting): the law is evaluated at every RK4 stage and
s is integrated with the plant. Sampled-data control: at the steps flagged in
``sample_flag`` the law is evaluated once on the measured state (noise, quantization),
s is advanced by forward Euler over the sample period, and the command is held (ZOH)
until the next sample, optionally one sample late (computation delay).

The applied torque is  tau = L(t) o sat(tau_n) + tau_bar(t),  and the arm obeys eq. (1):
    H(q) q'' + C(q, q') q' + G(q) = tau + d(t).

Every signal is evaluated with the step's midpoint as its activity time, so a grid aligned
to the scenario's discontinuities sees each piece of a piecewise signal on its own steps.

The kernel advances steps [k_begin, k_end) and keeps everything it needs to continue in
``y``, ``held``, ``counters`` and ``fcarry``, so the caller may run it in chunks.

Record row layout (width 8 n + m), one row per ``record_every`` steps, at the step start:
    q, q', q_d, q_d', tau_n (commanded), w (lumped disturbance, eq. (2)), aux, rho, s
"""

import numpy as np

from . import control, funnel, plant, signals
from .jit import entry, kernel
from .linalg import cholesky_solve

OK = 0
LEFT_FUNNEL = 1
DIVERGED = 2

# counters (int64): status, event step, event joint, sample index,
#                   first violation step, first violation joint
C_STATUS, C_EVENT_STEP, C_EVENT_JOINT, C_SAMPLE, C_FIRST_STEP, C_FIRST_JOINT = range(6)
N_COUNTERS = 6
# fcarry (float64): event x1, event rho, first-violation x1, first-violation rho
F_EVENT_X1, F_EVENT_RHO, F_FIRST_X1, F_FIRST_RHO = range(4)
N_FCARRY = 4
# held (float64, 3 x n): applied command, pending (delayed) command, aux at the last sample
H_APPLIED, H_PENDING, H_AUX = range(3)

DIVERGENCE_LIMIT = 1e8

# step flags (bits)
SAMPLE = 1     # the controller samples at the start of this step
REFRESH = 2    # a signal switches at the start of this step: re-evaluate the time signals

# rows of a time-signal slot: everything that depends on t alone
_QR, _VR, _AR, _D, _L, _TBAR, _RHO = range(7)
N_SIGNAL_ROWS = 7
# rows of the vector work array
_TAU, _B, _RHS, _QDD, _B0, _TMP, _QM, _VM = range(8)


@kernel
def _time_signals(t, t_act, ref_rows, dist_rows, loe_rows, add_rows, funnel_table, slot):
    """Everything that depends on time alone, evaluated once per distinct stage time."""
    signals.value_and_derivatives(ref_rows, t, t_act, slot[_QR], slot[_VR], slot[_AR])
    signals.value(dist_rows, t, t_act, slot[_D])
    signals.value(loe_rows, t, t_act, slot[_L])
    signals.value(add_rows, t, t_act, slot[_TBAR])
    funnel.rho(funnel_table, t, slot[_RHO])


@kernel
def _stage(t, y, dy, sampled, record, rec_row, sig,
           act_i, act_f, act_ws, nom_i, nom_f, nom_ws,
           ctrl_kind, ctrl_p, stop_outside_funnel, tau_limit,
           held, vec, mat, sv, ds, aux):
    """dy = f(t, y) with the time signals ``sig`` of this stage. Returns the first joint
    outside the funnel, or -1."""
    n = act_i[1]
    m = y.size - 2 * n
    q = y[:n]
    v = y[n:2 * n]
    s = y[2 * n:]
    qr, vr, ar, rho = sig[_QR], sig[_VR], sig[_AR], sig[_RHO]
    outside = -1
    for i in range(n):
        if abs(q[i] - qr[i]) >= rho[i]:
            outside = i
            break
    if outside >= 0 and stop_outside_funnel:
        return outside

    tau_n, b0, h0 = vec[_TAU], vec[_B0], mat[1]
    if sampled:
        tau_n[:] = held[H_APPLIED]
        for i in range(m):
            dy[2 * n + i] = 0.0
        if record:
            aux[:] = held[H_AUX]
            plant.mass_matrix_and_bias(nom_i, nom_f, q, v, nom_ws, h0, b0)
    b, rhs, qdd, h = vec[_B], vec[_RHS], vec[_QDD], mat[0]
    if sampled:
        plant.mass_matrix_and_bias(act_i, act_f, q, v, act_ws, h, b)
    else:
        plant.mass_matrix_and_bias_pair(act_i, act_f, act_ws, nom_i, nom_f, nom_ws, q, v,
                                        h, b, h0, b0)
        control.evaluate(ctrl_kind, ctrl_p, t, q, v, qr, vr, ar, rho, s, h0, b0,
                         nom_i, nom_f, nom_ws, sv, mat[3], tau_n, ds, aux)
        for i in range(m):
            dy[2 * n + i] = ds[i]

    d, lf, tbar = sig[_D], sig[_L], sig[_TBAR]
    for i in range(n):
        cmd = min(max(tau_n[i], -tau_limit[i]), tau_limit[i])
        rhs[i] = lf[i] * cmd + tbar[i] + d[i] - b[i]
    cholesky_solve(h, rhs, mat[2], qdd)
    for i in range(n):
        dy[i] = v[i]
        dy[n + i] = qdd[i]

    if record:
        tmp = vec[_TMP]
        for i in range(n):
            rhs[i] = tau_n[i] - b0[i]
        cholesky_solve(h0, rhs, mat[2], tmp)
        for i in range(n):
            rec_row[i] = q[i]
            rec_row[n + i] = v[i]
            rec_row[2 * n + i] = qr[i]
            rec_row[3 * n + i] = vr[i]
            rec_row[4 * n + i] = tau_n[i]
            rec_row[5 * n + i] = qdd[i] - tmp[i]
            rec_row[6 * n + i] = aux[i]
            rec_row[7 * n + i] = rho[i]
        for i in range(m):
            rec_row[8 * n + i] = s[i]
    return outside


@kernel
def _sample(t, y, sig, sample_period, noise_row, quantization, delay,
            nom_i, nom_f, nom_ws, ctrl_kind, ctrl_p, stop_outside_funnel,
            held, vec, mat, sv, ds, aux):
    """One controller sample on the measured state; returns a joint outside the funnel or -1."""
    n = nom_i[1]
    m = y.size - 2 * n
    qm, vm = vec[_QM], vec[_VM]
    for i in range(n):
        qm[i] = y[i] + noise_row[i]
        vm[i] = y[n + i] + noise_row[n + i]
        if quantization[i] > 0.0:
            qm[i] = np.round(qm[i] / quantization[i]) * quantization[i]
        if quantization[n + i] > 0.0:
            vm[i] = np.round(vm[i] / quantization[n + i]) * quantization[n + i]
    qr, vr, ar, rho = sig[_QR], sig[_VR], sig[_AR], sig[_RHO]
    if stop_outside_funnel:
        for i in range(n):
            if abs(qm[i] - qr[i]) >= rho[i]:
                return i
    b0, h0, cmd = vec[_B0], mat[1], vec[_TMP]
    plant.mass_matrix_and_bias(nom_i, nom_f, qm, vm, nom_ws, h0, b0)
    s = y[2 * n:]
    control.evaluate(ctrl_kind, ctrl_p, t, qm, vm, qr, vr, ar, rho, s, h0, b0,
                     nom_i, nom_f, nom_ws, sv, mat[3], cmd, ds, aux)
    for i in range(m):
        y[2 * n + i] += sample_period * ds[i]
    if delay > 0:
        held[H_APPLIED] = held[H_PENDING]
        held[H_PENDING] = cmd
    else:
        held[H_APPLIED] = cmd
    held[H_AUX] = aux
    return -1


@kernel
def _event(counters, fcarry, status, step, joint, x1, rho):
    counters[C_STATUS] = status
    counters[C_EVENT_STEP] = step
    counters[C_EVENT_JOINT] = joint
    fcarry[F_EVENT_X1] = x1
    fcarry[F_EVENT_RHO] = rho


@entry
def run(act_i, act_f, act_ws, nom_i, nom_f, nom_ws,
        ctrl_kind, ctrl_p, stop_outside_funnel,
        funnel_table, ref_rows, dist_rows, loe_rows, add_rows,
        t_grid, step_flags, sample_period, noise, quantization, delay, tau_limit,
        y, held, counters, fcarry, k_begin, k_end, record_every, rec):
    n = act_i[1]
    size = y.size
    vec = np.zeros((8, n))
    mat = np.zeros((4, n, n))
    sv = np.zeros((8, n))
    ds = np.zeros(size - 2 * n)
    aux = np.zeros(n)
    stages = np.zeros((4, size))
    yt = np.zeros(size)
    slots = np.zeros((3, N_SIGNAL_ROWS, n))     # time signals at t0, t0 + h/2, t0 + h
    sampled = sample_period > 0.0
    dummy = rec[0]
    for k in range(k_begin, k_end):
        t0 = t_grid[k]
        h = t_grid[k + 1] - t0
        tm = t0 + 0.5 * h
        if k == k_begin or step_flags[k] & REFRESH:
            _time_signals(t0, tm, ref_rows, dist_rows, loe_rows, add_rows, funnel_table, slots[0])
        else:
            slots[0] = slots[2]
        _time_signals(tm, tm, ref_rows, dist_rows, loe_rows, add_rows, funnel_table, slots[1])
        _time_signals(t0 + h, tm, ref_rows, dist_rows, loe_rows, add_rows, funnel_table,
                      slots[2])
        if sampled and step_flags[k] & SAMPLE:
            j = counters[C_SAMPLE]
            bad = _sample(t0, y, slots[0], sample_period, noise[j], quantization, delay,
                          nom_i, nom_f, nom_ws, ctrl_kind, ctrl_p, stop_outside_funnel,
                          held, vec, mat, sv, ds, aux)
            counters[C_SAMPLE] = j + 1
            if bad >= 0:
                _event(counters, fcarry, LEFT_FUNNEL, k, bad,
                       vec[_QM, bad] - slots[0, _QR, bad], slots[0, _RHO, bad])
                return
        record = k % record_every == 0
        for st in range(4):
            if st == 0:
                yt[:] = y
                ts = t0
            else:
                c = 1.0 if st == 3 else 0.5
                for i in range(size):
                    yt[i] = y[i] + c * h * stages[st - 1, i]
                ts = t0 + c * h
            slot = 0 if st == 0 else (2 if st == 3 else 1)
            rec_now = record and st == 0
            row = rec[k // record_every] if rec_now else dummy
            bad = _stage(ts, yt, stages[st], sampled, rec_now, row, slots[slot],
                         act_i, act_f, act_ws, nom_i, nom_f, nom_ws,
                         ctrl_kind, ctrl_p, stop_outside_funnel, tau_limit,
                         held, vec, mat, sv, ds, aux)
            if bad >= 0 and (st == 0 or stop_outside_funnel):
                x1 = yt[bad] - slots[slot, _QR, bad]
                rho_bad = slots[slot, _RHO, bad]
                if counters[C_FIRST_STEP] < 0:
                    counters[C_FIRST_STEP] = k
                    counters[C_FIRST_JOINT] = bad
                    fcarry[F_FIRST_X1] = x1
                    fcarry[F_FIRST_RHO] = rho_bad
                if stop_outside_funnel:
                    _event(counters, fcarry, LEFT_FUNNEL, k, bad, x1, rho_bad)
                    return
        finite = True
        for i in range(size):
            y[i] += h / 6.0 * (stages[0, i] + 2.0 * stages[1, i] + 2.0 * stages[2, i]
                               + stages[3, i])
            if not (abs(y[i]) < DIVERGENCE_LIMIT):
                finite = False
        if not finite:
            _event(counters, fcarry, DIVERGED, k, -1, np.nan, np.nan)
            return
