"""The closed loop of ``kernels/loop.py`` written again in plain Python, around an arm from
outside manipctl's kernels: Pinocchio (``PinocchioArm``) or MuJoCo
(``plants.mujoco_plant``). It is the independent implementation that the MuJoCo
cross-check and the speed benchmark compare the compiled loop with.

Same scenario arrays (``simulation.prepare``), same grid, classical RK4 with the same
stages, signals evaluated with the step midpoint as activity time, the controller's
nominal H0 and C0 q' + G0 from the ``nominal`` arm, the law itself evaluated by the
compiled kernel (the controller is the thing under test, not the loop; a law that needs
more of the nominal model, such as the C0 matrix of hinf-chen1994, takes it from the
compiled nominal plant). Continuous control
only; the state is recorded at the start of every ``record_every``-th step.

Layer: ``manipctl.verification``; imports ``engine`` (the compiled law and plant routines),
``plants.urdf``, ``extras``, ``errors`` and the kernels' bundles, funnel and signals. Used by
``crosscheck`` and the benchmarks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import engine
from ..errors import ConfigError
from ..extras import require
from ..kernels import funnel, signals
from ..kernels.bundles import LawInput, LawOutput, Scratch


class PinocchioArm:
    """A ``PlantModel`` of a URDF arm as Pinocchio computes it (bodies from the plant)."""

    def __init__(self, plant):
        from ..plants import urdf

        pin = require("arms", "pinocchio")
        self._pin = pin
        self.model = urdf.pinocchio_model(plant)
        self.data = self.model.createData()

    def acceleration(self, q, v, tau) -> np.ndarray:
        return self._pin.aba(self.model, self.data, q, v, tau)

    def nominal_terms(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """(H(q), C(q, q') q' + G(q)); CRBA fills the upper triangle only."""
        h = self._pin.crba(self.model, self.data, q)
        h = np.triu(h) + np.triu(h, 1).T
        return h, self._pin.nonLinearEffects(self.model, self.data, q, v)


@dataclass(frozen=True)
class PyLoopResult:
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    state: np.ndarray
    wall_time: float
    steps: int


def run(inputs, actual, nominal, *, steps: int | None = None,
        record_every: int = 1) -> PyLoopResult:
    """RK4 over ``inputs.grid`` (the first ``steps`` steps) with ``actual.acceleration`` as
    the arm and ``nominal.nominal_terms`` as the controller's model."""
    if inputs.sample_period > 0:
        raise ConfigError("control.rate_hz: the reference loop runs continuous control only")
    n = inputs.actual.dof
    m = inputs.state_size
    sig = inputs.signals
    ref, dist, loe, add = (sig["reference"], sig["disturbance"], sig["effectiveness"],
                           sig["additive"])
    ctrl = inputs.controller
    eng = engine.for_controller(ctrl, inputs.actual)
    kind, gains, table = np.int64(eng.kind_of(ctrl)), inputs.gains, inputs.funnel
    nominal_plant = inputs.nominal.bundle()
    limit = inputs.tau_limit
    qr, vr, ar, rho, drho = (np.zeros(n) for _ in range(5))
    d, lf, tbar, g0 = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    c0 = np.zeros((n, n))
    out = LawOutput(np.zeros(n), np.zeros(m), np.zeros((len(ctrl.signals), n)))
    scratch = Scratch(np.zeros((ctrl.scratch, n)), np.zeros((n, n)),
                      np.zeros((n, inputs.regressor_columns)))

    def f(t, t_act, y):
        q, v, s = y[:n], y[n:2 * n], y[2 * n:]
        signals.value_and_derivatives(ref, t, t_act, qr, vr, ar)
        funnel.rho_and_rate(table, t, rho, drho)
        h0, b0 = nominal.nominal_terms(q, v)
        if "coriolis" in ctrl.needs:
            eng.module.coriolis_matrix(nominal_plant, q, v, c0)
        if "gravity" in ctrl.needs:
            eng.module.gravity(nominal_plant, q, g0)
        eng.module.law_routine(kind, gains, LawInput(t, q, v, qr, vr, ar, rho, drho, h0, b0,
                                                     c0, g0, nominal_plant), s, out, scratch)
        tau = out.tau
        signals.value(dist, t, t_act, d)
        signals.value(loe, t, t_act, lf)
        signals.value(add, t, t_act, tbar)
        applied = lf * np.clip(tau, -limit, limit) + tbar + d
        dy = np.empty_like(y)
        dy[:n] = v
        dy[n:2 * n] = actual.acceleration(q, v, applied)
        dy[2 * n:] = out.ds
        return dy, tau.copy()

    grid = inputs.grid
    total = grid.size - 1 if steps is None else min(steps, grid.size - 1)
    rows = (total + record_every - 1) // record_every
    rec_t = np.zeros(rows)
    rec_y = np.zeros((rows, 2 * n + m))
    rec_tau = np.zeros((rows, n))
    y = inputs.y0.copy()
    start = time.perf_counter()
    for k in range(total):
        t0 = grid[k]
        h = grid[k + 1] - t0
        tm = t0 + 0.5 * h
        k1, tau0 = f(t0, tm, y)
        if k % record_every == 0:
            r = k // record_every
            rec_t[r], rec_y[r], rec_tau[r] = t0, y, tau0
        k2, _ = f(t0 + 0.5 * h, tm, y + 0.5 * h * k1)
        k3, _ = f(t0 + 0.5 * h, tm, y + 0.5 * h * k2)
        k4, _ = f(t0 + h, tm, y + h * k3)
        y = y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not np.all(np.abs(y) < 1e8):
            rows = k // record_every + 1
            break
    wall = time.perf_counter() - start
    return PyLoopResult(t=rec_t[:rows], q=rec_y[:rows, :n], dq=rec_y[:rows, n:2 * n],
                        tau=rec_tau[:rows], state=rec_y[:rows, 2 * n:], wall_time=wall,
                        steps=total)
