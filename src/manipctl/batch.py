"""The lock-step batch engine: many closed loops of one shape, advanced together with SIMD.

A Monte Carlo study, a sweep or a sampling study runs hundreds of closed loops that differ
only in their numbers (plant parameters, gains, signals, initial state, grid). One run is a
latency chain that SIMD cannot shorten (the law's log -> exp -> ... -> log -> exp per RK4
stage, two joints wide), but B runs side by side are B independent chains: the batch engine
advances them in lock-step, structure of arrays with the run innermost (the SIMD axis), so
that each vector instruction serves 4 or 8 runs (``kernels.batch_loop``).

``simulate_many(scenarios, controller)`` is the entry: it groups the runs by shape (law,
plant kind and joint count, continuous or sampled-data control, record interval), runs each
group in batches of ``lanes`` runs and returns one ``SimulationResult`` per scenario, as
``simulate`` would (status, event, first violation, record, metrics). A Python law, which
has no compiled loop, runs through ``simulate``.

The engine of a (law, plant kind, joint count) is a module generated here, like
``manipctl.engine``'s, and compiled once on first use (announced through
``simulation.on_compile``, cached on disk): the law's and the plant's kernels, rebuilt with
``kernels.vmath`` for their exp, log, sin, cos and arctan (``vector_math``), the template
``kernels.loop`` bound to them, and ``kernels.batch_loop`` around it, with the joint count
and the law's sizes written in as constants (the lane views' literal shapes).

Accuracy: vmath is within 1 ulp of glibc, so a lane is the run ``simulate`` computes up to
rounding: over the paper's 10 s, q within 1e-11 rad and the metrics within 1e-9 relative
(tests/test_batch.py). A lane's bits depend only on its own run (not on the batch, its
position or its size), so a run replayed alone through the batch engine reproduces its
batch's result bit for bit on the same machine (FMA contraction is part of the bits: across
machines the bound above holds instead).
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
import types
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numba
import numpy as np
from numba.core.registry import CPUDispatcher

from . import engine, simulation
from .errors import ConfigError
from .kernels import batch_loop as kbatch
from .kernels import bundles, signals, vmath
from .kernels import loop as kloop
from .kernels.signals import CHANNEL, KIND

#: the batch of a study when the command line does not say (measured: benchmarks/
#: bench_montecarlo.py; 16 to 64 lanes run alike, 128 spill the L1 cache)
DEFAULT_LANES = 32
#: lanes are padded to a multiple of this (the widest vector: 8 doubles in a zmm register),
#: so that no lane runs in a vectorized loop's scalar remainder
PAD = 8
#: the vector width the batch entry is compiled for: 8 doubles (zmm) where the CPU has
#: AVX-512 (1.45x LLVM's own choice of 4 on the development machine), 0 leaves it to LLVM
VECTOR_WIDTH = 8
GENERATOR_VERSION = 1
#: the first compilation of a batch engine, until one has been measured here (seconds; the
#: development machine under load)
COMPILE_ESTIMATE_S = 40.0


# ---------------------------------------------------------------------- vector math
_REBUILT: dict[int, tuple] = {}
_OPTIONS = ("inline", "error_model", "fastmath", "boundscheck")


def _inlined(fn) -> bool:
    return isinstance(fn, CPUDispatcher) and fn.targetoptions.get("inline") == "always"


def _names(code: types.CodeType) -> set[str]:
    """The global and attribute names a function's code (and its nested code) uses."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def vector_math(fn):
    """``fn``, an inlined numba kernel, with its exp, log, sin, cos and arctan (``np.*``,
    ``math.*`` or imported by name) and those of every inlined kernel it calls (directly or
    through a module attribute) computed by ``kernels.vmath``: the same code, rebuilt with
    globals where those names are vmath's. A kernel without such calls is returned as it
    is; so is anything that is not an inlined kernel (a compiled routine, a closure's
    variables, ``x ** p``, other functions of libm): it keeps glibc's scalar math, correct
    but not vectorized."""
    if not _inlined(fn):
        return fn
    key = id(fn)
    if key not in _REBUILT:
        _REBUILT[key] = (fn, fn)                     # while it is being rebuilt
        py = fn.py_func
        names = _names(py.__code__)
        changed = {name: new for name in names if name in py.__globals__
                   for old in (py.__globals__[name],)
                   if (new := _substitute(old, names)) is not old}
        if changed:
            namespace = {**py.__globals__, **changed}
            rebuilt = types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__,
                                         py.__closure__)
            rebuilt.__qualname__, rebuilt.__doc__ = py.__qualname__, py.__doc__
            options = {k: v for k, v in fn.targetoptions.items() if k in _OPTIONS}
            _REBUILT[key] = (fn, numba.njit(**options)(rebuilt))
    return _REBUILT[key][1]


