"""The lock-step batch of closed loops: B runs of one shape advanced together, step by step.

Every per-run quantity lives in a structure of arrays with the lane (the run) as its last,
contiguous axis: a buffer of R values per run is a C-contiguous (R, B) array, so that lane b
of row r is ``a[r, b]`` and the rows of consecutive lanes are consecutive in memory. The
loops over lanes are innermost, and LLVM's loop vectorizer turns each into SIMD code
(``jit.batch_entry``): lane b is one run, a SIMD register holds 4 or 8 of them.

The RK4 stage of a lane is the per-run closed loop itself: ``kernels.loop``'s ``stage``
(and ``record``, ``sample``), the law and the plant kernels are called, unchanged, inside
the loop over lanes on **lane views** (``kernels.lanes``: lane b of a block of
rows, as an array whose shape is the per-run shape, a compile-time literal where the engine
knows it, and whose strides are multiples of B). The literal joint count lets LLVM unroll
the laws' joint loops, so that the lane loop's body is straight-line code it vectorizes;
strides derived from B let it prove that lanes never touch each other's rows.

What does not depend on the law is written with the lanes innermost: the time signals
(``kernels.batch_signals.time_lanes``, bound per width and shared by the engines of that
width) and, here, the RK4 update (``update_lanes``, compiled once for every engine:
``jit.batch_routine``).
Neither restates a formula: each lane loop calls the scalar kernels of the single-run loop
(``step.rk4_update``, ``step.diverged``; the signal terms and funnels of ``signals`` and
``funnel``), with ``vmath``'s sin, cos and exp in place of libm's so that LLVM can
vectorize the loop.

``advance`` is a template like ``kernels.loop.advance``, in two parts: the lane loops
(``bind_lanes``: they call ``loop``'s stage, record and sample functions bound to the law
and plant) and the step (``bind_step``: ``advance``, which calls the lane loops); both read
the engine's constants ``CONSTANTS`` (N joints, the law's M states, K signals, S
scratch rows, NG gain rows, whether it stops at the funnel, the nominal terms it needs,
sampled-data or continuous control); ``manipctl.engine`` generates the module that binds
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

A lane's arithmetic depends on its own data only: its bits do not depend on the other lanes
or its position (the engine's width B, the constant ``LANES``, is a multiple of the vector
width, and the driver fills the lanes beyond its runs with copies of real ones, so that no
lane runs in the vectorized loops' scalar remainder).

What makes the lane loops vector code (``tests/test_batch_vector.py`` reads the stage loop's
assembly): no call inside them (``vmath``'s math, min, max and sqrt as instructions), no
exit but the loop's end (a stopped lane is a mask, found after the loop), and no row of a
buffer written and read at a distance LLVM cannot prove: B is a compile-time constant, every
buffer is indexed through lane views or ``lanes.fixed`` (rows a constant distance apart),
and the stage's state ``y + c h k`` is formed in a loop of its own, before the stage loop
that writes ``k``.

``advance(k_begin, k_end, stop_below)`` returns early, after a whole step, once no more than
``stop_below`` lanes are running (0: once every lane has stopped).

Imports: numpy and ``kernels`` (batch_signals, bundles, jit, lanes, loop, signals, step)
only.
Used by the batch engines ``manipctl.engine`` generates (``bind_lanes``, ``bind_step``, the
stand-ins ``no_*``) and its driver (the bundles, ``workspace``).
"""

import types
from collections import namedtuple

import numpy as np

