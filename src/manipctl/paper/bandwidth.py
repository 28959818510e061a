"""The local bandwidth of a law along a run: how fast the closed loop it makes is, there.

A peak-torque cap does not limit a law's local feedback gain: a boundary layer, an adaptive
gain that keeps growing or a barrier near its edge give a loop far faster than the torque
suggests, and such a loop is what a sampled controller cannot follow. The comparison measures
it for every law the same way, from the law itself.

Definition. At a recorded instant t, with the recorded state x = (q, q') and the law's own
state s(t), the nominal arm under the law is

    x' = f(x) = (q', H0(q)^-1 (tau_n(t, q, q', s(t)) - C0(q, q') q' - G0(q))),

and A(t) = df/dx (2n x 2n, t and s(t) held). The local bandwidth omega(t) is the spectral
radius of A(t), in rad/s: for computed torque with gains kp, kd it is the largest |root| of
lambda^2 + kd lambda + kp, whatever the state. A controller sampled with period T_c can follow
the loop only while omega T_c is small (about 2 is where zero-order hold loses it). The
position gain is ||d tau_n / d q||_2 (N m/rad), the largest local stiffness.

Computation: central differences of f over +-h with h = rho_T / 10 (rad, and rad/s for the
velocity; at most a quarter of the funnel margin for a law that stops at the funnel, halved
while a difference is not finite), f evaluated by the law itself (its engine's compiled
``law_routine``, or the Python function of a Python law) and the nominal arm's own plant
kind (``plants.kinds``), at the records every ``SPACING`` s, the last one and the instant of
the peak torque. ``omega_max`` is the largest omega(t) there: a sampled maximum, not a bound between
the samples. The finite h is what makes the measure defined for every law: a fractional
power with exponent p < 1 (sig^p of the sliding laws, whose derivative is unbounded at 0) or
a sign function has no derivative at zero, and its secant slope over +-h, of order h^(p-1),
is the gain it shows at the scale of the specification (a tenth of the funnel's final
width).

Layer: ``manipctl.paper`` (beside ``robustness``, ``plots`` and ``verdicts``); imports the
core's ``simulation``, ``engine``, ``controllers`` and kernels, nothing of the paper. Used by
``compare`` (``comparison_metrics``) and the report.
"""

from __future__ import annotations

import numpy as np

from .. import controllers, engine, simulation
from ..kernels import funnel, signals
from ..kernels.bundles import LawInput, LawOutput, Scratch
from ..plants.kinds import kind_of

SPACING = 0.02
#: the secant's half-width, as a fraction of the funnel's final width rho_T
STEP_OF_RHO_T = 0.1