def _substitute(value, names):
    if isinstance(value, ModuleType):
        if id(value) in vmath.MODULES:
            return vmath.MODULES[id(value)]
        replaced = {name: vector_math(getattr(value, name)) for name in names
                    if _inlined(getattr(value, name, None))}
        replaced = {k: v for k, v in replaced.items() if v is not getattr(value, k)}
        if not replaced:
            return value
        stand_in = ModuleType(value.__name__)
        stand_in.__dict__.update({**vars(value), **replaced})
        return stand_in
    try:
        if value in vmath.SUBSTITUTES:
            return vmath.SUBSTITUTES[value]
    except TypeError:                                # unhashable
        return value
    return vector_math(value)


# ---------------------------------------------------------------------- the engines
def _shape_constants(controller, n: int, sampled: bool) -> dict:
    return {"N": n, "M": controller.state_size(n), "K": len(controller.signals),
            "S": max(controller.scratch, 1), "NG": len(controller.gains.layout()),
            "USES_FUNNEL": bool(controller.uses_funnel), "NEEDS": controller.needs_bits,
            "SAMPLED": sampled}


def generate(controller, kind, n: int, sampled: bool, title: str) -> str:
    """The source of the batch engine module of ``controller`` on plants of ``kind``
    (a ``PlantKind``) with ``n`` joints, for continuous or sampled-data control.

    The operations the law and the mode never call are bound to stand-ins that do nothing
    (``batch_loop.no_*``): their code is never compiled. Continuous control evaluates the
    law in every stage (inlined: the vectorized loop), sampled-data control once per sample
    (``law_routine``: compiled once and called, one lane at a time)."""
    constants = ", ".join(f"{k}={v!r}" for k, v in
                          _shape_constants(controller, n, sampled).items())
    needs = controller.needs_bits
    kernels = {"law": controller.law, "mass_matrix_and_bias": kind.mass_matrix_and_bias}
    if kind.pair is not None:
        kernels["pair"] = kind.pair
    if needs & bundles.NEEDS_CORIOLIS:
        kernels["coriolis_matrix"] = kind.coriolis_matrix
    if needs & bundles.NEEDS_GRAVITY:
        kernels["gravity"] = kind.gravity
    lines = [f'"""manipctl batch engine (generated by manipctl.batch; do not edit): {title}."""',
             "from manipctl import batch as _batch",
             "from manipctl.controllers import plugins as _plugins",
             "from manipctl.kernels import batch_loop as _batch_loop",
             "from manipctl.kernels import loop as _loop",
             "from manipctl.kernels.jit import (batch_entry, batch_routine, kernel, routine,",
             "                                  template)", ""]
    lines += [engine._import_line(f"_{what}_source", fn) for what, fn in kernels.items()]
    lines += [""] + [f"_{what} = _batch.vector_math(_{what}_source)" for what in kernels]
    if kind.pair is not None:
        pair = ["    _pair(a, b, q, v, ha, ba, hb, bb)"]
    else:
        pair = ["    _mass_matrix_and_bias(a, q, v, ha, ba)",
                "    _mass_matrix_and_bias(b, q, v, hb, bb)"]
    lines += ["", "", "@kernel", "def law(kind, g, inp, s, out, work):",
              "    _law(g, inp, s, out, work)", "", "",
              "@routine", "def law_routine(kind, g, inp, s, out, work):",
              "    law(kind, g, inp, s, out, work)", "", "",
              "@kernel", "def dynamics_pair(a, b, q, v, ha, ba, hb, bb):", *pair, "", ""]
    ops = {"law": "_batch_loop.no_law" if sampled else "law",
           "law_routine": "law_routine" if sampled else "_batch_loop.no_law",
           "dynamics": "_mass_matrix_and_bias" if sampled else "_batch_loop.no_dynamics",
           "dynamics_pair": "_batch_loop.no_pair" if sampled else "dynamics_pair",
           "coriolis": ("_coriolis_matrix" if needs & bundles.NEEDS_CORIOLIS
                        else "_batch_loop.no_coriolis"),
           "gravity": "_gravity" if needs & bundles.NEEDS_GRAVITY else "_batch_loop.no_gravity"}
    lines += ["_run = _loop.bind(template, " + ", ".join(f"{k}={v}" for k, v in ops.items())
              + ")",
              "_lanes = _batch_loop.bind_lanes(template, stage=_run.stage, record=_run.record,",
              f"                                sample=_run.sample, {constants})",
              "_stage_lanes, _record_lanes, _sample_lanes = (_lanes.stage_lanes, "
              "_lanes.record_lanes,",
              "                                              _lanes.sample_lanes)",
              "", "",
              "@batch_routine",
              "def stage_lanes(plants, ctrl, sched, carry, work, k, st, check_funnel):",
              "    return _stage_lanes(plants, ctrl, sched, carry, work, k, st, check_funnel)",
              "", "",
              "@batch_routine",
              "def record_lanes(plants, sched, carry, rec, work, k):",
              "    _record_lanes(plants, sched, carry, rec, work, k)",
              "", ""]
    if sampled:
        lines += ["@batch_routine",
                  "def sample_lanes(plants, ctrl, sched, carry, work, k):",
                  "    _sample_lanes(plants, ctrl, sched, carry, work, k)", "", ""]
    lines += ["_advance = _batch_loop.bind_step(",
              "    template, stage_lanes=stage_lanes, record_lanes=record_lanes,",
              f"    sample_lanes={'sample_lanes' if sampled else '_batch_loop.no_law'}, "
              f"{constants}).advance",
              "", "",
              "@batch_entry",
              "def run(plants, ctrl, sig, sched, carry, rec, work, k_begin, k_end, stop_below):",
              "    return _advance(plants, ctrl, sig, sched, carry, rec, work, k_begin, k_end,",
              "                    stop_below)", ""]
    return "\n".join(lines)


