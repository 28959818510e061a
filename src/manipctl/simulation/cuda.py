"""Runs as CUDA threads: one thread per run, each running the per-run closed loop.

``simulate_many_cuda(scenarios, controller)`` is ``batch.simulate_many`` on a GPU: each run
is prepared exactly as for a single CPU run (``inputs_for`` and ``loop.loop_arguments``: the
same arrays), the runs of one shape (the same law, plant kind and array sizes) are stacked
with one last axis entry per run, sent to the device, and advanced by the kernel of
``kernels.cuda_loop`` (the CPU's ``kernels.loop.advance``, compiled for the device, one
thread per run); the carries and records come back and become the same
``SimulationResult``s as ``simulate``'s (``loop.result_of``, ``loop="cuda"``).

Needs the ``gpu`` extra (numba-cuda with the CUDA toolkit's NVVM and libdevice) and a CUDA
driver with a GPU, or numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``: no GPU, the
kernel's body run as Python threads; slow, for tests). ``unavailable()`` names what is
missing in one line; ``kernels.cuda_math`` fills the gaps of numba-cuda's scalar NumPy
functions on the device.

Accuracy: a run on the device is the CPU run's arithmetic with libdevice's exp, log, sin,
cos, atan and pow in place of glibc's (each within 2 ulp: the CUDA math library's
documented bounds) and FMA contraction (NVVM's default): the same order of difference as
the CPU batch's vmath, so the same bound is expected (metrics within 1e-9 relative of
``simulate`` over the paper's 10 s) but it was not measured on a GPU (docs/gpu.md). In the
simulator a run's arithmetic is the CPU's own (tests/test_cuda.py).

Layer: simulation (imports ``errors``, ``extras``, ``kernels``, ``plants`` and the drivers
``inputs``, ``loop`` and ``bounds`` beside it). Used by ``studies``.
"""

from __future__ import annotations

import importlib.util
import os
import time

import numpy as np

from ..errors import ConfigError
from ..extras import MissingExtra
from ..kernels import bundles, jit
from ..plants.kinds import kind_of
from .bounds import unchecked
from .inputs import KernelInputs, inputs_for
from .loop import loop_arguments, result_of, run

#: threads per block (a multiple of the warp's 32; small, as each thread holds a whole
#: closed loop's registers)
THREADS = 64
#: runs per launch at most (the device holds their records and buffers together)
DEFAULT_LAUNCH = 65536


def simulated() -> bool:
    """Whether numba's CUDA simulator stands in for the device (``NUMBA_ENABLE_CUDASIM``)."""
    return os.environ.get("NUMBA_ENABLE_CUDASIM", "0") not in ("", "0")


def unavailable(option: str = "--device cuda", driver=None) -> str | None:
    """One line naming what a run on the GPU lacks (the extra, the CUDA driver, a GPU),
    or None when it can run (on a GPU, or in numba's CUDA simulator). ``driver``: numba-cuda's
    driver object (default: its own; a stand-in for the tests)."""
    if importlib.util.find_spec("numba_cuda") is None:
        return str(MissingExtra("gpu", "numba-cuda"))   # "... --device cuda needs it: pip ..."
    if simulated():
        return None
    try:
        from numba.cuda.cudadrv.error import CudaSupportError
        if driver is None:
            from numba.cuda.cudadrv.driver import driver
    except ImportError as err:                # a broken install of the extra
        return f"{option}: {MissingExtra('gpu', 'numba-cuda', str(err))}"
    try:
        available = driver.is_available
    except CudaSupportError as err:
        available, reason = False, str(err)
    else:
        reason = driver.initialization_error or ""
    if not available:
        first = next((line.strip(" :") for line in reason.splitlines() if line.strip(" :")
                      and "Error at driver init" not in line), "no detail")
        if "cannot be found" in first:
            return (f"{option}: no CUDA driver on this machine (libcuda, which comes with "
                    f"the NVIDIA driver, was not found)")
        return f"{option}: the CUDA driver found no usable GPU ({first})"
    try:
        count = driver.get_device_count()
    except CudaSupportError as err:
        return f"{option}: the CUDA driver found no usable GPU ({err})"
    if count < 1:
        return f"{option}: the CUDA driver found no GPU"
    return None


def check_available(option: str = "--device cuda") -> None:
    """A ``ConfigError`` with ``unavailable``'s line, if there is one."""
    line = unavailable(option)
    if line:
        raise ConfigError(line)


# ---------------------------------------------------------------------- the kernels
_KERNELS: dict = {}


