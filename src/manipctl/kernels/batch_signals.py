"""The time signals of a lock-step batch: every lane's trig tables, signal tables and
funnels at the three stage times of its step, into its slots (``time_lanes``).

The buffers are those of ``kernels.batch_loop`` (structures of arrays, the lane last). What
``kernels.loop.advance`` does at a step's start is done here for every lane, with the lanes
innermost. A template like ``kernels.batch_loop``'s: ``bind`` rebuilds it with the engine's
lane count B as a constant (the buffers indexed with ``lanes.fixed``: rows a constant
distance apart, so that LLVM vectorizes the lane loops without run-time overlap checks),
and ``time_lanes`` is compiled as a function of its own, once per width B: it depends on
no law, and every batch engine of that width calls it (``engine.generate.batch_signals``).
Every slot loop writes every lane (no lane kept under a run-time flag inside a lane loop:
LLVM leaves such a loop scalar); the lanes whose signals do not switch get their slot 0
back from the last step's slot 2 afterwards (``_last_slot``). The formulas are
the single-run loop's own scalar kernels, called in the lane loops: ``step.resync`` and its
two companions (the step times), ``signals.rotate``, ``phase``, ``half_angle`` (the trig
tables), the terms ``signals.*_term`` and the funnels ``funnel.finite_time``,
``exponential``, with ``vmath``'s sin, cos and exp in place of libm's (LLVM vectorizes
them). The kind of each term and of each joint's funnel is the same in every lane of a batch
(``manipctl.simulation.batch.shape_key``): the loops dispatch once per term, not per lane.

Imports: ``kernels`` (funnel, jit, lanes, loop, signals, step, vmath) only. Used by the
batch engines ``manipctl.engine`` generates (``bind``) and ``kernels.batch_loop`` (its
``workspace``).
"""

import types

from . import funnel, signals, step, vmath
from .jit import rebind
from .lanes import fixed
from .loop import N_SIGNAL_ROWS, S_D, S_L, S_QR, S_RHO, S_TBAR
from .signals import ROT_COS, ROT_SIN, ROW_WIDTH, TRIG_WIDTH
from .step import F_SYNC_H

# Work.times rows: the step's start, length, midpoint (the signals' activity time), whether
# its trig tables are recomputed (1.0) or rotated, whether its signals switch (REFRESH)
T_T0, T_H, T_TM, T_EXACT, T_REFRESH = range(5)
T_ROWS = 5


def _step_times(sched, fcarry, times, k):
    """Each lane's step k: start, length, midpoint, and whether its trig tables are
    recomputed (at a switch, every SYNC_EVERY steps, where the step length departs from the
    one the rotations use) or rotated (``loop.advance``). Returns (lanes recomputing, lanes
    whose signals switch)."""
    lanes = LANES
    t_grid, flags = fixed(sched.t, lanes), fixed(sched.flags, lanes)
    fcarry, times = fixed(fcarry, lanes), fixed(times, lanes)
    n_exact = n_refresh = 0
    for b in range(lanes):
        t0 = t_grid[k, b]
        hk = t_grid[k + 1, b] - t0
        refresh, exact = step.resync(k, flags[k, b], t0, hk, fcarry[F_SYNC_H, b])
        times[T_T0, b] = t0
        times[T_H, b] = hk
        times[T_TM, b] = signals.stage_time(t0, hk, 1)
        times[T_EXACT, b] = 1.0 if exact else 0.0
        times[T_REFRESH, b] = 1.0 if refresh else 0.0
        n_exact += 1 if exact else 0
        n_refresh += 1 if refresh else 0
    if n_exact:
        for b in range(lanes):
            k_next = step.next_sync(k, sched.steps[b])
            if times[T_EXACT, b] != 0.0 and k_next > k:
                fcarry[F_SYNC_H, b] = step.sync_length(t_grid[k_next, b], times[T_T0, b],
                                                       k_next, k)
    return n_exact, n_refresh