@dataclass(frozen=True)
class BatchEngine(engine.Engine):
    """The batch engine of one law on one plant kind with n joints."""

    n: int = 0

    def compile_estimate(self) -> float:
        known = engine._compile_times().get("batch")
        return float(known or COMPILE_ESTIMATE_S)


_ENGINES: dict = {}


def batch_engine(controller, kind_index: int, n: int, sampled: bool = False) -> BatchEngine:
    """The batch engine of ``controller`` (a compiled law) on plants of kind ``kind_index``
    (``plants.kinds.KINDS``) with ``n`` joints, for continuous or ``sampled``-data control:
    generated and imported once per process, compiled on its first call (cached on disk
    by content)."""
    from .plants.kinds import KINDS

    kind = KINDS[kind_index]
    key = (id(controller.law), kind_index, n, sampled)
    if key not in _ENGINES:
        mode = "sampled-data" if sampled else "continuous"
        title = (f"the lock-step batch of '{controller.name}' ({kind.name}, {n} joints, "
                 f"{mode})")
        family = f"batch-{controller.name}-{kind.name}-{n}-{mode}"
        source = generate(controller, kind, n, sampled, title)
        depends = [controller.law, *(f for f in (kind.mass_matrix_and_bias, kind.gravity,
                                                 kind.coriolis_matrix, kind.pair) if f)]
        salt = f"batch {GENERATOR_VERSION}".encode() + Path(__file__).read_bytes()
        module = engine.load_module("manipctl_batch", family, source, depends, salt)
        _ENGINES[key] = BatchEngine(family, title, module, (controller,), (kind,), n)
    return _ENGINES[key]


