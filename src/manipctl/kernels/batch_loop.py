"""The lock-step batch of closed loops: B runs of one shape advanced together, step by step.

Every per-run quantity lives in a structure of arrays with the lane (the run) as its last,
contiguous axis: a buffer of R values per run is a C-contiguous (R, B) array, so that lane b
of row r is ``a[r, b]`` and the rows of consecutive lanes are consecutive in memory. The
loops over lanes are innermost, and LLVM's loop vectorizer turns each into SIMD code
(``jit.batch_entry``): lane b is one run, a SIMD register holds 4 or 8 of them.

The RK4 stage of a lane is the per-run closed loop itself: ``kernels.loop``'s ``stage``
(and ``record``, ``sample``), the law and the plant kernels are called, unchanged, inside
the loop over lanes on **lane views** (``lane1``, ``lane2``, ``lane3``: lane b of a block of
rows, as an array whose shape is the per-run shape, a compile-time literal where the engine
knows it, and whose strides are multiples of B). The literal joint count lets LLVM unroll
the laws' joint loops, so that the lane loop's body is straight-line code it vectorizes;
strides derived from B let it prove that lanes never touch each other's rows.

What does not depend on the law is written here with the lanes innermost and compiled once
for every engine (``jit.batch_routine``): the time signals (``time_lanes``: the trig tables,
the signal tables and the funnels at the step's three stage times, ``kernels.signals`` and
``kernels.funnel`` evaluated term by term over the lanes) and the RK4 update
(``update_lanes``). The lanes of a batch share the structure of their signal tables (the
kind and channel of each term, the funnel's kind per joint: ``manipctl.batch.shape_key``),
so the term loop dispatches once per term, not per lane.

``advance`` is a template like ``kernels.loop.advance``, in two parts: the lane loops
(``bind_lanes``: they call ``loop``'s stage, record and sample functions bound to the law
and plant) and the step (``bind_step``: ``advance``, which calls the lane loops); both read
the engine's constants ``CONSTANTS`` (N joints, the law's M states, K signals, S
scratch rows, NG gain rows, whether it stops at the funnel, the nominal terms it needs,
sampled-data or continuous control); ``manipctl.batch`` generates the module that binds
them for one engine.

Lanes
-----
Each lane has its own plant parameters, gains, signal tables, funnel, initial state and time
grid: the grids are stepped in lock-step by step index, and a lane is done when its own grid
ends (``Schedule.steps``). A lane that leaves the funnel (for a law that stops there) or
diverges stops, with its own status, step, joint and first violation in its ``Carry``
columns, exactly as ``loop.advance`` records them; its slot keeps being computed (the vector
lanes move together) and its results are discarded. The rare stops are found by a scalar
scan of the lanes when the vector loop's count of them is not zero.

A lane's arithmetic depends on its own data only: its bits do not depend on the other lanes,
its position or the batch size (the driver pads B to a multiple of the vector width with
copies of real lanes, so that no lane runs in the vectorized loops' scalar remainder).

``advance(k_begin, k_end, stop_below)`` returns early, after a whole step, once no more than
``stop_below`` lanes are running: the driver then compacts the batch and calls again.
"""

import types
from collections import namedtuple

import numpy as np
from llvmlite import ir
from numba import types as nbtypes
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array

from . import bundles, funnel, signals, vmath
from . import loop as _loop
from .jit import batch_routine, kernel, rebind
from .loop import (
    C_SAMPLE,
    C_STATUS,
    DIVERGED,
    DIVERGENCE_LIMIT,
    EPS,
    F_SYNC_H,
    LEFT_FUNNEL,
    N_COUNTERS,
    N_FCARRY,
    N_MAT,
    N_SIGNAL_ROWS,
    N_VEC,
    OK,
    REFRESH,
    S_QR,
    S_RHO,
    SAMPLE,
    SYNC_EVERY,
    V_QM,
    V_QR,
    V_RHO,
    V_TAU,
    event,
    first_violation,
)
from .signals import ROW_WIDTH, TRIG_WIDTH

