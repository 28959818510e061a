"""The time signals of a lock-step batch: every lane's trig tables, signal tables and
funnels at the three stage times of its step, into its slots (``time_lanes``).

The buffers are those of ``kernels.batch_loop`` (structures of arrays, the lane last). What
``kernels.loop.advance`` does at a step's start is done here for every lane, with the lanes
innermost and compiled once for every batch engine (``jit.batch_routine``). The kind of
each term and of each joint's funnel is the same in every lane of a batch
(``manipctl.batch.shape_key``): the loops dispatch once per term, not per lane.

Imports: ``kernels`` (funnel, jit, loop, signals, vmath) only. Used by
``kernels.batch_loop`` (its ``advance`` and its ``workspace``).
"""

from . import funnel, signals, vmath
from . import loop as _loop
from .jit import batch_routine, kernel
from .loop import EPS, F_SYNC_H, N_SIGNAL_ROWS, REFRESH, S_QR, S_RHO, SYNC_EVERY
from .signals import ROW_WIDTH, TRIG_WIDTH

# Work.times rows: the step's start, length, midpoint (the signals' activity time), whether
# its trig tables are recomputed (1.0) or rotated, whether its signals switch (REFRESH)
T_T0, T_H, T_TM, T_EXACT, T_REFRESH = range(5)
T_ROWS = 5


@kernel
def _step_times(sched, fcarry, times, k):
    """Each lane's step k: start, length, midpoint, and whether its trig tables are
    recomputed (at a switch, every SYNC_EVERY steps, where the step length departs from the
    one the rotations use) or rotated (``loop.advance``). Returns (lanes recomputing, lanes
    whose signals switch)."""
    t_grid, lanes = sched.t, sched.t.shape[1]
    n_exact = n_refresh = 0
    for b in range(lanes):
        t0 = t_grid[k, b]
        hk = t_grid[k + 1, b] - t0
        refresh = k == 0 or sched.flags[k, b] & REFRESH != 0
        same_step = abs(hk - fcarry[F_SYNC_H, b]) <= 8.0 * EPS * (abs(t0) + hk)
        exact = refresh or k % SYNC_EVERY == 0 or not same_step
        times[T_T0, b] = t0
        times[T_H, b] = hk
        times[T_TM, b] = t0 + 0.5 * hk
        times[T_EXACT, b] = 1.0 if exact else 0.0
        times[T_REFRESH, b] = 1.0 if refresh else 0.0
        n_exact += 1 if exact else 0
        n_refresh += 1 if refresh else 0
    if n_exact:
        for b in range(lanes):
            k_next = min(k + SYNC_EVERY - k % SYNC_EVERY, sched.steps[b])
            if times[T_EXACT, b] != 0.0 and k_next > k:
                fcarry[F_SYNC_H, b] = (t_grid[k_next, b] - times[T_T0, b]) / (k_next - k)
    return n_exact, n_refresh


