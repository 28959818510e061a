"""The compiled step of N copies of the tracking task: one call advances every copy one
control period (``envs.vector.TrackingVectorEnv``).

Each copy is what ``envs.tracking.TrackingEnv`` steps: the action checked (a NaN or inf
applies nothing and ends the episode) and clipped, in the residual mode the base law
sampled on the measured state (the loop module's compiled ``policy_step``, on the copy's
own policy buffers) and added to it, the command held (one sample late with a delay), the
plant integrated over the sample period by the loop of its kind (the engine's ``run``, the
same compiled loop as the single environment's ``sampled.CompiledPlant``, called here once
per copy), then the observation, the reward and the end of the episode. The copies'
buffers are the single run's ``Carry`` and ``Work`` stacked along a first axis; a copy is
the namedtuple of the views of row i.

``step`` is a template: ``bind(jit, run=..., policy_step=...)`` rebuilds it with an
engine's loop and policy sample; ``source(loop_module, title)`` is the module that
``envs.vector`` has ``engine.load_module`` write, compile and cache: the template bound to
the loop module's compiled ``run`` and ``policy_step`` (called, not inlined: they are
compiled once per plant kind and reused).
``reward`` is the task's reward, the one definition both environments call.

Imports: numpy and ``kernels`` only. Used by ``envs.tracking``, ``envs.vector`` and the
generated vector-step modules.
"""

from collections import namedtuple

import numpy as np

from ..kernels import funnel as kfunnel
from ..kernels import signals as ksignals
from ..kernels import step as kstep
from ..kernels.bundles import Carry, Record
from ..kernels.jit import kernel, rebind
from ..kernels.loop import S_QR, S_RHO, Work

#: a status code beyond the loop's (``kernels.step``): the action was not a number
INVALID_ACTION = 3
#: the names of the status codes, as the single environment's ``info["status"]``
STATUS_NAMES = ("ok", "left_funnel", "diverged", "invalid_action")

#: what ``step`` does with a copy (its ``todo``): step it, observe it just reset, leave it
STEP, RESET, SKIP = 0, 1, 2

#: what every copy shares: the sample steps on the grid (with the horizon's appended),
#: the grid, the measurement noise rows and quantization steps, the reference and funnel
#: tables, the action bounds, the torque scale, the reward weights (w_e, w_tau), the delay
#: in samples and whether the measurement is the true state (no noise, no quantization)
Task = namedtuple("Task", ["sample_steps", "grid", "noise", "quantization", "reference",
                           "funnel", "low", "high", "scale", "weights", "delay", "exact"])


#: the base law's policy of every copy (the residual action mode): ``on``, then the
#: arguments of the compiled sample after (t, q, dq) (``Policy.step_arguments``, in the
#: order of ``engine.generate.POLICY_ARGS``), those that are a copy's own buffers stacked
#: along a first axis (``BASE_PER_COPY``)
Base = namedtuple("Base", ["on", "y", "held", "gains", "flags", "header", "params", "ws",
                           "reference", "funnel", "vec", "mat", "scratch", "slots", "ds",
                           "law_signals", "zeros", "period", "regressor"])
BASE_PER_COPY = ("y", "held", "ws", "vec", "mat", "scratch", "slots", "ds", "law_signals",
                 "regressor")


@kernel
def reward(q, qd, rho, tau, scale, w_e, w_tau):
    """r = 1 - (w_e sum_i (x1_i / rho_i)^2 + w_tau sum_i (tau_i / scale_i)^2) / n, with
    x1 = q - q_d the true error (summed in joint order)."""
    n = q.size
    ee = 0.0
    uu = 0.0
    for i in range(n):
        e = (q[i] - qd[i]) / rho[i]
        u = tau[i] / scale[i]
        ee += e * e
        uu += u * u
    return 1.0 - (w_e * ee + w_tau * uu) / n