# ---------------------------------------------------------------------- lane views


def _dims(context, builder, dim_types, dim_values):
    """The view's shape: literal dimensions as constants, the others as run-time values."""
    intp = context.get_value_type(nbtypes.intp)
    return [ir.Constant(intp, ty.literal_value) if isinstance(ty, nbtypes.IntegerLiteral)
            else context.cast(builder, value, ty, nbtypes.intp)
            for ty, value in zip(dim_types, dim_values, strict=True)]


def _lane_view(arr, row, b, lanes, dims):
    """Typing and code of a lane view of the C-contiguous (R, B) array ``arr``: data
    ``&arr[row, b]``, shape ``dims`` (row-major over rows row, row + 1, ...), strides
    multiples of B (the lane loop's own bound, passed as ``lanes``)."""
    if not (isinstance(arr, nbtypes.Array) and arr.ndim == 2 and arr.layout == "C"
            and all(isinstance(d, nbtypes.Integer) for d in (row, b, lanes, *dims))):
        return None
    retty = nbtypes.Array(arr.dtype, len(dims), "A")

    def codegen(context, builder, sig, args):
        a = context.make_array(sig.args[0])(context, builder, args[0])
        row_, b_, lanes_ = (context.cast(builder, v, t, nbtypes.intp)
                            for v, t in zip(args[1:4], sig.args[1:4], strict=True))
        shape = _dims(context, builder, sig.args[4:], args[4:])
        itemsize = context.get_constant(nbtypes.intp, context.get_abi_sizeof(
            context.get_data_type(arr.dtype)))
        strides = []
        step = builder.mul(lanes_, itemsize)
        for d in reversed(shape):
            strides.insert(0, step)
            step = builder.mul(step, d)
        data = builder.gep(a.data, [builder.add(builder.mul(row_, lanes_), b_)])
        out = context.make_array(retty)(context, builder)
        populate_array(out, data=data, shape=shape, strides=strides, itemsize=itemsize,
                       meminfo=None)
        return out._getvalue()
    return retty(arr, row, b, lanes, *dims), codegen


@intrinsic(prefer_literal=True)
def lane1(typingctx, arr, row, b, lanes, n):
    """lane1(a, row, b, B, n): lane b of rows row .. row + n - 1 of the (R, B) array a, as a
    view of shape (n,)."""
    return _lane_view(arr, row, b, lanes, (n,))


@intrinsic(prefer_literal=True)
def lane2(typingctx, arr, row, b, lanes, r, n):
    """lane2(a, row, b, B, r, n): the same, r x n rows as an (r, n) view."""
    return _lane_view(arr, row, b, lanes, (r, n))


@intrinsic(prefer_literal=True)
def lane3(typingctx, arr, row, b, lanes, p, r, n):
    """lane3(a, row, b, B, p, r, n): the same as a (p, r, n) view."""
    return _lane_view(arr, row, b, lanes, (p, r, n))


# ---------------------------------------------------------------------- bundles
#: The plants of a batch: the actual and nominal arms' headers (shared: one plant kind per
#: batch), parameters (P, B) and workspaces (ws_rows * ws_cols, B)
Plants = namedtuple("Plants", ["header_a", "params_a", "ws_a", "header_n", "params_n", "ws_n",
                               "ws_rows", "ws_cols"])
#: the law's gains (NG * N, B)
Law = namedtuple("Law", ["gains"])
#: the signal tables (rows * 8, B) and the funnels (N * 5, B): ``bundles.Signals``
Signals = bundles.Signals
#: the grids (steps + 1, B; past a lane's end its last step repeats), each lane's number of
#: steps (B), step flags (steps, B), sample period (B), noise (samples * 2N, B),
#: quantization (2N, B), delay (B) and torque limits (N, B)
Schedule = namedtuple("Schedule", ["t", "steps", "flags", "sample_period", "noise",
                                   "quantization", "delay", "tau_limit"])
