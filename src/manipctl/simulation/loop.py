"""One closed loop: a scenario's prepared inputs through the engine's compiled loop (or,
for a plain Python law, the same loop's source interpreted), wrapped in a
``SimulationResult``.

``run(scenario, inputs)`` runs inputs prepared once (``inputs.inputs_for``: the law
resolved, the plants built, the budget checked); ``simulation.runs.simulate`` prepares and
calls it. A first compilation is announced through the caller's ``on_compile``
(``engine.first_call``).

Layer: simulation (imports ``engine``, ``controllers``, ``plants``, ``result``, ``scenario``,
``errors`` and ``kernels``). Used by ``simulation``'s other drivers and the layers above.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import numba
import numpy as np

from .. import engine
from ..controllers import BUILTIN
from ..errors import ConfigError, ManipctlError
from ..kernels import bundles, funnel, online, signals
from ..kernels import loop as kloop
from ..kernels import step as kstep
from ..plants.kinds import kind_of
from ..result import SimulationResult
from ..scenario import Scenario
from . import bounds as lawcheck
from .inputs import KernelInputs, inputs_for

STATUS = {kstep.OK: "ok", kstep.LEFT_FUNNEL: "left_funnel", kstep.DIVERGED: "diverged"}


def new_carry(y0: np.ndarray, n: int, k: int) -> bundles.Carry:
    """A fresh ``Carry`` for a run starting at y0 (k law signals): what the kernel keeps
    from one call to the next."""
    carry = bundles.Carry(y=y0.copy(), held=np.zeros((kstep.H_SIGNALS + k, n)),
                          counters=np.zeros(kstep.N_COUNTERS, dtype=np.int64),
                          fcarry=np.full(kstep.N_FCARRY, np.nan))
    carry.counters[kstep.C_FIRST_STEP] = -1
    carry.counters[kstep.C_EVENT_STEP] = -1
    return carry


def new_workspace(inputs: KernelInputs) -> kloop.Work:
    """The loop's work buffers for ``inputs`` (``kernels.loop.workspace``)."""
    ctrl, sig = inputs.controller, inputs.signals
    work = kloop.workspace(inputs.actual.dof, inputs.state_size, len(ctrl.signals),
                           ctrl.scratch, (sig["reference"], sig["disturbance"],
                                          sig["effectiveness"], sig["additive"]),
                           inputs.regressor_columns)
    return blank_undeclared(work, ctrl)


def blank_undeclared(work: kloop.Work, ctrl) -> kloop.Work:
    """NaN in the nominal terms the loop computes only for a law that needs them, for a
    law that does not: one that reads them anyway (``plugins.undeclared_needs`` misses a
    read it cannot see) diverges at once instead of reading zeros."""
    if "coriolis" not in ctrl.needs:
        work.mat[kloop.M_C0] = np.nan
    if "gravity" not in ctrl.needs:
        work.vec[kloop.V_G0] = np.nan
    return work


# ---------------------------------------------------------------------- plant routines
def _dynamics(plant, q, v, h, b):
    kind_of(plant).mass_matrix_and_bias(plant, q, v, h, b)


def _coriolis(plant, q, v, out):
    kind_of(plant).coriolis_matrix(plant, q, v, out)


def _gravity(plant, q, out):
    kind_of(plant).gravity(plant, q, out)


def _pair(a, b, q, v, ha, ba, hb, bb):
    _dynamics(a, q, v, ha, ba)
    _dynamics(b, q, v, hb, bb)


#: the plant routines from Python (a bundle's own kind's compiled functions), for the
#: interpreted loop and a law's trial call: no engine involved
PLANT_OPS = {"dynamics": _dynamics, "dynamics_pair": _pair, "coriolis": _coriolis,
             "gravity": _gravity}