@kernel
def _trig_lanes(rows, trig, times, fcarry, n_exact):
    """``signals.trig_exact`` (vmath's sin and cos) for the lanes that recompute, and
    ``signals.trig_advance`` for the others, term by term."""
    lanes = rows.shape[1]
    for r in range(rows.shape[0] // ROW_WIDTH):
        if int(rows[r * ROW_WIDTH + signals.KIND, 0]) != signals.SINE:
            continue
        row, tr = r * ROW_WIDTH, r * TRIG_WIDTH
        if n_exact == 0:
            for b in range(lanes):
                cd, sd = trig[tr + signals.ROT_COS, b], trig[tr + signals.ROT_SIN, b]
                s, co = trig[tr + 4, b], trig[tr + 5, b]
                trig[tr, b] = s
                trig[tr + 1, b] = co
                s, co = s * cd + co * sd, co * cd - s * sd
                trig[tr + 2, b] = s
                trig[tr + 3, b] = co
                s, co = s * cd + co * sd, co * cd - s * sd
                trig[tr + 4, b] = s
                trig[tr + 5, b] = co
            continue
        for b in range(lanes):
            exact = times[T_EXACT, b] != 0.0
            w, c = rows[row + signals.B, b], rows[row + signals.C, b]
            t0, h = times[T_T0, b], times[T_H, b]
            cd, sd = trig[tr + signals.ROT_COS, b], trig[tr + signals.ROT_SIN, b]
            s, co = trig[tr + 4, b], trig[tr + 5, b]
            s0, c0 = vmath.sincos(w * t0 + c)
            trig[tr, b] = s0 if exact else s
            trig[tr + 1, b] = c0 if exact else co
            s, co = s * cd + co * sd, co * cd - s * sd
            s1, c1 = vmath.sincos(w * (t0 + 0.5 * h) + c)
            trig[tr + 2, b] = s1 if exact else s
            trig[tr + 3, b] = c1 if exact else co
            s, co = s * cd + co * sd, co * cd - s * sd
            s2, c2 = vmath.sincos(w * (t0 + h) + c)
            trig[tr + 4, b] = s2 if exact else s
            trig[tr + 5, b] = c2 if exact else co
            sr, cr = vmath.sincos(0.5 * w * fcarry[F_SYNC_H, b])
            trig[tr + signals.ROT_COS, b] = cr if exact else cd
            trig[tr + signals.ROT_SIN, b] = sr if exact else sd


@kernel
def _table_slot(rows, trig, times, j, sums, slots, at, derivatives, only_refresh):
    """``signals._terms`` at stage time j of every lane's step (value, and its first and
    second derivatives when ``derivatives``) into ``slots`` rows ``at`` (and the next two
    blocks of N rows); ``only_refresh``: only for the lanes whose signals switch."""
    lanes = rows.shape[1]
    n = sums.shape[0] // 3
    for q in range(3 * n):
        for b in range(lanes):
            sums[q, b] = 0.0
    for r in range(rows.shape[0] // ROW_WIDTH):
        row, tr = r * ROW_WIDTH, r * TRIG_WIDTH
        ch = int(rows[row + signals.CHANNEL, 0])
        d, dd = n + ch, 2 * n + ch
        kind = int(rows[row + signals.KIND, 0])
        start, stop, amp, w = (row + signals.START, row + signals.STOP, row + signals.A,
                               row + signals.B)
        if kind == signals.CONSTANT:
            for b in range(lanes):
                t_act = times[T_TM, b]
                a = rows[amp, b] if rows[start, b] <= t_act < rows[stop, b] else 0.0
                sums[ch, b] += a
        elif kind == signals.SINE:
            for b in range(lanes):
                t_act = times[T_TM, b]
                a = rows[amp, b] if rows[start, b] <= t_act < rows[stop, b] else 0.0
                s, co = trig[tr + 2 * j, b], trig[tr + 2 * j + 1, b]
                sums[ch, b] += a * s
                if derivatives:
                    sums[d, b] += a * rows[w, b] * co
                    sums[dd, b] -= a * rows[w, b] * rows[w, b] * s
        elif kind == signals.RAMP:
            for b in range(lanes):
                t_act = times[T_TM, b]
                a = rows[amp, b] if rows[start, b] <= t_act < rows[stop, b] else 0.0
                t = times[T_T0, b] + 0.5 * j * times[T_H, b]
                sums[ch, b] += a * (t - rows[start, b])
                if derivatives:
                    sums[d, b] += a
        else:
            for b in range(lanes):
                t_act = times[T_TM, b]
                a = rows[amp, b] if rows[start, b] <= t_act < rows[stop, b] else 0.0
                t = times[T_T0, b] + 0.5 * j * times[T_H, b]
                dur = rows[w, b]
                x = min(max((t - rows[start, b]) / dur, 0.0), 1.0)
                sums[ch, b] += a * x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
                if derivatives:
                    sums[d, b] += a * 30.0 * x * x * (1.0 - x) * (1.0 - x) / dur
                    sums[dd, b] += a * 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (dur * dur)
    for q in range(3 * n if derivatives else n):
        for b in range(lanes):
            keep = only_refresh and times[T_REFRESH, b] == 0.0
            slots[at + q, b] = slots[at + q, b] if keep else sums[q, b]


@kernel
def _funnel_slot(table, times, j, slots, at, only_refresh):
    """``funnel.rho_and_rate`` at stage time j of every lane's step (vmath's exp) into
    ``slots`` rows ``at`` (rho) and ``at + N`` (its rate)."""
    lanes = table.shape[1]
    n = table.shape[0] // 5
    for i in range(n):
        row = 5 * i
        rho0, rho_t = row + funnel.RHO0, row + funnel.RHO_T
        kappa, ts = row + funnel.KAPPA, row + funnel.T_S
        if int(table[row + funnel.KIND, 0]) == funnel.FINITE_TIME:
            for b in range(lanes):
                t = times[T_T0, b] + 0.5 * j * times[T_H, b]
                d = t - table[ts, b]
                e = vmath.exp(table[kappa, b] * t / d)
                a = table[rho0, b] - table[rho_t, b] * (table[ts, b] + t) / table[ts, b]
                before = t < table[ts, b]
                keep = only_refresh and times[T_REFRESH, b] == 0.0
                rho = a * e + table[rho_t, b] if before else table[rho_t, b]
                rate = (-table[rho_t, b] / table[ts, b] * e
                        - a * e * table[kappa, b] * table[ts, b] / (d * d)) if before else 0.0
                slots[at + i, b] = slots[at + i, b] if keep else rho
                slots[at + n + i, b] = slots[at + n + i, b] if keep else rate
        else:
            for b in range(lanes):
                t = times[T_T0, b] + 0.5 * j * times[T_H, b]
                e = vmath.exp(-table[kappa, b] * t)
                keep = only_refresh and times[T_REFRESH, b] == 0.0
                rho = (table[rho0, b] - table[rho_t, b]) * e + table[rho_t, b]
                rate = -table[kappa, b] * (table[rho0, b] - table[rho_t, b]) * e
                slots[at + i, b] = slots[at + i, b] if keep else rho
                slots[at + n + i, b] = slots[at + n + i, b] if keep else rate


@batch_routine
def time_lanes(sig, sched, fcarry, work, k):
    """The time signals of step k of every lane into its slots: ``loop.advance``'s step
    start (the trig tables, the slots at t0, t0 + h/2 and t0 + h: slot 0 is the last step's
    slot 2 unless the lane's signals switch at t0)."""
    times, slots, sums = work.times, work.slots, work.sums
    n = sums.shape[0] // 3
    n_exact, n_refresh = _step_times(sched, fcarry, times, k)
    ref, dist, loe, add = work.trig
    _trig_lanes(sig.reference, ref, times, fcarry, n_exact)
    _trig_lanes(sig.disturbance, dist, times, fcarry, n_exact)
    _trig_lanes(sig.effectiveness, loe, times, fcarry, n_exact)
    _trig_lanes(sig.additive, add, times, fcarry, n_exact)
    block = N_SIGNAL_ROWS * n
    for q in range(block):
        for b in range(slots.shape[1]):
            slots[q, b] = slots[2 * block + q, b]
    for j in range(0 if n_refresh else 1, 3):
        at = j * block
        only = j == 0
        _table_slot(sig.reference, ref, times, j, sums, slots, at + S_QR * n, True, only)
        _table_slot(sig.disturbance, dist, times, j, sums, slots, at + _loop.S_D * n, False,
                    only)
        _table_slot(sig.effectiveness, loe, times, j, sums, slots, at + _loop.S_L * n, False,
                    only)
        _table_slot(sig.additive, add, times, j, sums, slots, at + _loop.S_TBAR * n, False,
                    only)
        _funnel_slot(sig.funnel, times, j, slots, at + S_RHO * n, only)