@contextlib.contextmanager
def vector_width(doubles: int):
    """Compile inside this block with LLVM's loop vectorizer forced to ``doubles`` lanes
    (process-wide while it lasts; numba compiles under a lock). LLVM's own choice on a CPU
    with AVX-512 is 4 (prefer-vector-width=256); 8 runs 1.45x faster there. On a CPU
    without 512-bit vectors LLVM splits the wider vectors in two: still correct."""
    import llvmlite.binding as llvm

    if not doubles:
        yield
        return
    llvm.set_option("", f"-force-vector-width={doubles}")
    try:
        with _without_llvm_remarks():
            yield
    finally:
        llvm.set_option("", "-force-vector-width=0")


@contextlib.contextmanager
def _without_llvm_remarks():
    """With a forced width LLVM prints a line 'remark: ... loop not vectorized' on the
    process's stderr (file descriptor 2) for every loop that stays scalar (the scans of the
    rare events, the remainder loops): noise to a user. File descriptor 2 goes to a file
    meanwhile, Python's ``sys.stderr`` (the announcement, a progress display) keeps the
    terminal, and whatever else was written there is passed on afterwards."""
    sys.stderr.flush()
    saved = os.dup(2)
    python_stderr = sys.stderr
    on_fd2 = _fileno(python_stderr) == 2
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        if on_fd2:
            sys.stderr = open(os.dup(saved), "w", encoding=python_stderr.encoding,  # noqa: SIM115
                              errors="backslashreplace", buffering=1)
        try:
            yield
        finally:
            if on_fd2:
                sys.stderr.close()
                sys.stderr = python_stderr
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            rest = [line for line in sink.read().decode(errors="replace").splitlines(True)
                    if not line.startswith("remark: ")]
            if rest:
                sys.stderr.write("".join(rest))
                sys.stderr.flush()


def _fileno(stream) -> int:
    try:
        return stream.fileno()
    except (AttributeError, OSError, ValueError):
        return -1


def _first_call(eng: BatchEngine, call) -> None:
    """Call ``call`` (a batch of zero steps): loads the engine's code from disk, or compiles
    it (announced, timed, with the forced vector width)."""
    from numba.core.errors import NumbaError

    fresh = eng.needs_compiling()
    start = time.perf_counter()
    try:
        with (simulation.on_compile(eng) if fresh else contextlib.nullcontext()), \
                vector_width(VECTOR_WIDTH if fresh else 0):
            call()
    except NumbaError as err:
        raise engine.CompileError(engine.compile_reason(err, eng.controllers[0])) from err
    if fresh:
        eng.record_compile_time(time.perf_counter() - start)


# ---------------------------------------------------------------------- a batch
TABLES = ("reference", "disturbance", "effectiveness", "additive")


def shape_key(inputs: simulation.KernelInputs, every: int) -> tuple:
    """Runs with equal keys run in one batch: the law, the plants' kinds and sizes (their
    headers), sampled-data or continuous control, the record interval, and the structure of
    the signals (each term's channel and kind, the funnel's kind per joint); their numbers
    (parameters, gains, amplitudes, onsets, grids, initial states) are the lanes' own."""
    a, nm = inputs.actual, inputs.nominal
    structure = tuple(tuple(inputs.signals[t][:, [CHANNEL, KIND]].ravel().tolist())
                      for t in TABLES)
    return (id(inputs.controller.law), inputs.controller.name, tuple(a.header.tolist()),
            tuple(nm.header.tolist()), a.params.size, nm.params.size,
            tuple(a.workspace_shape), tuple(nm.workspace_shape), inputs.sample_period > 0.0,
            every, structure, tuple(inputs.funnel[:, 0].tolist()))