def law_arguments(inputs: KernelInputs, work: kloop.Work, t: float = 0.0,
                  y: np.ndarray | None = None) -> tuple:
    """The arguments the loop passes the law (``loop.law_bundles``), at the initial state
    (or at time ``t`` and state ``y``): the reference, funnel and nominal terms filled in
    (for typing the law on its own, and a trial call). Copies: the run's own buffers are
    left as they were."""
    n = inputs.actual.dof
    y = (inputs.y0 if y is None else y).copy()
    work = kloop.Work(*(a.copy() if isinstance(a, np.ndarray) else a for a in work))
    vec, mat = work.vec, work.mat
    signals.value_and_derivatives(inputs.signals["reference"], t, t, vec[kloop.V_QR],
                                  vec[kloop.V_VR], vec[kloop.V_AR])
    funnel.rho_and_rate(inputs.funnel, t, vec[kloop.V_RHO], vec[kloop.V_DRHO])
    nominal = inputs.nominal.bundle()
    q, v = y[:n], y[n:2 * n]
    _dynamics(nominal, q, v, mat[kloop.M_H0], vec[kloop.V_B0])
    if "coriolis" in inputs.controller.needs:           # as the loop does (else NaN)
        _coriolis(nominal, q, v, mat[kloop.M_C0])
    if "gravity" in inputs.controller.needs:
        _gravity(nominal, q, vec[kloop.V_G0])
    inp, out, scratch = kloop.law_bundles.py_func(t, q, v, vec[kloop.V_TAU], work, nominal)
    return inputs.gains, inp, y[2 * n:], out, scratch


def python_loop(law):
    """``kernels.loop.advance`` run by the interpreter for the Python law ``law``: the
    template bound to plain Python functions (the law; the plant kinds' compiled routines,
    callable from Python). The same source as the compiled loop, hence the same closed
    loop. An exception in the law is one line naming its file, line and time."""
    return bind_python(law).advance


def bind_python(law):
    """The loop template bound to the Python law ``law`` (``python_loop``)."""
    def call_law(kind, g, inp, s, out, work):
        try:
            law.law(g, inp, s, out, work)
        except Exception as err:  # noqa: BLE001 - the user's code: any failure is one line
            raise raised_line(err, law, f"at t = {inp.t:.6g} s") from err

    return kloop.bind(None, law=call_law, law_routine=call_law, **PLANT_OPS)


# ---------------------------------------------------------------------- running
def run(scenario: Scenario, inputs: KernelInputs, *,
        progress: Callable[[float], None] | None = None, chunks: int = 40,
        on_compile: engine.OnCompile | None = None) -> SimulationResult:
    """Run the prepared ``inputs`` of ``scenario`` (``inputs_for``) through the compiled
    loop of their law's engine, or the interpreted loop of a Python law."""
    ctrl = inputs.controller
    n_steps = inputs.grid.size - 1
    _, _, _, _, carry, record, work = buffers = loop_arguments(inputs, 0)

    checking = ctrl.compiled and lawcheck.unchecked(ctrl)
    if ctrl.compiled:
        eng = engine.for_controller(ctrl, inputs.actual)
        bound = []

        def advance(k0, k1):
            if not bound:              # the law's address: its entry is compiled by now
                own = eng.kind_of(ctrl)  # loaded (checked on disk) for the runs after
                bound.extend(inputs.bundles(lawcheck.checked_address(ctrl) if checking
                                            else own))
            eng.run(*bound, *buffers[4:], k0, k1)

        engine.first_call(eng, lambda: advance(np.int64(0), np.int64(0)),  # loads or compiles
                          law=ctrl, law_args=lambda: law_arguments(inputs, work),
                          on_compile=on_compile)
    else:
        plants_b, ctrl_b, sig_b, sched_b = inputs.bundles(0)
        loop = python_loop(ctrl)
        # the law tried on the initial state, which compiles the kernels it calls from
        # Python (announced the first time on this machine)
        engine.first_call(engine.InterpretedLoop(),
                          lambda: engine.check_law(ctrl, law_arguments(inputs, work)),
                          on_compile=on_compile)

        def advance(k0, k1):
            # numpy's warnings off, as the compiled loop's error model has none: a NaN or
            # inf is reported as the run's divergence
            with np.errstate(all="ignore"):
                loop(plants_b, ctrl_b, sig_b, sched_b, carry, record, work, k0, k1)

    bounds = np.linspace(0, n_steps, (chunks if progress else 1) + 1).astype(np.int64)
    from .interrupt import interruptible  # its handlers compiled once, then cached

    stoppable = interruptible if ctrl.compiled else contextlib.nullcontext
    start = time.perf_counter()
    for k0, k1 in zip(bounds[:-1], bounds[1:], strict=True):
        try:
            with stoppable():               # Ctrl-C stops a compiled call within a second
                advance(np.int64(k0), np.int64(k1))
        except Exception as err:
            line = (out_of_bounds(err, ctrl, inputs, carry, work) if checking else None
                    ) or _raised(err, ctrl, inputs, carry)
            if line is None:
                raise
            raise line from err
        if progress:
            progress(float(k1) / n_steps)
        if carry.counters[kstep.C_STATUS] != kstep.OK:
            break
    wall = time.perf_counter() - start
    if checking:
        lawcheck.passed(ctrl)
    return result_of(scenario, inputs, carry, record, wall)