#: y (2N + M, B), held ((2 + K) * N, B), counters (N_COUNTERS, B), fcarry (N_FCARRY, B)
Carry = bundles.Carry
#: the record rows (rows * width, B) and how often a step is recorded
Record = bundles.Record
#: loop.Work's buffers, one column per lane (stages 4 (2N + M), slots 3 * 8 * N, vec 14 N,
#: mat 5 N N, scratch S N, ds M, law_signals K N, trig 4 tables (rows * 8)), the step times
#: (``T_ROWS``, B), the term sums (3 N, B) and a lane flag (B)
Work = namedtuple("Work", ["stages", "yt", "slots", "vec", "mat", "scratch", "ds",
                           "law_signals", "trig", "times", "sums", "flags"])
# Work.times rows: the step's start, length, midpoint (the signals' activity time), whether
# its trig tables are recomputed (1.0) or rotated, whether its signals switch (REFRESH)
T_T0, T_H, T_TM, T_EXACT, T_REFRESH = range(5)
T_ROWS = 5


def workspace(n: int, m: int, k: int, scratch_rows: int, table_rows, lanes: int) -> Work:
    """The work buffers of ``lanes`` lanes (``loop.workspace``'s, per lane)."""
    size = 2 * n + m

    def z(rows, dtype=np.float64):
        return np.zeros((rows, lanes), dtype)

    return Work(stages=z(4 * size), yt=z(size), slots=z(3 * N_SIGNAL_ROWS * n),
                vec=z(N_VEC * n), mat=z(N_MAT * n * n), scratch=z(max(scratch_rows, 1) * n),
                ds=z(m), law_signals=z(k * n),
                trig=tuple(z(rows * TRIG_WIDTH) for rows in table_rows), times=z(T_ROWS),
                sums=z(3 * n), flags=np.zeros(lanes, np.int64))


# ---------------------------------------------------------------------- time signals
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


@batch_routine
def update_lanes(sched, carry, work, k):
    """The RK4 update of step k of the running lanes (the others keep their state); the
    first state entry of each that is no longer finite (or beyond DIVERGENCE_LIMIT) goes to
    ``work.flags``; returns how many running lanes have one."""
    y, stages, flags, t = carry.y, work.stages, work.flags, sched.t
    size, lanes = y.shape
    for b in range(lanes):
        flags[b] = -1
    for i in range(size):
        for b in range(lanes):
            live = carry.counters[C_STATUS, b] == OK and k < sched.steps[b]
            hk = t[k + 1, b] - t[k, b]
            yn = y[i, b] + hk / 6.0 * (stages[i, b] + 2.0 * stages[size + i, b]
                                       + 2.0 * stages[2 * size + i, b]
                                       + stages[3 * size + i, b])
            y[i, b] = yn if live else y[i, b]
            flags[b] = i if flags[b] < 0 and not abs(yn) < DIVERGENCE_LIMIT else flags[b]
    n_bad = 0
    for b in range(lanes):
        live = carry.counters[C_STATUS, b] == OK and k < sched.steps[b]
        n_bad += 1 if live and flags[b] >= 0 else 0
    return n_bad


@batch_routine
def count_live(sched, carry, k):
    """How many lanes run at step k."""
    n = 0
    for b in range(carry.y.shape[1]):
        n += 1 if carry.counters[C_STATUS, b] == OK and k < sched.steps[b] else 0
    return n


# ---------------------------------------------------------------------- stand-ins
# what an engine binds to the operations its law or its mode never calls (their code is
# never compiled)
@kernel
def no_law(kind, g, inp, s, out, work):
    pass


@kernel
def no_dynamics(plant, q, v, h, b):
    pass


@kernel
def no_pair(a, b, q, v, ha, ba, hb, bb):
    pass


@kernel
def no_coriolis(plant, q, v, out):
    pass