def kernel_for(controller, kind):
    """The CUDA kernel of ``controller``'s law on plants of ``kind`` (a ``PlantKind``),
    built once per process (numba-cuda compiles it on its first launch)."""
    key = (id(controller.law), id(kind), simulated())
    if key not in _KERNELS:
        from ..kernels import cuda_loop, cuda_math

        cuda_math.install()
        inline = None if simulated() else jit.template
        dynamics = kind.mass_matrix_and_bias
        pair = kind.pair or cuda_loop.two_plants(dynamics)
        bound = cuda_loop.bind(
            inline, law_kernel=controller.law, dynamics=dynamics,
            dynamics_pair=pair if kind.pair or inline is None else inline(pair),
            coriolis=kind.coriolis_matrix or cuda_loop.no_coriolis,
            gravity=kind.gravity or cuda_loop.no_gravity)
        _KERNELS[key] = (controller.law, kind, cuda_loop.kernel(bound, inline))
    return _KERNELS[key][2]


# ---------------------------------------------------------------------- lanes
def _leaves(bundle):
    """The arrays and scalars of a (nested) bundle, in order."""
    for value in bundle:
        if isinstance(value, tuple):
            yield from _leaves(value)
        else:
            yield value


def shape_of(args: tuple) -> tuple:
    """What runs stacked into one launch share: every array's shape and dtype (a run's
    grid length included) and the plants' headers, the law's kind, funnel use and needs
    and the record interval (the scalars a thread reads shared)."""
    plants, ctrl, _, _, _, rec, _ = args
    shapes = tuple((v.shape, v.dtype.str) if isinstance(v, np.ndarray) else type(v).__name__
                   for v in _leaves(args))
    return (shapes, tuple(plants.actual.header.tolist()), tuple(plants.nominal.header.tolist()),
            int(ctrl.kind), bool(ctrl.uses_funnel), int(ctrl.needs), int(rec.every))


def _stack(values):
    return np.ascontiguousarray(np.stack(values, axis=-1))


def stack_runs(args: list[tuple]) -> tuple:
    """The bundles of the runs ``args`` (``loop_arguments`` of each, one shape) as one set
    of bundles whose arrays have a last axis of one entry per run (``cuda_loop.lane_bundles``
    reads run b's at index b): the headers, the law's kind, funnel use and needs and the
    record interval shared, the sample period and the delay one per run (and the record's
    row, metric accumulator and metric constants, ``kernels.online``, like every array)."""
    plants = [a[0] for a in args]
    ctrl, sig, sched, carry, rec, work = (
        [a[i] for a in args] for i in range(1, 7))

    def plant(which):
        models = [getattr(p, which) for p in plants]
        return bundles.Plant(models[0].header, _stack([m.params for m in models]),
                             _stack([m.ws for m in models]))

    def fields(items, cls):
        return cls(*(_stack([getattr(x, f) for x in items]) for f in cls._fields))

    first = ctrl[0]
    law = bundles.Law(first.kind, _stack([c.gains for c in ctrl]), first.uses_funnel,
                      first.needs)
    schedule = bundles.Schedule(
        _stack([s.t for s in sched]), _stack([s.flags for s in sched]),
        np.array([s.sample_period for s in sched], np.float64),
        _stack([s.noise for s in sched]), _stack([s.quantization for s in sched]),
        np.array([s.delay for s in sched], np.int64), _stack([s.tau_limit for s in sched]))
    trig = tuple(_stack([w.trig[i] for w in work]) for i in range(len(work[0].trig)))
    workspace = type(work[0])(**{f: (trig if f == "trig" else
                                     _stack([getattr(w, f) for w in work]))
                                 for f in work[0]._fields})
    return (bundles.Plants(plant("actual"), plant("nominal")), law,
            fields(sig, bundles.Signals), schedule, fields(carry, bundles.Carry),
            bundles.Record(_stack([r.rows for r in rec]), rec[0].every,
                           _stack([r.row for r in rec]), _stack([r.metrics for r in rec]),
                           _stack([r.constants for r in rec])), workspace)


def _device(bundle, to_device):
    """``bundle`` with every array copied by ``to_device`` (nested tuples kept)."""
    out = [_device(v, to_device) if isinstance(v, tuple)
           else (to_device(v) if isinstance(v, np.ndarray) else v) for v in bundle]
    return type(bundle)(*out) if hasattr(bundle, "_fields") else tuple(out)