def out_of_bounds(err: Exception, ctrl, inputs: KernelInputs, carry,
                  work: kloop.Work) -> ConfigError | None:
    """The one line for numba's bounds check failing in a user's law (its checked first
    run, ``bounds``): the step's time, and, where the law's Python source fails as well on
    the step's state (at its start, middle or end), the file, line, statement and index."""
    if not lawcheck.is_bounds_error(err):
        return None
    k = int(carry.counters[kstep.C_STEP])
    t = float(inputs.grid[k])
    h = float(inputs.grid[min(k + 1, inputs.grid.size - 1)]) - t
    when = f"in the step from t = {t:.6g} s"
    for at in (t, t + 0.5 * h, t + h):
        args = law_arguments(inputs, work, at, carry.y)
        try:
            with np.errstate(all="ignore"):
                ctrl.law.py_func(*args)
        except IndexError as replayed:
            place, statement = lawcheck.statement(replayed, ctrl)
            return ConfigError(f"{place}: the law '{ctrl.name}' indexes out of bounds {when} "
                               f"(at t = {at:.6g} s): {statement}: IndexError: {replayed}")
        except Exception:  # noqa: BLE001 - another failure of the replay: not this one
            break
    return ConfigError(f"{engine.where(err, ctrl)}: the law '{ctrl.name}' indexes an array "
                       f"out of bounds {when} (numba's bounds check: {err})")


def raised_line(err: Exception, law, when: str) -> ConfigError:
    """The one line for an exception ``err`` raised in a user's law (compiled or Python):
    its file and line (the user's file, never the cache's copy), ``when`` and the error."""
    return ConfigError(f"{engine.where(err, law)}: the law '{law.name}' raised {when}: "
                       f"{type(err).__name__}: {err}")


def compiled_raise(err: Exception, law) -> bool:
    """Whether ``err``, out of compiled code, was raised in the user's compiled law ``law``
    (not manipctl's own code, which raises nothing a user should read as theirs)."""
    return (law.compiled and not isinstance(err, ManipctlError)
            and not any(c is law for c in BUILTIN))


def _raised(err: Exception, ctrl, inputs: KernelInputs, carry) -> ConfigError | None:
    """The one line a run says when its loop raised in a user's compiled law: the step's
    time (the loop keeps the step it takes in the carry). None for anything else
    (manipctl's own code; a Python law, whose line is made already)."""
    if not compiled_raise(err, ctrl):
        return None
    t = float(inputs.grid[int(carry.counters[kstep.C_STEP])])
    return raised_line(err, ctrl, f"in the step from t = {t:.6g} s")


def loop_arguments(inputs: KernelInputs, address: int) -> tuple:
    """The compiled loop's arguments for a run of ``inputs`` but the step range: the fixed
    bundles (the law at ``address``: ``Engine.kind_of``), and a fresh carry, record and
    workspace."""
    ctrl = inputs.controller
    every = inputs.every
    n, k = inputs.actual.dof, len(ctrl.signals)
    n_steps = inputs.grid.size - 1
    n_rec = (n_steps + every - 1) // every
    width = kloop.record_layout(n, k, inputs.state_size)[2]
    rows = np.empty((max(n_rec, 1), width))      # the kernel writes every row kept
    return (*inputs.bundles(address), new_carry(inputs.y0, n, k),
            new_record(inputs, rows), new_workspace(inputs))


def new_record(inputs: KernelInputs, rows: np.ndarray) -> bundles.Record:
    """A fresh ``Record`` for a run of ``inputs`` into ``rows``: the step's row, and the
    metrics, blank."""
    return bundles.Record(rows, np.int64(inputs.every), np.zeros(rows.shape[1]),
                          online.blank(inputs.actual.dof), inputs.metric_constants)


