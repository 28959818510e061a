"""Signal tables: a signal is a sum of windowed terms, one row per term.

Row layout (float64, 8 columns):
    channel, kind, start, stop, a, b, c, d
A term is active while ``start <= t_active < stop``. The simulator passes the *midpoint*
of the current integration step as ``t_active`` so that the value used at a step's end
point is the left limit at a discontinuity that the step grid is aligned to.

A piecewise polynomial (a sampled trajectory's spline, minimum-jerk segments) is one term
row of kind PPOLY whose coefficients live further down the same table: after the term rows
an END row, then one block per PPOLY row of ``b`` segment rows starting at row ``a``,

    t_k, c_0, c_1, c_2, c_3, c_4, c_5, (unused)

the polynomial sum_j c_j (t - t_k)^j of degree <= 5 in force from knot t_k on (the segment
is found by bisection on t, not on t_active: the pieces join with continuous value, slope
and curvature, so no grid alignment is needed). The loops stop at END, so a table with
thousands of segments costs a bisection per evaluation, and a new trajectory is new data.

Each formula is written once, as a scalar kernel: the terms (``constant_term``, ``sine_term``,
``ramp_term``, ``smoothstep_term``, each its value and two time derivatives, and the window
``active``), the stage times (``stage_time``) and the sine terms' trig tables (``phase``,
``half_angle``, ``rotate``). The single-run loop sums them here (``value``... through
``_terms``; ``trig_exact``, ``trig_advance``); the lock-step batch loop
(``kernels.batch_loop``) calls the same scalars term by term over its lanes.

Imports: numpy and ``kernels.jit`` only. Used by ``kernels.loop``, ``kernels.batch_loop``,
``kernels.policy`` and, from Python, the drivers (``manipctl.simulation``, the MuJoCo loop,
``verification``) and the design rules.
"""

import numpy as np

from .jit import kernel, routine
from .vmath import clamp

CHANNEL, KIND, START, STOP, A, B, C, D = range(8)
ROW_WIDTH = 8

CONSTANT = 0    # a
SINE = 1        # a sin(b t + c)
RAMP = 2        # a (t - start)
SMOOTHSTEP = 3  # a s((t - start)/b), s = 10x^3 - 15x^4 + 6x^5 on [0, 1], 1 after
PPOLY = 4       # piecewise polynomial: b segment rows from row a (see above)
END = 5         # the end of the term rows: the segment blocks follow

# columns of a segment row: its knot, then the coefficients of (t - knot)^0 .. ^5
SEG_T = 0
SEG_C = 1
SEG_COEFFICIENTS = 6

EMPTY = np.zeros((0, ROW_WIDTH))


# trig table, one row per signal row: sin and cos of a sine term's argument at the three
# RK4 stage times t0, t0 + h/2, t0 + h of a step, and the half-step rotation cos, sin
TRIG_WIDTH = 8
ROT_COS, ROT_SIN = 6, 7


# ---------------------------------------------------------------------- the formulas
@kernel
def stage_time(t0, h, j):
    """Stage time j (0, 1, 2: t0, the midpoint, t0 + h) of the RK4 step [t0, t0 + h]."""
    return t0 + 0.5 * j * h


@kernel
def active(t_active, start, stop):
    """Whether a term of window [start, stop) is active at ``t_active``."""
    return not (t_active < start or t_active >= stop)


@kernel
def constant_term(a):
    """(value, first, second time derivative) of the term a."""
    return a, 0.0, 0.0


@kernel
def sine_term(a, w, s, co):
    """(value, first, second time derivative) of a sin(w t + c), from s = sin(w t + c) and
    co = cos(w t + c)."""
    return a * s, a * w * co, -(a * w * w * s)


@kernel
def ramp_term(a, t, start):
    """(value, first, second time derivative) of a (t - start)."""
    return a * (t - start), a, 0.0


@kernel
def smoothstep_term(a, t, start, dur):
    """(value, first, second time derivative) of a s((t - start)/dur), s = 10x^3 - 15x^4 +
    6x^5 on [0, 1], 0 before and 1 after."""
    x = clamp((t - start) / dur, 0.0, 1.0)
    return (a * x * x * x * (10.0 + x * (-15.0 + 6.0 * x)),
            a * 30.0 * x * x * (1.0 - x) * (1.0 - x) / dur,
            a * 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (dur * dur))


@kernel
def phase(w, c, t):
    """The argument w t + c of a sine term at t."""
    return w * t + c


@kernel
def half_angle(w, h):
    """The angle w h / 2 a sine term's argument moves by over half a step of length h."""
    return 0.5 * w * h


@kernel
def rotate(s, co, cd, sd):
    """(sin, cos) of x + d from s = sin x, co = cos x, cd = cos d, sd = sin d (angle
    addition)."""
    return s * cd + co * sd, co * cd - s * sd


# ---------------------------------------------------------------------- the tables
@kernel
def trig_exact(rows, t0, h, h_rot, trig):
    """Fill ``trig`` for the step [t0, t0 + h] with libm's sin and cos, and the rotation
    that ``trig_advance`` applies for steps of length ``h_rot``."""
    for r in range(rows.shape[0]):
        kind = int(rows[r, KIND])
        if kind == END:
            break
        if kind != SINE:
            continue
        w, c = rows[r, B], rows[r, C]
        for j in range(3):
            arg = phase(w, c, stage_time(t0, h, j))
            trig[r, 2 * j] = np.sin(arg)
            trig[r, 2 * j + 1] = np.cos(arg)
        angle = half_angle(w, h_rot)
        trig[r, ROT_COS] = np.cos(angle)
        trig[r, ROT_SIN] = np.sin(angle)