def _trig_lanes(rows, trig, times, fcarry, n_exact):
    """``signals.trig_exact`` (vmath's sin and cos) for the lanes that recompute, and
    ``signals.trig_advance`` for the others, term by term."""
    lanes = LANES
    rows, trig = fixed(rows, lanes), fixed(trig, lanes)
    times, fcarry = fixed(times, lanes), fixed(fcarry, lanes)
    for r in range(rows.shape[0] // ROW_WIDTH):
        if int(rows[r * ROW_WIDTH + signals.KIND, 0]) != signals.SINE:
            continue
        row, tr = r * ROW_WIDTH, r * TRIG_WIDTH
        if n_exact == 0:
            for b in range(lanes):
                cd, sd = trig[tr + ROT_COS, b], trig[tr + ROT_SIN, b]
                s, co = trig[tr + 4, b], trig[tr + 5, b]
                trig[tr, b] = s
                trig[tr + 1, b] = co
                s, co = signals.rotate(s, co, cd, sd)
                trig[tr + 2, b] = s
                trig[tr + 3, b] = co
                s, co = signals.rotate(s, co, cd, sd)
                trig[tr + 4, b] = s
                trig[tr + 5, b] = co
            continue
        for b in range(lanes):
            exact = times[T_EXACT, b] != 0.0
            w, c = rows[row + signals.B, b], rows[row + signals.C, b]
            t0, h = times[T_T0, b], times[T_H, b]
            cd, sd = trig[tr + ROT_COS, b], trig[tr + ROT_SIN, b]
            s, co = trig[tr + 4, b], trig[tr + 5, b]
            s0, c0 = vmath.sincos(signals.phase(w, c, signals.stage_time(t0, h, 0)))
            trig[tr, b] = s0 if exact else s
            trig[tr + 1, b] = c0 if exact else co
            s, co = signals.rotate(s, co, cd, sd)
            s1, c1 = vmath.sincos(signals.phase(w, c, signals.stage_time(t0, h, 1)))
            trig[tr + 2, b] = s1 if exact else s
            trig[tr + 3, b] = c1 if exact else co
            s, co = signals.rotate(s, co, cd, sd)
            s2, c2 = vmath.sincos(signals.phase(w, c, signals.stage_time(t0, h, 2)))
            trig[tr + 4, b] = s2 if exact else s
            trig[tr + 5, b] = c2 if exact else co
            sr, cr = vmath.sincos(signals.half_angle(w, fcarry[F_SYNC_H, b]))
            trig[tr + ROT_COS, b] = cr if exact else cd
            trig[tr + ROT_SIN, b] = sr if exact else sd


def _amplitude(rows, row, times, b):
    """The amplitude of the term at ``row`` in lane b: 0 outside its window at the lane's
    activity time."""
    active = signals.active(times[T_TM, b], rows[row + signals.START, b],
                            rows[row + signals.STOP, b])
    return rows[row + signals.A, b] if active else 0.0


def _table_slot(rows, trig, times, j, sums, slots, at, derivatives):
    """The signal sums of ``signals.value_at_stage`` (and, when ``derivatives``, the first
    and second derivatives of ``value_and_derivatives_at_stage``) at stage time j of every
    lane's step into ``slots`` rows ``at`` (and the next two blocks of N rows). The kind
    of a term is the same in every lane (``manipctl.simulation.batch.shape_key``): the
    dispatch is once per term, the lane loops call the term's formula (``signals``)."""
    lanes = LANES
    rows, trig, times = fixed(rows, lanes), fixed(trig, lanes), fixed(times, lanes)
    sums, slots = fixed(sums, lanes), fixed(slots, lanes)
    n = sums.shape[0] // 3
    for q in range(3 * n):
        for b in range(lanes):
            sums[q, b] = 0.0
    for r in range(rows.shape[0] // ROW_WIDTH):
        row, tr = r * ROW_WIDTH, r * TRIG_WIDTH
        ch = int(rows[row + signals.CHANNEL, 0])
        d, dd = n + ch, 2 * n + ch
        kind = int(rows[row + signals.KIND, 0])
        start, w = row + signals.START, row + signals.B
        if kind == signals.CONSTANT:
            for b in range(lanes):
                value, _, _ = signals.constant_term(_amplitude(rows, row, times, b))
                sums[ch, b] += value
        elif kind == signals.SINE:
            for b in range(lanes):
                value, rate, accel = signals.sine_term(
                    _amplitude(rows, row, times, b), rows[w, b], trig[tr + 2 * j, b],
                    trig[tr + 2 * j + 1, b])
                sums[ch, b] += value
                if derivatives:
                    sums[d, b] += rate
                    sums[dd, b] += accel
        elif kind == signals.RAMP:
            for b in range(lanes):
                value, rate, _ = signals.ramp_term(
                    _amplitude(rows, row, times, b),
                    signals.stage_time(times[T_T0, b], times[T_H, b], j), rows[start, b])
                sums[ch, b] += value
                if derivatives:
                    sums[d, b] += rate
        else:
            for b in range(lanes):
                value, rate, accel = signals.smoothstep_term(
                    _amplitude(rows, row, times, b),
                    signals.stage_time(times[T_T0, b], times[T_H, b], j), rows[start, b],
                    rows[w, b])
                sums[ch, b] += value
                if derivatives:
                    sums[d, b] += rate
                    sums[dd, b] += accel
    for q in range(3 * n if derivatives else n):
        for b in range(lanes):
            slots[at + q, b] = sums[q, b]


def _funnel_slot(table, times, j, slots, at):
    """``funnel.rho_and_rate`` at stage time j of every lane's step (vmath's exp) into
    ``slots`` rows ``at`` (rho) and ``at + N`` (its rate)."""
    lanes = LANES
    table, times, slots = fixed(table, lanes), fixed(times, lanes), fixed(slots, lanes)
    n = table.shape[0] // 5
    for i in range(n):
        row = 5 * i
        rho0, rho_t = row + funnel.RHO0, row + funnel.RHO_T
        kappa, ts = row + funnel.KAPPA, row + funnel.T_S
        if int(table[row + funnel.KIND, 0]) == funnel.FINITE_TIME:
            n_before = 0
            for b in range(lanes):
                t = signals.stage_time(times[T_T0, b], times[T_H, b], j)
                n_before += 1 if t < table[ts, b] else 0
            if n_before == 0:        # every lane past its T_s (most of a run): no exp
                for b in range(lanes):
                    slots[at + i, b], slots[at + n + i, b] = funnel.settled(table[rho_t, b])
                continue
            for b in range(lanes):
                t = signals.stage_time(times[T_T0, b], times[T_H, b], j)
                rho, rate = funnel.finite_time(table[rho0, b], table[rho_t, b],
                                               table[kappa, b], table[ts, b], t, vmath.exp)
                rho_s, rate_s = funnel.settled(table[rho_t, b])
                before = t < table[ts, b]
                slots[at + i, b] = rho if before else rho_s
                slots[at + n + i, b] = rate if before else rate_s
        else:
            for b in range(lanes):
                t = signals.stage_time(times[T_T0, b], times[T_H, b], j)
                slots[at + i, b], slots[at + n + i, b] = funnel.exponential(
                    table[rho0, b], table[rho_t, b], table[kappa, b], t, vmath.exp)


def _signal_slots(sig, trig, times, sums, slots, n, j):
    """Every signal and the funnel at stage time j of every lane's step into its slot j."""
    at = j * N_SIGNAL_ROWS * n
    ref, dist, loe, add = trig
    _table_slot(sig.reference, ref, times, j, sums, slots, at + S_QR * n, True)
    _table_slot(sig.disturbance, dist, times, j, sums, slots, at + S_D * n, False)
    _table_slot(sig.effectiveness, loe, times, j, sums, slots, at + S_L * n, False)
    _table_slot(sig.additive, add, times, j, sums, slots, at + S_TBAR * n, False)
    _funnel_slot(sig.funnel, times, j, slots, at + S_RHO * n)


def _last_slot(slots, block, switching, times):
    """Slot 0 from the last step's slot 2, before that is overwritten: for every lane, or
    (``switching``) for the lanes whose signals do not switch at t0, a switching lane's
    slot 0 having just been computed anew. The slot loops write every lane: one that kept
    some lanes' values under a run-time flag stayed scalar (the funnel's, with its exp:
    50 against 11 ns a lane-step)."""
    lanes = LANES
    slots, times = fixed(slots, lanes), fixed(times, lanes)
    for q in range(block):
        for b in range(lanes):
            keep = switching and times[T_REFRESH, b] != 0.0
            slots[q, b] = slots[q, b] if keep else slots[2 * block + q, b]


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
    if n_refresh == 0:
        _last_slot(slots, block, False, times)
    for j in range(0 if n_refresh else 1, 3):
        _signal_slots(sig, work.trig, times, sums, slots, n, j)
        if j == 0:           # slot 0 of every lane anew: the lanes that do not switch, back
            _last_slot(slots, block, True, times)


#: the template's functions, rebuilt by ``bind``; its one constant, the engine's lane count
FUNCTIONS = ("_step_times", "_trig_lanes", "_amplitude", "_table_slot", "_funnel_slot",
             "_signal_slots", "_last_slot", "time_lanes")
LANES = None


def bind(jit=None, **ops) -> types.SimpleNamespace:
    """The functions of ``FUNCTIONS`` with ``ops`` (``LANES``: every buffer's last axis, a
    constant) as their globals, each passed through ``jit``."""
    return rebind(globals(), FUNCTIONS, ("LANES",), ops, jit)