class LawAt:
    """A configured law on a scenario, evaluated like the closed loop evaluates it: ``at``
    sets the instant (time signals, funnel) and the law's state, ``__call__(q, q')`` gives
    (tau_n, H0^-1 (tau_n - C0 q' - G0)) there, f's acceleration (module docstring)."""

    def __init__(self, scenario, law):
        law = controllers.resolve(law, scenario)
        self.inputs = inputs = simulation.prepare(scenario, law)
        ctrl = law.controller
        n, m = inputs.actual.dof, inputs.state_size
        self.n = n
        self.uses_funnel = ctrl.uses_funnel
        # the plant routines: the nominal arm's own kind (no engine of other laws)
        self.plant = kind_of(inputs.nominal)
        if ctrl.compiled:
            eng = engine.for_controller(ctrl, inputs.actual)
            kind = np.int64(eng.kind_of(ctrl))
            routine = eng.module.law_routine
            self.call = lambda *args: routine(kind, *args)
        else:
            self.call = ctrl.law
        self.coriolis = "coriolis" in ctrl.needs
        self.gravity = "gravity" in ctrl.needs
        self.nominal = inputs.nominal.bundle()
        self.h0, self.c0 = np.zeros((n, n)), np.zeros((n, n))
        self.b0, self.g0 = np.zeros(n), np.zeros(n)
        self.qr, self.vr, self.ar, self.rho, self.drho = (np.zeros(n) for _ in range(5))
        self.out = LawOutput(np.zeros(n), np.zeros(m), np.zeros((len(ctrl.signals), n)))
        self.scratch = Scratch(np.zeros((max(ctrl.scratch, 1), n)), np.zeros((n, n)),
                               np.zeros((n, inputs.regressor_columns)))
        self.t = 0.0
        self.s = np.zeros(m)

    def at(self, t: float, t_active: float | None = None, s=None) -> LawAt:
        """The instant t (signals active as at ``t_active``, default t) and the law's own
        state ``s`` (default zeros)."""
        self.t = float(t)
        t_active = self.t if t_active is None else float(t_active)
        if s is not None:
            self.s = np.ascontiguousarray(s, dtype=float)
        signals.value_and_derivatives(self.inputs.signals["reference"], self.t, t_active,
                                      self.qr, self.vr, self.ar)
        funnel.rho_and_rate(self.inputs.funnel, self.t, self.rho, self.drho)
        return self

    def __call__(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(tau_n, H0^-1 (tau_n - C0 q' - G0)) at (q, q')."""
        self.plant.mass_matrix_and_bias(self.nominal, q, v, self.h0, self.b0)
        if self.coriolis:
            self.plant.coriolis_matrix(self.nominal, q, v, self.c0)
        if self.gravity:
            self.plant.gravity(self.nominal, q, self.g0)
        self.call(self.inputs.gains,
                  LawInput(self.t, q, v, self.qr, self.vr, self.ar, self.rho, self.drho,
                           self.h0, self.b0, self.c0, self.g0, self.nominal),
                  self.s, self.out, self.scratch)
        tau = self.out.tau.copy()
        return tau, np.linalg.solve(self.h0, tau - self.b0)

    def torque(self, q, v) -> np.ndarray:
        return self(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float))[0]


def jacobian(f, q: np.ndarray, v: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(A = df/dx, d tau_n / d q) by central differences of step h (halved up to 6 times
    while a difference is not finite; NaN if it stays so)."""
    n = q.size
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    kq = np.zeros((n, n))
    for j in range(2 * n):
        step = h
        for _ in range(7):
            dx = np.zeros(2 * n)
            dx[j] = step
            tp, ap = f(q + dx[:n], v + dx[n:])
            tm, am = f(q - dx[:n], v - dx[n:])
            if np.all(np.isfinite(ap)) and np.all(np.isfinite(am)):
                break
            step *= 0.5
        a[n:, j] = (ap - am) / (2 * step)
        if j < n:
            kq[:, j] = (tp - tm) / (2 * step)
    return a, kq


def local_bandwidth(result, spacing: float = SPACING) -> dict:
    """omega_max (rad/s), its instant, the largest position gain (N m/rad) and omega's
    largest value after T_s, over the records every ``spacing`` s (module docstring)."""
    t = result.t
    empty = {"omega_max": None, "omega_time": None, "position_gain_max": None,
             "omega_max_after_Ts": None}
    finite = np.all(np.isfinite(result.q), axis=1) & np.all(np.isfinite(result.dq), axis=1)
    if t.size == 0 or not finite.any():
        return empty
    grid = np.arange(t[0], t[-1] + 1e-12, spacing)
    picks = set(np.searchsorted(t, grid).clip(0, t.size - 1).tolist())
    picks.add(t.size - 1)
    picks.add(int(np.argmax(np.max(np.abs(result.tau), axis=1))))
    picks = sorted(k for k in picks if finite[k])
    f = LawAt(result.scenario, controllers.Configured(result.law, result.gains))
    t_s = result.scenario.settle_time()
    step = STEP_OF_RHO_T * float(np.min(f.inputs.funnel[:, funnel.RHO_T]))
    omega = np.full(len(picks), np.nan)
    gain = np.full(len(picks), np.nan)
    for i, k in enumerate(picks):
        f.at(t[k], t[k] + 0.5 * result.dt, result.state[k])
        q, v = result.q[k].copy(), result.dq[k].copy()
        h = step
        if f.uses_funnel:
            margin = float(np.min(f.rho - np.abs(q - f.qr)))
            h = min(h, 0.25 * margin) if margin > 0 else h
        a, kq = jacobian(f, q, v, h)
        if np.all(np.isfinite(a)):
            omega[i] = float(np.max(np.abs(np.linalg.eigvals(a))))
            gain[i] = float(np.linalg.norm(kq, 2))
    if not np.isfinite(omega).any():
        return empty
    j = int(np.nanargmax(omega))
    times = t[picks]
    late = np.isfinite(omega) & (times >= t_s - 1e-12)
    return {"omega_max": float(omega[j]), "omega_time": float(times[j]),
            "position_gain_max": float(np.nanmax(gain)),
            "omega_max_after_Ts": float(np.max(omega[late])) if late.any() else None}