from . import bundles, loop, online, step
from .batch_signals import T_ROWS
from .jit import batch_routine, kernel, rebind
from .lanes import fixed, lane1, lane2, lane3
from .loop import N_MAT, N_SIGNAL_ROWS, N_VEC, V_QM, V_QR, V_RHO, V_TAU
from .signals import TRIG_WIDTH
from .step import (
    C_SAMPLE,
    C_STATUS,
    DIVERGED,
    LEFT_FUNNEL,
    N_COUNTERS,
    N_FCARRY,
    OK,
    SAMPLE,
    event,
    first_violation,
)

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
#: the record rows (rows * width, B), how often a step is recorded, the step's row (width,
#: B), the metric accumulators (``online.size(N)``, B) and their constants
#: (``len(online.CONSTANTS)``, B)
Record = bundles.Record
#: loop.Work's buffers, one column per lane (stages 4 (2N + M), slots 3 * 8 * N, vec 14 N,
#: mat 5 N N, scratch S N, ds M, law_signals K N, trig 4 tables (rows * 8)), the step times
#: (``batch_signals.T_ROWS``, B), the term sums (3 N, B) and a lane flag (B)
Work = namedtuple("Work", ["stages", "yt", "slots", "vec", "mat", "scratch", "ds",
                           "law_signals", "trig", "times", "sums", "flags"])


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


# ---------------------------------------------------------------------- the step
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
            yn = step.rk4_update(y[i, b], hk, stages[i, b], stages[size + i, b],
                                 stages[2 * size + i, b], stages[3 * size + i, b])
            y[i, b] = yn if live else y[i, b]
            flags[b] = i if flags[b] < 0 and step.diverged(yn) else flags[b]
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
STEP_OPS = ("stage_lanes", "record_lanes", "sample_lanes", "time_lanes")
#: the engine's constants: N joints, M states, K law signals, S scratch rows, NG gain rows,
#: whether the law stops at the funnel, its nominal-term bits, sampled-data control, and
#: the number of lanes B (every buffer's last axis): a constant, so that the rows of one
#: buffer are a known distance apart and LLVM proves, without run-time checks, that a lane
#: loop's reads and writes of different rows never overlap
CONSTANTS = ("N", "M", "K", "S", "NG", "USES_FUNNEL", "NEEDS", "SAMPLED", "LANES")
#: the lane loops (``bind_lanes``) and the step (``bind_step``)
LANE_LOOPS = ("_live", "_lane_plants", "_lane_work", "_lane_held", "sample_lanes",
              "stage_lanes", "record_lanes")
STEP = ("_live", "_funnel_events", "_divergence_events", "advance")


def _unbound(*args):
    raise RuntimeError("kernels.batch_loop: the template is unbound; use bind_lanes and "
                       "bind_step")