@kernel
def observe(task, t, q, v, obs):
    """obs = [q, q', q_d, q_d', q_d'', rho, rho'] at t (the reference right of a switch)."""
    n = q.size
    for i in range(n):
        obs[i] = q[i]
        obs[n + i] = v[i]
    ksignals.value_and_derivatives(task.reference, t, t, obs[2 * n:3 * n], obs[3 * n:4 * n],
                                   obs[4 * n:5 * n])
    kfunnel.rho_and_rate(task.funnel, t, obs[5 * n:6 * n], obs[6 * n:7 * n])


@kernel
def measure(task, y, j, obs):
    """q, q' as measured at sample j into obs[:2n] (noise row j, then the encoder steps),
    or the true state where the task is exact."""
    for i in range(obs.size // 7 * 2):
        obs[i] = y[i] if task.exact else kstep.measured(y[i], task.noise[j, i],
                                                         task.quantization[i])


def _unbound(*args):
    raise RuntimeError("envs.vector_step: the template is unbound; use bind(...).step")


run = policy_step = _unbound


def bind(jit=None, **ops):
    """``step`` with ``ops`` (``run``, an engine's loop, and ``policy_step``, its policy
    sample) as its globals."""
    return rebind(globals(), ("base_sample", "step"), ("run", "policy_step"), ops, jit)


def base_sample(base, i, t, q, v, sample_step, counters, fcarry):
    """Copy i's base law sampled at t on the measured (q, q'), as ``Policy.__call__``:
    True with its command, signals and state in ``base.held[i]`` and ``base.y[i]``, or
    False where the measured error left its funnel (the run stopped there, as
    ``SampledPlant.left_funnel`` stops it)."""
    code = policy_step(t, q, v, base.y[i], base.held[i], base.gains, base.flags, base.header,
                       base.params, base.ws[i], base.reference, base.funnel, base.vec[i],
                       base.mat[i], base.scratch[i], base.slots[i], base.ds[i],
                       base.law_signals[i], base.zeros, base.period, base.regressor[i])
    if code < -1:
        raise ValueError("envs.vector: a copy's measured state is not finite")
    if code == -1:
        return True
    x1 = q[code] - base.slots[i][0, S_QR, code]
    rho = base.slots[i][0, S_RHO, code]
    kstep.first_violation(counters, fcarry, sample_step, code, x1, rho)
    kstep.event(counters, fcarry, kstep.LEFT_FUNNEL, sample_step, code, x1, rho)
    return False


def step(plants, ctrl, sig, sched, carry, work, rec, task, base, begin, end,
         actions, todo, j, ended, last, obs, rewards, terminated, truncated, times, status, tau):
    """Copies [begin, end) one step on, as ``todo`` says of each: STEP it with its
    action, observe it at t = 0 (RESET: the caller reset its buffers), or SKIP it. Per
    copy: ``j`` the next sample, ``ended`` whether its episode is over, ``last`` its last
    observation; out: ``obs``, ``rewards``, ``terminated``, ``truncated``, ``times``,
    ``status`` (codes of ``STATUS_NAMES``), ``tau`` (the torque applied over the period)."""
    n = actions.shape[1]
    grid, sample_steps = task.grid, task.sample_steps
    n_samples = sample_steps.size - 1
    w_e, w_tau = task.weights[0], task.weights[1]
    for i in range(begin, end):
        y, held, counters = carry.y[i], carry.held[i], carry.counters[i]
        rewards[i] = 0.0
        terminated[i] = False
        truncated[i] = False
        status[i] = kstep.OK
        if todo[i] == SKIP:
            for r in range(obs.shape[1]):
                obs[i, r] = last[i, r]
            continue
        if todo[i] == RESET:
            times[i] = 0.0
            for r in range(n):
                tau[i, r] = 0.0
            measure(task, y, 0, obs[i])
            observe(task, 0.0, obs[i, :n], obs[i, n:2 * n], obs[i])
            for r in range(obs.shape[1]):
                last[i, r] = obs[i, r]
            continue
        a = actions[i]
        finite = True
        for r in range(n):
            if not np.isfinite(a[r]):
                finite = False
        jj = j[i]
        if not finite:
            # nothing applied: the episode ends on the last observation
            ended[i] = True
            rewards[i] = -1.0
            terminated[i] = True
            status[i] = INVALID_ACTION
            times[i] = grid[sample_steps[jj]]
            for r in range(n):
                tau[i, r] = held[kstep.H_APPLIED, r]
            for r in range(obs.shape[1]):
                obs[i, r] = last[i, r]
            continue
        fcarry = carry.fcarry[i]
        inside = True
        if base.on:             # the residual mode: the base law's sample first
            inside = base_sample(base, i, grid[sample_steps[jj]], last[i, :n],
                                 last[i, n:2 * n], sample_steps[jj], counters, fcarry)
        if inside:
            hold(task, base, i, a, held)
            wk = work
            run(plants, ctrl, sig, sched, Carry(y, held, counters, fcarry),
                Record(rec.rows[i], rec.every, rec.row[i], rec.metrics[i], rec.constants),
                Work(wk.stages[i], wk.yt[i], wk.slots[i], wk.vec[i], wk.mat[i],
                     wk.scratch[i], wk.ds[i], wk.law_signals[i],
                     (wk.trig[0][i], wk.trig[1][i], wk.trig[2][i], wk.trig[3][i]),
                     wk.y[i]),
                sample_steps[jj], sample_steps[jj + 1])
        jj += 1
        j[i] = jj
        code = counters[kstep.C_STATUS]
        status[i] = code
        done = code != kstep.OK
        terminated[i] = done
        truncated[i] = not done and jj >= n_samples
        t = grid[counters[kstep.C_EVENT_STEP]] if done else grid[sample_steps[jj]]
        times[i] = t
        for r in range(n):
            tau[i, r] = held[kstep.H_APPLIED, r]
        o = obs[i]
        if done or jj >= n_samples:
            ended[i] = True
            measure_true(y, o)
        else:
            measure(task, y, jj, o)
        observe(task, t, o[:n], o[n:2 * n], o)
        if done:
            rewards[i] = -1.0
        else:
            rewards[i] = reward(y[:n], o[2 * n:3 * n], o[5 * n:6 * n], tau[i], task.scale,
                                w_e, w_tau)
        for r in range(obs.shape[1]):
            last[i, r] = o[r]


@kernel
def hold(task, base, i, a, held):
    """The clipped action (plus the base law's command in the residual mode) held from
    this sample on, one sample late with a delay (``SampledPlant.hold``; the law's
    signals and state, which only the record shows, stay in the copy's policy buffers:
    the vector environment keeps no record)."""
    n = a.size
    for r in range(n):
        cmd = min(max(a[r], task.low[r]), task.high[r])
        if base.on:
            cmd = base.held[i][kstep.H_APPLIED, r] + cmd
        if task.delay > 0:
            held[kstep.H_APPLIED, r] = held[kstep.H_PENDING, r]
            held[kstep.H_PENDING, r] = cmd
        else:
            held[kstep.H_APPLIED, r] = cmd


@kernel
def measure_true(y, obs):
    """The true q, q' into obs[:2n] (the last observation of an episode)."""
    for i in range(obs.size // 7 * 2):
        obs[i] = y[i]


def source(loop_module: str, title: str) -> str:
    """The generated module: ``step`` bound to the compiled ``run`` of the loop module
    named ``loop_module``, compiled without reference counting (it allocates nothing)
    and releasing the GIL, cached on disk."""
    return "\n".join([
        f'"""manipctl vector step (generated by manipctl.envs; do not edit): {title}."""',
        "from numba import njit",
        "from manipctl.envs import vector_step as _vector_step",
        "from manipctl.kernels.jit import template",
        f"from {loop_module} import policy_step as _policy_step",
        f"from {loop_module} import run as _run", "",
        "_step = _vector_step.bind(template, run=_run, policy_step=_policy_step).step", "", "",
        '@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")',
        "def step(plants, ctrl, sig, sched, carry, work, rec, task, base, begin, end,",
        "         actions, todo, j, ended, last, obs, rewards, terminated, truncated,",
        "         times, status, tau):",
        "    _step(plants, ctrl, sig, sched, carry, work, rec, task, base, begin, end,",
        "          actions, todo, j, ended, last, obs, rewards, terminated, truncated,",
        "          times, status, tau)", ""])