def batchable(inputs: simulation.KernelInputs) -> bool:
    """Whether the batch engine runs these inputs: a compiled law, and signals of the kinds
    its time-signal loops evaluate (a piecewise polynomial, a sampled trajectory's spline,
    is a table of its own per run: such runs go through ``simulate``)."""
    return inputs.controller.compiled and all(
        not np.isin(inputs.signals[t][:, KIND], (signals.PPOLY, signals.END)).any()
        for t in TABLES)


def _stack(columns: list[np.ndarray], dtype=np.float64) -> np.ndarray:
    """Per-lane arrays (each flattened) as the columns of a C-contiguous (rows, lanes)."""
    return np.ascontiguousarray(np.stack([np.ravel(c) for c in columns], axis=-1), dtype)


@dataclass
class Lane:
    """What a finished lane leaves: its carry (status, events, final state) and record."""

    counters: np.ndarray
    fcarry: np.ndarray
    y: np.ndarray
    rows: np.ndarray


class Batch:
    """The runs ``inputs`` (one shape) as one batch of the engine ``eng``: lane b runs
    ``inputs[runs[b]]``; the lanes beyond the runs (padding to a multiple of ``PAD``)
    repeat real runs and are discarded."""

    def __init__(self, eng: BatchEngine, inputs: Sequence[simulation.KernelInputs],
                 every: int):
        self.eng, self.inputs, self.every = eng, list(inputs), every
        first = self.inputs[0]
        c = first.controller
        self.n = n = first.actual.dof
        self.m, self.k = c.state_size(n), len(c.signals)
        self.width = kloop.record_layout(n, self.k, self.m)[2]
        lanes = -(-len(self.inputs) // PAD) * PAD
        self.runs = np.where(np.arange(lanes) < len(self.inputs), np.arange(lanes), -1)
        src = [self.inputs[b % len(self.inputs)] for b in range(lanes)]
        steps = np.array([x.grid.size - 1 for x in src])
        k_max = int(steps.max())
        self.steps = k_max

        def grid(x):                    # past its end a lane's grid goes on with its last step
            extra = x.grid[-1] + (x.grid[-1] - x.grid[-2]) * np.arange(1, k_max + 2 - x.grid.size)
            return np.concatenate([x.grid, extra])

        def noise(x):
            rows = max(y.noise.shape[0] for y in src)
            return np.concatenate([x.noise, np.zeros((rows - x.noise.shape[0], 2 * n))])

        a = {
            "params_a": _stack([x.actual.params for x in src]),
            "params_n": _stack([x.nominal.params for x in src]),
            "ws_a": np.zeros((int(np.prod(first.actual.workspace_shape)), lanes)),
            "ws_n": np.zeros((int(np.prod(first.nominal.workspace_shape)), lanes)),
            "gains": _stack([x.gains for x in src]),
            "funnel": _stack([x.funnel for x in src]),
            "t": _stack([grid(x) for x in src]),
            "steps": steps.astype(np.int64),
            "flags": _stack([np.concatenate([x.step_flags, np.zeros(k_max - x.step_flags.size)])
                             for x in src], np.int64),
            "sample_period": np.array([x.sample_period for x in src], float),
            "noise": _stack([noise(x) for x in src]),
            "quantization": _stack([x.quantization for x in src]),
            "delay": np.array([x.delay for x in src], np.int64),
            "tau_limit": _stack([x.tau_limit for x in src]),
            "y": _stack([x.y0 for x in src]),
            "held": np.zeros(((kloop.H_SIGNALS + self.k) * n, lanes)),
            "counters": np.zeros((kloop.N_COUNTERS, lanes), np.int64),
            "fcarry": np.full((kloop.N_FCARRY, lanes), np.nan),
            "rows": np.zeros((-(-k_max // every) * self.width, lanes)),
        }
        for name in TABLES:
            a[name] = _stack([x.signals[name] for x in src])
        a["counters"][kloop.C_FIRST_STEP] = -1
        a["counters"][kloop.C_EVENT_STEP] = -1
        work = kbatch.workspace(n, self.m, self.k, c.scratch,
                                [first.signals[t].shape[0] for t in TABLES], lanes)
        a.update({f"work_{f}": v for f, v in work._asdict().items() if f != "trig"})
        a.update({f"trig_{t}": v for t, v in zip(TABLES, work.trig, strict=True)})
        self.arrays = a
        self.header_a = np.array(first.actual.header)
        self.header_n = np.array(first.nominal.header)
        self.ws_shape = first.actual.workspace_shape

    @property
    def lanes(self) -> int:
        return self.runs.size

    def bundles(self) -> tuple:
        a = self.arrays
        plants = kbatch.Plants(self.header_a, a["params_a"], a["ws_a"], self.header_n,
                               a["params_n"], a["ws_n"], np.int64(self.ws_shape[0]),
                               np.int64(self.ws_shape[1]))
        sig = kbatch.Signals(*(a[t] for t in TABLES), a["funnel"])
        sched = kbatch.Schedule(a["t"], a["steps"], a["flags"], a["sample_period"], a["noise"],
                                a["quantization"], a["delay"], a["tau_limit"])
        carry = kbatch.Carry(a["y"], a["held"], a["counters"], a["fcarry"])
        rec = kbatch.Record(a["rows"], np.int64(self.every))
        work = kbatch.Work(**{f: a[f"work_{f}"] for f in kbatch.Work._fields if f != "trig"},
                           trig=tuple(a[f"trig_{t}"] for t in TABLES))
        return plants, kbatch.Law(a["gains"]), sig, sched, carry, rec, work

    def _call(self, k_begin: int, k_end: int, stop_below: int) -> int:
        return int(self.eng.run(*self.bundles(), np.int64(k_begin), np.int64(k_end),
                                np.int64(stop_below)))

    def _finished(self, k: int) -> np.ndarray:
        a = self.arrays
        return (a["counters"][kloop.C_STATUS] != kloop.OK) | (a["steps"] <= k)

    def _compact(self, keep: np.ndarray) -> None:
        """Keep the lanes ``keep`` (running, real), padded with copies of them."""
        lanes = -(-keep.size // PAD) * PAD
        sel = keep[np.arange(lanes) % keep.size]
        self.runs = np.where(np.arange(lanes) < keep.size, self.runs[sel], -1)
        self.arrays = {name: np.ascontiguousarray(v[..., sel])
                       for name, v in self.arrays.items()}

    def run(self) -> tuple[list[Lane], float]:
        """Every lane to its end: (one ``Lane`` per run, in order; the loop's wall time)."""
        _first_call(self.eng, lambda: self._call(0, 0, -1))
        out: list[Lane | None] = [None] * len(self.inputs)
        k, wall = 0, 0.0
        rows_shape = (-1, self.width)
        while True:
            stop_below = self.lanes // 2 if self.lanes > PAD else -1
            start = time.perf_counter()
            k = self._call(k, self.steps, stop_below)
            wall += time.perf_counter() - start
            done = self._finished(k)
            a = self.arrays
            for b in np.flatnonzero(done & (self.runs >= 0)):
                run = int(self.runs[b])
                if out[run] is None:
                    out[run] = Lane(a["counters"][:, b].copy(), a["fcarry"][:, b].copy(),
                                    a["y"][:, b].copy(), a["rows"][:, b].reshape(rows_shape))
            keep = np.flatnonzero(~done & (self.runs >= 0))
            if k >= self.steps or keep.size == 0:
                return out, wall
            self._compact(keep)

    def results(self, scenarios) -> list:
        """The runs' ``SimulationResult``s (``scenarios[i]`` is the scenario of run i)."""
        lanes, wall = self.run()
        signals_at, state_at, _ = kloop.record_layout(self.n, self.k, self.m)
        share = wall / len(self.inputs)
        out = []
        for scenario, inputs, lane in zip(scenarios, self.inputs, lanes, strict=True):
            carry = bundles.Carry(lane.y, None, lane.counters, lane.fcarry)
            out.append(simulation._result(scenario, inputs, carry, lane.rows, self.every,
                                          signals_at, state_at, share))
        return out


# ---------------------------------------------------------------------- the entry
def check_lanes(lanes, option: str = "--batch") -> int:
    if isinstance(lanes, bool) or not isinstance(lanes, int | np.integer) or lanes < 1:
        raise ConfigError(f"{option}: must be an integer >= 1 (got {lanes!r})")
    return int(lanes)


def simulate_many(scenarios, controller=None, *, record_every: int | None = None,
                  lanes: int = DEFAULT_LANES) -> list:
    """Simulate every scenario of ``scenarios`` with ``controller`` (default: each scenario's
    own; a list gives one per scenario) in lock-step batches of ``lanes`` runs of one shape;
    one ``SimulationResult`` per scenario, in order, as ``simulate`` would return it (the
    loop's wall time is the batch's, shared among its runs). What the batch engine does not
    run (``batchable``: Python laws, piecewise-polynomial references; the MuJoCo engine)
    goes one run at a time through ``simulate``."""
    lanes = check_lanes(lanes, "lanes")
    scenarios = list(scenarios)
    laws = (list(controller) if isinstance(controller, list | tuple)
            else [controller] * len(scenarios))
    if len(laws) != len(scenarios):
        raise ConfigError(f"simulate_many: {len(scenarios)} scenarios, {len(laws)} controllers")
    results: list = [None] * len(scenarios)
    groups: dict = {}
    for i, (scenario, law) in enumerate(zip(scenarios, laws, strict=True)):
        every = record_every or scenario.sim.record_every
        inputs = None if scenario.plant.engine == "mujoco" else simulation.prepare(scenario, law)
        if inputs is None or not batchable(inputs):
            results[i] = simulation.simulate(scenario, law, record_every=every)
            continue
        groups.setdefault(shape_key(inputs, every), (every, []))[1].append((i, inputs))
    for every, members in groups.values():
        first = members[0][1]
        eng = batch_engine(first.controller, first.actual.kind, first.actual.dof,
                           first.sample_period > 0.0)
        for start in range(0, len(members), lanes):
            part = members[start:start + lanes]
            batch = Batch(eng, [x for _, x in part], every)
            for (i, _), result in zip(part, batch.results([scenarios[i] for i, _ in part]),
                                      strict=True):
                results[i] = result
    return results


def lane_bytes(scenario, controller=None, record_every: int | None = None) -> int:
    """The memory a lane of ``scenario``'s batch takes (its record dominates), for the check
    of a batch size against the memory available."""
    inputs = simulation.prepare(scenario, controller)
    c = inputs.controller
    n = inputs.actual.dof
    width = kloop.record_layout(n, len(c.signals), c.state_size(n))[2]
    every = record_every or scenario.sim.record_every
    steps = inputs.grid.size - 1
    per_step = 2 + 2 * n + inputs.noise.shape[1]        # grid, flags, noise
    fixed = 64 * (2 * n + c.state_size(n)) + 40 * n * n + 8 * inputs.actual.params.size
    # the record twice (a compaction copies it), the grid and flags, the rest
    return int(8 * (2 * -(-steps // every) * width + steps * per_step + fixed) + 4096)


def memory_available() -> int:
    """Bytes of memory available now (MemAvailable of /proc/meminfo), or 0 if unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def check_fits(lanes: int, per_lane: int, workers: int, option: str = "--batch") -> None:
    """A one-line error when ``workers`` batches of ``lanes`` lanes would not fit in the
    memory available, naming the largest batch that would."""
    available = memory_available()
    need = lanes * per_lane * workers
    if available and need > 0.8 * available:
        fits = int(0.8 * available // (per_lane * workers))
        gib = 2.0 ** 30
        hint = f"at most {fits} fit" if fits >= 1 else "not even 1 fits (use fewer --jobs)"
        raise ConfigError(f"{option} {lanes}: {workers} worker(s) x {lanes} lanes x "
                          f"{per_lane / 2**20:.1f} MiB = {need / gib:.1f} GiB, more than the "
                          f"{available / gib:.1f} GiB of memory available; {hint}")