@kernel
def trig_advance(rows, trig):
    """Move ``trig`` on by one step of length ``h_rot``: the old end point is the new start,
    the other two times follow by the angle-addition formulas (two rotations by w h_rot / 2).

    Each rotation adds about an ulp of error, so the caller re-synchronises with
    ``trig_exact`` every few dozen steps (see ``step.SYNC_EVERY``)."""
    for r in range(rows.shape[0]):
        kind = int(rows[r, KIND])
        if kind == END:
            break
        if kind != SINE:
            continue
        cd, sd = trig[r, ROT_COS], trig[r, ROT_SIN]
        s, co = trig[r, 4], trig[r, 5]
        trig[r, 0] = s
        trig[r, 1] = co
        for j in (1, 2):
            s, co = rotate(s, co, cd, sd)
            trig[r, 2 * j] = s
            trig[r, 2 * j + 1] = co


@routine
def _ppoly(rows, first, count, t, derivatives, ch, out, out_d, out_dd):
    """Add the piecewise polynomial of segment rows [first, first + count) at t: the last
    segment whose knot is <= t (the first one before it). A routine, compiled once and
    called, not inlined into every signal evaluation of the loop (compile time)."""
    lo, hi = 0, count - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if rows[first + mid, SEG_T] <= t:
            lo = mid
        else:
            hi = mid - 1
    r = first + lo
    x = t - rows[r, SEG_T]
    c0, c1, c2 = rows[r, SEG_C], rows[r, SEG_C + 1], rows[r, SEG_C + 2]
    c3, c4, c5 = rows[r, SEG_C + 3], rows[r, SEG_C + 4], rows[r, SEG_C + 5]
    out[ch] += c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5))))
    if derivatives:
        out_d[ch] += c1 + x * (2.0 * c2 + x * (3.0 * c3 + x * (4.0 * c4 + x * 5.0 * c5)))
        out_dd[ch] += 2.0 * c2 + x * (6.0 * c3 + x * (12.0 * c4 + x * 20.0 * c5))


@kernel
def _terms(rows, t, t_active, exact, trig, slot, derivatives, out, out_d, out_dd):
    """Sum the active terms at ``t``. A sine term takes its sin and cos from libm when
    ``exact``, else from ``trig[:, 2 slot: 2 slot + 2]``. ``out_d`` and ``out_dd`` (first and
    second time derivative) are written only when ``derivatives``."""
    for i in range(out.size):
        out[i] = 0.0
        if derivatives:
            out_d[i] = 0.0
            out_dd[i] = 0.0
    for r in range(rows.shape[0]):
        kind = int(rows[r, KIND])
        if kind == END:
            break
        if not active(t_active, rows[r, START], rows[r, STOP]):
            continue
        ch = int(rows[r, CHANNEL])
        a = rows[r, A]
        if kind == CONSTANT:
            v, _, _ = constant_term(a)
            out[ch] += v
        elif kind == SINE:
            w = rows[r, B]
            if exact:
                arg = phase(w, rows[r, C], t)
                s = np.sin(arg)
                co = np.cos(arg) if derivatives else 0.0
            else:
                s = trig[r, 2 * slot]
                co = trig[r, 2 * slot + 1]
            v, d, dd = sine_term(a, w, s, co)
            out[ch] += v
            if derivatives:
                out_d[ch] += d
                out_dd[ch] += dd
        elif kind == RAMP:
            v, d, _ = ramp_term(a, t, rows[r, START])
            out[ch] += v
            if derivatives:
                out_d[ch] += d
        elif kind == PPOLY:
            _ppoly(rows, int(a), int(rows[r, B]), t, derivatives, ch, out, out_d, out_dd)
        else:
            v, d, dd = smoothstep_term(a, t, rows[r, START], rows[r, B])
            out[ch] += v
            if derivatives:
                out_d[ch] += d
                out_dd[ch] += dd


@kernel
def value(rows, t, t_active, out):
    """Sum of the active terms of every channel at time ``t`` (values only)."""
    _terms(rows, t, t_active, True, rows, 0, False, out, out, out)


@kernel
def value_and_derivatives(rows, t, t_active, out, out_d, out_dd):
    """Value, first and second time derivative of every channel (for references)."""
    _terms(rows, t, t_active, True, rows, 0, True, out, out_d, out_dd)


@kernel
def value_at_stage(rows, trig, slot, t, t_active, out):
    """``value`` at stage time ``slot`` of the step that ``trig`` holds."""
    _terms(rows, t, t_active, False, trig, slot, False, out, out, out)


@kernel
def value_and_derivatives_at_stage(rows, trig, slot, t, t_active, out, out_d, out_dd):
    """``value_and_derivatives`` at stage time ``slot`` of the step that ``trig`` holds."""
    _terms(rows, t, t_active, False, trig, slot, True, out, out_d, out_dd)