@kernel
def no_gravity(plant, q, out):
    pass


# ---------------------------------------------------------------------- the template
#: what the lane loops call by name: loop's template functions bound to the engine's law
#: and plant
LANE_OPS = ("stage", "record", "sample")
#: what ``advance`` calls by name: the engine's lane loops, each compiled as a function of
#: its own (numba's inlining copies a callee's IR once per block, so that the cost of
#: inlining grows with the square of the callee's size: the stage loop is compiled once, on
#: its own, and called four times a step)
STEP_OPS = ("stage_lanes", "record_lanes", "sample_lanes")
#: the engine's constants: N joints, M states, K law signals, S scratch rows, NG gain rows,
#: whether the law stops at the funnel, its nominal-term bits, sampled-data control
CONSTANTS = ("N", "M", "K", "S", "NG", "USES_FUNNEL", "NEEDS", "SAMPLED")
#: the lane loops (``bind_lanes``) and the step (``bind_step``)
LANE_LOOPS = ("_live", "_lane_plants", "_lane_work", "_lane_held", "sample_lanes",
              "stage_lanes", "record_lanes")
STEP = ("_live", "_funnel_events", "_divergence_events", "advance")


def _unbound(*args):
    raise RuntimeError("kernels.batch_loop: the template is unbound; use bind_lanes and "
                       "bind_step")


stage = record = sample = _unbound
N = M = K = S = NG = USES_FUNNEL = NEEDS = SAMPLED = SIZE = None


def _bind(functions, names, jit, ops) -> types.SimpleNamespace:
    return rebind(globals(), functions, names + CONSTANTS, ops, jit,
                  SIZE=2 * ops.get("N", 0) + ops.get("M", 0))


def bind_lanes(jit=None, **ops) -> types.SimpleNamespace:
    """The lane loops (``LANE_LOOPS``) with ``ops`` (every name of ``LANE_OPS`` and
    ``CONSTANTS``) as their globals, each passed through ``jit``."""
    return _bind(LANE_LOOPS, LANE_OPS, jit, ops)


def bind_step(jit=None, **ops) -> types.SimpleNamespace:
    """``advance`` and its helpers with ``ops`` (every name of ``STEP_OPS`` and
    ``CONSTANTS``) as their globals, each passed through ``jit``."""
    return _bind(STEP, STEP_OPS, jit, ops)


def _live(counters, steps, k, b):
    return counters[C_STATUS, b] == OK and k < steps[b]


def _lane_plants(plants, b, lanes):
    pa, pn = plants.params_a, plants.params_n
    wr, wc = plants.ws_rows, plants.ws_cols
    return bundles.Plants(
        bundles.Plant(plants.header_a, lane1(pa, 0, b, lanes, pa.shape[0]),
                      lane2(plants.ws_a, 0, b, lanes, wr, wc)),
        bundles.Plant(plants.header_n, lane1(pn, 0, b, lanes, pn.shape[0]),
                      lane2(plants.ws_n, 0, b, lanes, wr, wc)))