def loop_parts(scenarios, laws) -> list:
    """(Part, signature of its first call, or None for a law's entry, which has its own)
    of what runs of the compiled ``laws`` (names or ``Controller`` records) on each of
    ``scenarios`` need: the loop of each arm's plant kind and each law's entry (what
    ``batch.compile_all`` compiles side by side)."""
    parts = []
    for scenario in scenarios:
        resolved = [scenario.configured(c) if isinstance(c, str) else c for c in laws]
        compiled = [c.controller if hasattr(c, "controller") else c for c in resolved]
        compiled = [c for c in compiled if c.compiled]
        if not compiled:
            continue
        inputs = inputs_for(scenario, compiled[0], record=False)
        for law in compiled:
            law_part, loop = engine.for_controller(law, inputs.actual).parts
            parts.append((law_part, None))
        args = (*loop_arguments(inputs, 0), np.int64(0), np.int64(0))
        parts.append((loop, tuple(numba.typeof(a) for a in args)))
    return parts


def result_of(scenario, inputs: KernelInputs, carry, record: bundles.Record, wall: float,
              loop: str | None = None) -> SimulationResult:
    """The ``SimulationResult`` of a run from what its loop left: the ``Carry`` (status,
    events, final state) and the ``Record`` (its rows and metrics); ``loop`` names the
    loop (default: compiled or python, by the law)."""
    rows = record.rows
    counters, fcarry = carry.counters, carry.fcarry
    ctrl = inputs.controller
    n = inputs.actual.dof
    n_steps = inputs.grid.size - 1
    every = inputs.every
    signals_at, state_at, _ = kloop.record_layout(n, len(ctrl.signals), inputs.state_size)
    code = int(counters[kstep.C_STATUS])
    done = n_steps if code == kstep.OK else int(counters[kstep.C_EVENT_STEP])
    kept = (done + every - 1) // every
    rec = rows[:kept]
    t = inputs.grid[:-1][::every][:kept]

    def block(i):
        return rec[:, i * n:(i + 1) * n]

    def event(step_key, joint_key, x1_key, rho_key):
        step = int(counters[step_key])
        if step < 0:
            return None
        joint = int(counters[joint_key])
        return {"time": float(inputs.grid[step]),
                "step": step, "joint": joint + 1 if joint >= 0 else None,
                "x1": _num(fcarry[x1_key]), "rho": _num(fcarry[rho_key])}

    first = event(kstep.C_FIRST_STEP, kstep.C_FIRST_JOINT, kstep.F_FIRST_X1,
                  kstep.F_FIRST_RHO)
    if code != kstep.OK:
        status = STATUS[code]
        stop = event(kstep.C_EVENT_STEP, kstep.C_EVENT_JOINT, kstep.F_EVENT_X1,
                     kstep.F_EVENT_RHO)
    elif first is not None:             # a law defined outside the funnel ran on
        status, stop = "left_funnel", None
    else:
        status, stop = "ok", None
    law_signals = {name: rec[:, signals_at + i * n:signals_at + (i + 1) * n]
                   for i, name in enumerate(ctrl.signals)}
    return SimulationResult(
        scenario=scenario, law=ctrl, gains=inputs.law.gains, status=status,
        t=t, q=block(kloop.R_Q), dq=block(kloop.R_DQ), q_ref=block(kloop.R_QD),
        dq_ref=block(kloop.R_DQD), tau=block(kloop.R_TAU), w=block(kloop.R_W),
        rho=block(kloop.R_RHO), law_signals=law_signals, state=rec[:, state_at:],
        # a diverged run's state is that after the step that blew up; one stopped at the
        # funnel, that of the step's start (the step was not taken)
        final_state=carry.y.copy(),
        final_time=float(inputs.grid[done + 1 if code == kstep.DIVERGED else done]),
        event=(first if status == "left_funnel" and stop is None else stop),
        stopped_at=stop, first_violation=first,
        steps=n_steps, steps_done=done, dt=float(np.max(np.diff(inputs.grid))),
        online=online.decode(record.metrics, n, inputs.grid),
        wall_time=wall, loop=loop or ("compiled" if ctrl.compiled else "python"),
        models=(inputs.actual, inputs.nominal))


def _num(x: float):
    return None if not np.isfinite(x) else float(x)