stage = record = sample = time_lanes = _unbound
N = M = K = S = NG = USES_FUNNEL = NEEDS = SAMPLED = LANES = SIZE = None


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
    return loop.Work(
        stages=lane2(work.stages, 0, b, lanes, 4, SIZE), yt=lane1(work.yt, 0, b, lanes, SIZE),
        slots=lane3(work.slots, 0, b, lanes, 3, N_SIGNAL_ROWS, N),
        vec=lane2(work.vec, 0, b, lanes, N_VEC, N),
        mat=lane3(work.mat, 0, b, lanes, N_MAT, N, N),
        scratch=lane2(work.scratch, 0, b, lanes, S, N), ds=lane1(work.ds, 0, b, lanes, M),
        law_signals=lane2(work.law_signals, 0, b, lanes, K, N),
        trig=(lane2(ref, 0, b, lanes, ref.shape[0] // TRIG_WIDTH, TRIG_WIDTH),
              lane2(dist, 0, b, lanes, dist.shape[0] // TRIG_WIDTH, TRIG_WIDTH),
              lane2(loe, 0, b, lanes, loe.shape[0] // TRIG_WIDTH, TRIG_WIDTH),
              lane2(add, 0, b, lanes, add.shape[0] // TRIG_WIDTH, TRIG_WIDTH)),
        # no regressor buffer: a law that needs one is not batched (simulation.batch)
        y=lane2(work.law_signals, 0, b, lanes, K, N))


def _lane_held(carry, b, lanes):
    return lane2(carry.held, 0, b, lanes, 2 + K, N)


def sample_lanes(plants, ctrl, sched, carry, work, k):
    """The controller samples of the lanes that sample at step k (``loop.sample``, one
    lane at a time: a sample is rare next to the stages)."""
    counters, fcarry = carry.counters, carry.fcarry
    lanes = LANES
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
    lanes = LANES
    c, j = step.rk4_stage(st)
    prev = (st - 1 if st > 0 else 0) * SIZE
    n_out = 0
    # Every access through a lane view or ``fixed`` (strides from the constant LANES), and
    # the stage's state in a loop of its own (rows outer, lanes inner: LLVM vectorizes the
    # innermost loop only): the stage loop then reads no row that it writes, and LLVM
    # proves that its lanes are independent without run-time overlap checks (a loop that
    # would need too many of them stays scalar).
    t, fstages = fixed(sched.t, lanes), fixed(stages, lanes)
    fy, fyt = fixed(y, lanes), fixed(yt, lanes)
    for i in range(SIZE):
        for b in range(lanes):
            ch = c * (t[k + 1, b] - t[k, b])
            fyt[i, b] = fy[i, b] if st == 0 else fy[i, b] + ch * fstages[prev + i, b]
    for b in range(lanes):
        tk = lane1(sched.t, k, b, lanes, 2)
        t0 = tk[0]
        ch = c * (tk[1] - t0)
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
    """The record row of step k of every running lane (``loop.record``), kept in the
    record at the steps it keeps."""
    rows, row = rec.rows, rec.row
    lanes = LANES
    width = loop.N_RECORD_BLOCKS * N + K * N + M
    keep = k % rec.every == 0
    rec_k = k // rec.every
    yt = work.yt
    for b in range(lanes):
        if _live(carry.counters, sched.steps, k, b):
            lrow = lane1(row, 0, b, lanes, width)
            record(_lane_plants(plants, b, lanes), lrow,
                   lane1(yt, 0, b, lanes, N), lane1(yt, N, b, lanes, N),
                   lane1(yt, 2 * N, b, lanes, M), SAMPLED, _lane_held(carry, b, lanes),
                   _lane_work(work, b, lanes))
            if keep:
                kept = lane1(rows, rec_k * width, b, lanes, width)
                for i in range(width):
                    kept[i] = lrow[i]


@batch_routine
def commit_lanes(sched, carry, rec, k, n):
    """Step k of every lane still running after it (not stopped at the funnel, not
    diverged) into its metrics (``online.commit`` of its record row)."""
    row, acc, consts, t = rec.row, rec.metrics, rec.constants, sched.t
    lanes = row.shape[1]
    for b in range(lanes):
        if carry.counters[C_STATUS, b] == OK and k < sched.steps[b]:
            online.commit(acc[:, b], consts[:, b], row[:, b], n, k, t[k, b],
                          t[k + 1, b] - t[k, b])


def _divergence_events(sched, carry, work, k, lanes):
    counters, fcarry, flags = carry.counters, carry.fcarry, work.flags
    for b in range(lanes):
        if flags[b] < 0 or not _live(counters, sched.steps, k, b):
            continue
        joint = step.divergence_joint(flags[b], lane1(work.vec, V_TAU * N, b, lanes, N))
        event(lane1(counters, 0, b, lanes, N_COUNTERS), lane1(fcarry, 0, b, lanes, N_FCARRY),
              DIVERGED, k, joint, np.nan, np.nan)


def advance(plants, ctrl, sig, sched, carry, rec, work, k_begin, k_end, stop_below):
    """Advance steps [k_begin, k_end) of every lane; returns the step to continue from:
    ``k_end``, or the step after the one at whose end no more than ``stop_below`` lanes were
    running."""
    lanes = LANES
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
            if st == 0:
                record_lanes(plants, sched, carry, rec, work, k)
        if update_lanes(sched, carry, work, k) > 0:
            _divergence_events(sched, carry, work, k, lanes)
        commit_lanes(sched, carry, rec, k, N)
        if count_live(sched, carry, k + 1) <= stop_below:
            return k + 1
    return k_end
