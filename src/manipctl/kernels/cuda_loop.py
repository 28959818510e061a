"""The closed loop on a CUDA device: one thread per run, running the per-run loop itself.

``kernels.loop.advance``, the template every single run goes through on the CPU, is bound
to a law and a plant kind (``bind``) and called by one CUDA thread per run (``run_lanes``),
on that run's slices of lane-stacked arrays: every per-run buffer of the CPU loop
(``loop.workspace``, the carry, the record, the schedule, the signal tables, the plant and
gain arrays) gets a last axis of one entry per run, ``a[..., b]`` is run b's own buffer (a
strided view: nothing is copied or allocated on the device), and consecutive threads read
consecutive addresses (coalesced loads). No formula is restated here: the stage, the record,
the sample, the step and the law are the CPU loop's, compiled for the device by numba-cuda,
which retargets the ``@njit`` kernels they call and maps libm's functions to libdevice's.

The same source runs in numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``, no GPU): the
kernel's body is then Python, and ``bind(None, ...)`` gives the template as plain Python
too (the interpreted loop of ``kernels.loop``), whose inner kernels run compiled for the
CPU; only the thread index and the launch are the simulator's.

Imports: numba (and numba-cuda's ``numba.cuda``) and ``kernels`` (batch_loop's stand-ins,
bundles, jit, loop) only.
Used by ``manipctl.simulation.cuda``, after it has checked that numba-cuda is installed.
"""

from numba import cuda

from . import bundles, loop
from .batch_loop import no_coriolis, no_gravity  # the stand-ins of a kind without them
from .jit import rebind

# ---------------------------------------------------------------------- the law's entry
#: the law the wrapper below calls (a law kernel: law(g, inp, s, out, work)), bound by bind
LAW_OPS = ("law_kernel",)


def _unbound(*args):
    raise RuntimeError("kernels.cuda_loop: the template is unbound; use bind(...)")


law_kernel = advance = _unbound


def law(kind, g, inp, s, out, work):
    """The loop's ``law`` operation: the one law of this kernel, called directly (inlined;
    the CPU's single-run loop calls a law through its address, which a device cannot)."""
    law_kernel(g, inp, s, out, work)


def two_plants(dynamics):
    """A ``dynamics_pair`` from a plant kind's ``dynamics`` (a kind without its own pair):
    the actual and the nominal arm's terms, one after the other."""
    def pair(a, b, q, v, ha, ba, hb, bb):
        dynamics(a, q, v, ha, ba)
        dynamics(b, q, v, hb, bb)
    return pair


def bind(jit, *, law_kernel, dynamics, dynamics_pair, coriolis, gravity):
    """``loop``'s template bound to ``law_kernel`` and a plant kind's functions, each
    function passed through ``jit`` (``jit.template`` for the device: inlined; None: plain
    Python, for the simulator); returns the namespace whose ``advance`` a thread runs."""
    wrapped = rebind(globals(), ("law",), LAW_OPS, {"law_kernel": law_kernel}, jit).law
    return loop.bind(jit, law=wrapped, law_routine=wrapped, dynamics=dynamics,
                     dynamics_pair=dynamics_pair, coriolis=coriolis, gravity=gravity)


# ---------------------------------------------------------------------- one thread, one run
def lane_bundles(plants, ctrl, sig, sched, carry, rec, work, b):
    """Run b's bundles (``loop.advance``'s arguments) from the lane-stacked ones: each
    array's last index b, the scalars that differ per run (sample period, delay) read at
    b, those the runs share (the plants' headers, the law's kind, funnel use and needs, the
    record interval) as they are. The record's metric accumulator is run b's too: the
    metrics count every step on the device as on the CPU (``kernels.online``)."""
    pa, pn = plants.actual, plants.nominal
    lp = bundles.Plants(bundles.Plant(pa.header, pa.params[..., b], pa.ws[..., b]),
                        bundles.Plant(pn.header, pn.params[..., b], pn.ws[..., b]))
    lc = bundles.Law(ctrl.kind, ctrl.gains[..., b], ctrl.uses_funnel, ctrl.needs)
    ls = bundles.Signals(sig.reference[..., b], sig.disturbance[..., b],
                         sig.effectiveness[..., b], sig.additive[..., b], sig.funnel[..., b])
    lsc = bundles.Schedule(sched.t[..., b], sched.flags[..., b], sched.sample_period[b],
                           sched.noise[..., b], sched.quantization[..., b], sched.delay[b],
                           sched.tau_limit[..., b])
    lca = bundles.Carry(carry.y[..., b], carry.held[..., b], carry.counters[..., b],
                        carry.fcarry[..., b])
    lr = bundles.Record(rec.rows[..., b], rec.every, rec.row[..., b], rec.metrics[..., b],
                        rec.constants[..., b])
    ref, dist, loe, add = work.trig
    lw = loop.Work(stages=work.stages[..., b], yt=work.yt[..., b], slots=work.slots[..., b],
                   vec=work.vec[..., b], mat=work.mat[..., b], scratch=work.scratch[..., b],
                   ds=work.ds[..., b], law_signals=work.law_signals[..., b],
                   trig=(ref[..., b], dist[..., b], loe[..., b], add[..., b]),
                   y=work.y[..., b])
    return lp, lc, ls, lsc, lca, lr, lw


def run_lanes(plants, ctrl, sig, sched, carry, rec, work, steps, k_begin, k_end):
    """The CUDA kernel: thread b advances run b over its steps in [k_begin, k_end)
    (``steps[b]`` is the length of run b's own grid); threads past the last run return."""
    b = cuda.grid(1)
    if b < steps.shape[0]:
        lp, lc, ls, lsc, lca, lr, lw = lane_bundles(plants, ctrl, sig, sched, carry, rec,
                                                    work, b)
        advance(lp, lc, ls, lsc, lca, lr, lw, k_begin, min(k_end, steps[b]))


def kernel(bound, inline=None, launch=None):
    """The CUDA kernel ``run_lanes`` calling ``bound.advance`` (``bind``'s): its helper
    ``lane_bundles`` passed through ``inline`` (``jit.template`` on the device, None for
    the simulator) and the kernel through ``launch`` (default ``numba.cuda.jit``)."""
    helper = inline(lane_bundles) if inline is not None else lane_bundles
    return rebind(globals(), ("run_lanes",), ("advance", "lane_bundles"),
                  {"advance": bound.advance, "lane_bundles": helper},
                  launch or cuda.jit).run_lanes


__all__ = ["bind", "kernel", "lane_bundles", "no_coriolis", "no_gravity", "run_lanes",
           "two_plants"]