def launch(kern, stacked: tuple, steps: np.ndarray) -> tuple[np.ndarray, ...]:
    """Every run of ``stacked`` (``stack_runs``) to its end in one launch of ``kern``:
    (y, counters, fcarry, rows, metrics) of every run, back on the host."""
    from numba import cuda

    *_, carry, rec, _ = stacked
    lanes = steps.size
    blocks = -(-lanes // THREADS)
    k_end = np.int64(int(steps.max()))
    if simulated():                      # the simulator runs on the host arrays themselves
        kern[blocks, THREADS](*stacked, steps, np.int64(0), k_end)
        return carry.y, carry.counters, carry.fcarry, rec.rows, rec.metrics
    on_device = [_device(b, cuda.to_device) for b in stacked]
    kern[blocks, THREADS](*on_device, cuda.to_device(steps), np.int64(0), k_end)
    cuda.synchronize()
    dcarry, drec = on_device[4], on_device[5]
    return (dcarry.y.copy_to_host(), dcarry.counters.copy_to_host(),
            dcarry.fcarry.copy_to_host(), drec.rows.copy_to_host(),
            drec.metrics.copy_to_host())


def run_bytes(args: tuple) -> int:
    """The device memory one run takes: its arrays (``loop_arguments``; the record most)."""
    return sum(v.nbytes for v in _leaves(args) if isinstance(v, np.ndarray))


def launch_fit(per_run: int, launch_size: int = DEFAULT_LAUNCH) -> int:
    """How many runs of ``per_run`` bytes go to the device in one launch: at most
    ``launch_size``, and no more than half the GPU's free memory holds."""
    if simulated():
        return launch_size
    from numba import cuda

    free, _ = cuda.current_context().get_memory_info()
    return max(1, min(launch_size, int(0.5 * free // max(per_run, 1))))


# ---------------------------------------------------------------------- the entry
def refusal(scenario, inputs: KernelInputs) -> str | None:
    """Why a run cannot go to the device (one line), or None: a MuJoCo plant, a Python law."""
    if scenario.plant.engine == "mujoco":
        return "--device cuda: MuJoCo is the plant (the CUDA kernel integrates the compiled arm)"
    c = inputs.controller
    if not c.compiled:
        return (f"--device cuda: '{c.name}' is a Python law (the CUDA kernel runs compiled "
                f"laws)")
    return None


def simulate_many_cuda(scenarios, controller=None, *, record_every: int | None = None,
                       launch_size: int = DEFAULT_LAUNCH, on_compile=None) -> list:
    """Simulate every scenario of ``scenarios`` with ``controller`` (default: each one's
    own; a list gives one per scenario) as CUDA threads, one thread per run, at most
    ``launch_size`` runs a launch (fewer where half the GPU's free memory holds fewer:
    ``launch_fit``); one ``SimulationResult`` per scenario, in order, as
    ``simulate`` returns it (the launch's wall time shared among its runs). A run the device
    cannot take (``refusal``) is a ``ConfigError`` naming why, before anything runs."""
    check_available()
    scenarios = list(scenarios)
    laws = (list(controller) if isinstance(controller, list | tuple)
            else [controller] * len(scenarios))
    if len(laws) != len(scenarios):
        raise ConfigError(f"simulate_many_cuda: {len(scenarios)} scenarios, "
                          f"{len(laws)} controllers")
    groups: dict = {}
    for i, (scenario, law) in enumerate(zip(scenarios, laws, strict=True)):
        every = record_every or scenario.sim.record_every
        inputs = inputs_for(scenario, law, record_every=every)
        line = refusal(scenario, inputs)
        if line:
            raise ConfigError(line)
        args = loop_arguments(inputs, 0)
        key = (id(inputs.controller.law), inputs.controller.name, shape_of(args))
        groups.setdefault(key, []).append((i, inputs, args))
    results: list = [None] * len(scenarios)
    for members in groups.values():
        i0, first, _ = members[0]
        if unchecked(first.controller):
            # a user's compiled law: its first run on the CPU, bounds-checked (a bad index
            # is one line naming the law, not a fault on the device)
            run(scenarios[i0], inputs_for(scenarios[i0], laws[i0],
                                          record_every=first.every), on_compile=on_compile)
        kern = kernel_for(first.controller, kind_of(first.actual))
        size = launch_fit(run_bytes(members[0][2]), launch_size)
        for start in range(0, len(members), size):
            part = members[start:start + size]
            stacked = stack_runs([args for _, _, args in part])
            steps = np.array([x.grid.size - 1 for _, x, _ in part], np.int64)
            began = time.perf_counter()
            y, counters, fcarry, rows, acc = launch(kern, stacked, steps)
            share = (time.perf_counter() - began) / len(part)
            every = stacked[5].every
            for b, (i, inputs, _) in enumerate(part):
                carry = bundles.Carry(y[..., b].copy(), None, counters[..., b].copy(),
                                      fcarry[..., b].copy())
                record = bundles.Record(rows[..., b].copy(), every, None, acc[..., b].copy(),
                                        None)
                results[i] = result_of(scenarios[i], inputs, carry, record, share, loop="cuda")
    return results
