"""Signal tables: a signal is a sum of windowed terms, one row per term.

Row layout (float64, 8 columns):
    channel, kind, start, stop, a, b, c, d
A term is active while ``start <= t_active < stop``. The simulator passes the *midpoint*
of the current integration step as ``t_active`` so that the value used at a step's end
point is the left limit at a discontinuity that the step grid is aligned to.
"""

import numpy as np

from .jit import kernel

CHANNEL, KIND, START, STOP, A, B, C, D = range(8)
ROW_WIDTH = 8

CONSTANT = 0    # a
SINE = 1        # a sin(b t + c)
RAMP = 2        # a (t - start)
SMOOTHSTEP = 3  # a s((t - start)/b), s = 10x^3 - 15x^4 + 6x^5 on [0, 1], 1 after

EMPTY = np.zeros((0, ROW_WIDTH))


@kernel
def value(rows, t, t_active, out):
    """Sum of the active terms of every channel at time ``t`` (values only)."""
    out[:] = 0.0
    for r in range(rows.shape[0]):
        if t_active < rows[r, START] or t_active >= rows[r, STOP]:
            continue
        ch = int(rows[r, CHANNEL])
        kind = int(rows[r, KIND])
        a = rows[r, A]
        if kind == CONSTANT:
            out[ch] += a
        elif kind == SINE:
            out[ch] += a * np.sin(rows[r, B] * t + rows[r, C])
        elif kind == RAMP:
            out[ch] += a * (t - rows[r, START])
        else:
            x = min(max((t - rows[r, START]) / rows[r, B], 0.0), 1.0)
            out[ch] += a * x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


@kernel
def value_and_derivatives(rows, t, t_active, out, out_d, out_dd):
    """Value, first and second time derivative of every channel (for references)."""
    out[:] = 0.0
    out_d[:] = 0.0
    out_dd[:] = 0.0
    for r in range(rows.shape[0]):
        if t_active < rows[r, START] or t_active >= rows[r, STOP]:
            continue
        ch = int(rows[r, CHANNEL])
        kind = int(rows[r, KIND])
        a = rows[r, A]
        if kind == CONSTANT:
            out[ch] += a
        elif kind == SINE:
            w = rows[r, B]
            arg = w * t + rows[r, C]
            s = np.sin(arg)
            co = np.cos(arg)
            out[ch] += a * s
            out_d[ch] += a * w * co
            out_dd[ch] -= a * w * w * s
        elif kind == RAMP:
            out[ch] += a * (t - rows[r, START])
            out_d[ch] += a
        else:
            dur = rows[r, B]
            x = (t - rows[r, START]) / dur
            if x >= 1.0:
                out[ch] += a
            elif x > 0.0:
                out[ch] += a * x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
                out_d[ch] += a * 30.0 * x * x * (1.0 - x) * (1.0 - x) / dur
                out_dd[ch] += a * 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (dur * dur)
