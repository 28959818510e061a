"""One controller sample outside the closed loop: what ``manipctl.simulation.policy`` calls.

The sample itself is the loop's own (``loop.sample``: the sampled-data path, bound to an
engine's law like the rest of the template): measured state in, nominal terms, the law,
its state advanced by forward Euler over the sample period, the command held. These
helpers give it its inputs from a few flat arrays, so that the engine's entry
``policy_step`` (``manipctl.engine.generate``) is one compiled call from Python without
a namedtuple to unbox per call:

``bundles``  the bundles ``sample`` reads, built from the flat arrays (no measurement
             noise, no quantization, no delay: the caller measured the state)
``load``     t, q, q' into the state vector and slot 0 (reference and funnel at t);
             returns -1, or -2 - i when entry i of [q, q'] is not finite
``step``     one policy sample from those flat arrays: a template like ``loop``'s, whose
             ``sample`` ``bind`` sets (an engine's, compiled; or a Python law's, interpreted)

Imports: numpy and ``kernels`` (bundles, funnel, jit, loop, signals) only. Used by the
engines ``manipctl.engine`` generates (their ``policy_step``) and, bound in Python, by
``manipctl.simulation.policy`` for a Python law.
"""

import numpy as np

from . import funnel, signals
from .bundles import Law, Plant, Plants, Schedule
from .jit import kernel, rebind
from .loop import S_AR, S_DRHO, S_QR, S_RHO, S_VR, Work

#: ``flags`` (int64): the law's kind in its engine, whether it stops at the funnel
#: boundary, its needs bits
F_KIND, F_STOPS, F_NEEDS = range(3)
N_FLAGS = 3


@kernel
def bundles(gains, flags, header, params, ws, vec, mat, scratch, slots, ds, law_signals,
            zeros, period, regressor):
    """(plants, controller, schedule, work) for ``loop.sample``; ``zeros`` is a
    (1 x 2n) array of zeros (the noise row, the quantization steps), ``regressor`` the
    law's regressor buffer (n x p)."""
    plant = Plant(header, params, ws)
    ctrl = Law(flags[F_KIND], gains, flags[F_STOPS] != 0, flags[F_NEEDS])
    row = zeros[0]
    sched = Schedule(row, flags, period, zeros, row, np.int64(0), row)
    work = Work(vec, vec, slots, vec, mat, scratch, ds, law_signals, (vec, vec, vec, vec),
                regressor)
    return Plants(plant, plant), ctrl, sched, work


@kernel
def load(t, q, dq, y, reference, funnel_table, slots):
    """y[:2n] = [q, q'] and slot 0 = the reference and the funnel at t (the value right
    of a switch at t, as a sample at a switch sees it)."""
    n = q.size
    for i in range(n):
        if not np.isfinite(q[i]):
            return -2 - i
        if not np.isfinite(dq[i]):
            return -2 - n - i
        y[i] = q[i]
        y[n + i] = dq[i]
    sl = slots[0]
    signals.value_and_derivatives(reference, t, t, sl[S_QR], sl[S_VR], sl[S_AR])
    funnel.rho_and_rate(funnel_table, t, sl[S_RHO], sl[S_DRHO])
    return -1


# ---------------------------------------------------------------------- the sample
#: the operation ``step`` calls by name, bound by ``bind``: ``sample``, the loop's
#: sampled-data step of an engine's law (``loop.bind(...).sample``) or of a Python law
OPS = ("sample",)


def _unbound(*args):
    raise RuntimeError("kernels.policy: the template is unbound; use bind(...).step")


sample = _unbound


def bind(jit=None, **ops):
    """``step`` with ``ops`` (``sample``) as its global, passed through ``jit`` (a numba
    decorator; None: plain Python)."""
    return rebind(globals(), ("step",), OPS, ops, jit)


def step(t, q, dq, y, held, gains, flags, header, params, ws, reference, funnel_table, vec,
         mat, scratch, slots, ds, law_signals, zeros, period, regressor):
    """One policy sample from flat arrays: returns -1, the joint found outside the funnel
    (a law that stops there), or -2 - i for a non-finite entry i of [q, q']."""
    bad = load(t, q, dq, y, reference, funnel_table, slots)
    if bad != -1:
        return bad
    plants, ctrl, sched, work = bundles(gains, flags, header, params, ws, vec, mat, scratch,
                                        slots, ds, law_signals, zeros, period, regressor)
    return sample(plants, ctrl, t, y, slots, sched, 0, held, work, y[2 * q.size:])