def _lane_work(work, b, lanes):
    ref, dist, loe, add = work.trig
    return _loop.Work(
        stages=lane2(work.stages, 0, b, lanes, 4, SIZE), yt=lane1(work.yt, 0, b, lanes, SIZE),
        slots=lane3(work.slots, 0, b, lanes, 3, N_SIGNAL_ROWS, N),
        vec=lane2(work.vec, 0, b, lanes, N_VEC, N),
        mat=lane3(work.mat, 0, b, lanes, N_MAT, N, N),
        scratch=lane2(work.scratch, 0, b, lanes, S, N), ds=lane1(work.ds, 0, b, lanes, M),
        law_signals=lane2(work.law_signals, 0, b, lanes, K, N),
        trig=(lane2(ref, 0, b, lanes, ref.shape[0] // TRIG_WIDTH, TRIG_WIDTH),
              lane2(dist, 0, b, lanes, dist.shape[0] // TRIG_WIDTH, TRIG_WIDTH),
              lane2(loe, 0, b, lanes, loe.shape[0] // TRIG_WIDTH, TRIG_WIDTH),
              lane2(add, 0, b, lanes, add.shape[0] // TRIG_WIDTH, TRIG_WIDTH)))


def _lane_held(carry, b, lanes):
    return lane2(carry.held, 0, b, lanes, 2 + K, N)


def sample_lanes(plants, ctrl, sched, carry, work, k):
    """The controller samples of the lanes that sample at step k (``loop.sample``, one
    lane at a time: a sample is rare next to the stages)."""
    counters, fcarry = carry.counters, carry.fcarry
    lanes = carry.y.shape[1]
    for b in range(lanes):
        if not (_live(counters, sched.steps, k, b) and sched.flags[k, b] & SAMPLE):
            continue
        lw = _lane_work(work, b, lanes)
        lc = lane1(counters, 0, b, lanes, N_COUNTERS)
        lf = lane1(fcarry, 0, b, lanes, N_FCARRY)
        lsched = bundles.Schedule(
            lane1(sched.t, 0, b, lanes, sched.t.shape[0]),
            lane1(sched.flags, 0, b, lanes, sched.flags.shape[0]),
            sched.sample_period[b],
            lane2(sched.noise, 0, b, lanes, sched.noise.shape[0] // (2 * N), 2 * N),
            lane1(sched.quantization, 0, b, lanes, 2 * N), sched.delay[b],
            lane1(sched.tau_limit, 0, b, lanes, N))
        lctrl = bundles.Law(0, lane2(ctrl.gains, 0, b, lanes, NG, N), USES_FUNNEL, NEEDS)
        j = lc[C_SAMPLE]
        bad = sample(_lane_plants(plants, b, lanes), lctrl, sched.t[k, b],
                     lane1(carry.y, 0, b, lanes, SIZE), lw.slots, lsched, j,
                     _lane_held(carry, b, lanes), lw, lane1(carry.y, 2 * N, b, lanes, M))
        lc[C_SAMPLE] = j + 1
        if bad >= 0:                   # the measured error is outside: the law is undefined
            vec = lw.vec
            x1 = vec[V_QM, bad] - vec[V_QR, bad]
            first_violation(lc, lf, k, bad, x1, vec[V_RHO, bad])
            event(lc, lf, LEFT_FUNNEL, k, bad, x1, vec[V_RHO, bad])


def stage_lanes(plants, ctrl, sched, carry, work, k, st, check_funnel):
    """RK4 stage ``st`` of step k of every lane (``loop.stage`` on the lane's views): the
    vectorized loop. Each lane's first joint outside the funnel goes to ``work.flags``;
    returns how many running lanes have one."""
    y, yt, stages, flags = carry.y, work.yt, work.stages, work.flags
    lanes = y.shape[1]
    c = 0.0 if st == 0 else (1.0 if st == 3 else 0.5)
    j = 0 if st == 0 else (2 if st == 3 else 1)
    prev = (st - 1 if st > 0 else 0) * SIZE
    n_out = 0
    for b in range(lanes):
        t0 = sched.t[k, b]
        ch = c * (sched.t[k + 1, b] - t0)
        for i in range(SIZE):
            yt[i, b] = y[i, b] if st == 0 else y[i, b] + ch * stages[prev + i, b]
        lw = _lane_work(work, b, lanes)
        # uses_funnel=False: a lane outside the funnel runs its stage to the end (its results are
        # discarded once it is stopped), so that the loop has no early exit
        lctrl = bundles.Law(0, lane2(ctrl.gains, 0, b, lanes, NG, N), False, NEEDS)
        bad = stage(_lane_plants(plants, b, lanes), lctrl, t0 + ch,
                    lane1(yt, 0, b, lanes, N), lane1(yt, N, b, lanes, N),
                    lane1(yt, 2 * N, b, lanes, M), lw.stages, st, SAMPLED, lw.slots, j,
                    check_funnel, lane1(sched.tau_limit, 0, b, lanes, N),
                    _lane_held(carry, b, lanes), lw)
        flags[b] = bad
        n_out += 1 if bad >= 0 and _live(carry.counters, sched.steps, k, b) else 0
    return n_out


def _funnel_events(sched, carry, work, k, lanes):
    """The running lanes that a stage found outside the funnel: the first violation, and
    the stop for a law that is undefined outside (``loop.advance``)."""
    counters, fcarry, flags = carry.counters, carry.fcarry, work.flags
    for b in range(lanes):
        bad = flags[b]
        if bad < 0 or not _live(counters, sched.steps, k, b):
            continue
        lc = lane1(counters, 0, b, lanes, N_COUNTERS)
        lf = lane1(fcarry, 0, b, lanes, N_FCARRY)
        x1 = work.yt[bad, b] - work.vec[V_QR * N + bad, b]
        rho = work.vec[V_RHO * N + bad, b]
        first_violation(lc, lf, k, bad, x1, rho)
        if USES_FUNNEL:
            event(lc, lf, LEFT_FUNNEL, k, bad, x1, rho)


def record_lanes(plants, sched, carry, rec, work, k):
    rows = rec.rows
    lanes = rows.shape[1]
    width = _loop.N_RECORD_BLOCKS * N + K * N + M
    rec_k = k // rec.every
    yt = work.yt
    for b in range(lanes):
        if _live(carry.counters, sched.steps, k, b):
            record(_lane_plants(plants, b, lanes),
                   lane2(rows, 0, b, lanes, rows.shape[0] // width, width), rec_k,
                   lane1(yt, 0, b, lanes, N), lane1(yt, N, b, lanes, N),
                   lane1(yt, 2 * N, b, lanes, M), SAMPLED, _lane_held(carry, b, lanes),
                   _lane_work(work, b, lanes))


def _divergence_events(sched, carry, work, k, lanes):
    counters, fcarry, flags = carry.counters, carry.fcarry, work.flags
    for b in range(lanes):
        if flags[b] < 0 or not _live(counters, sched.steps, k, b):
            continue
        # the joint: the first whose command is not finite, else that of the first state
        # entry that blew up (``loop.advance``)
        joint = flags[b] % N
        for i in range(N - 1, -1, -1):
            if not np.isfinite(work.vec[V_TAU * N + i, b]):
                joint = i
        event(lane1(counters, 0, b, lanes, N_COUNTERS), lane1(fcarry, 0, b, lanes, N_FCARRY),
              DIVERGED, k, joint, np.nan, np.nan)


def advance(plants, ctrl, sig, sched, carry, rec, work, k_begin, k_end, stop_below):
    """Advance steps [k_begin, k_end) of every lane; returns the step to continue from:
    ``k_end``, or the step after the one at whose end no more than ``stop_below`` lanes were
    running."""
    lanes = carry.y.shape[1]
    # 4 RK4 stages, read from the buffer's shape rather than written as a constant: one
    # copy of the (large, inlined) stage loop instead of four
    n_stages = work.stages.shape[0] // SIZE
    for k in range(k_begin, k_end):
        time_lanes(sig, sched, carry.fcarry, work, k)
        if SAMPLED:
            sample_lanes(plants, ctrl, sched, carry, work, k)
        for st in range(n_stages):
            check = st == 0 or USES_FUNNEL
            if stage_lanes(plants, ctrl, sched, carry, work, k, st, check) > 0:
                _funnel_events(sched, carry, work, k, lanes)
            if st == 0 and k % rec.every == 0:
                record_lanes(plants, sched, carry, rec, work, k)
        if update_lanes(sched, carry, work, k) > 0:
            _divergence_events(sched, carry, work, k, lanes)
        if count_live(sched, carry, k + 1) <= stop_below:
            return k + 1
    return k_end
