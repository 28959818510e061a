"""An independent plain-numpy implementation of the two-link closed loop (continuous
control, the letter's law), for cross-checking the compiled kernel and as the benchmark
baseline. It shares no code with ``manipctl.kernels``: it re-derives the model (26), the
funnel (10), the virtual control (12)-(13), phi' and the law (15) from the letter.

Layer: ``manipctl.verification``; imports ``scenario`` and ``simulation`` (the arrays of a run)
only. Used by the tests and the benchmarks.
"""

from __future__ import annotations

import numpy as np

from ..scenario import Scenario
from ..simulation import time_grid


def _signal(components, n, t, t_act, order=0):
    """Sum of components at t (and derivatives up to ``order``), numpy only."""
    out = np.zeros((order + 1, n))
    for c in components:
        if not (c.start <= t_act < c.stop):
            continue
        idx = np.array(c.targets(n, "ref"))
        cls = type(c).__name__
        if cls in ("Constant", "Step"):
            out[0, idx] += np.broadcast_to(c.value, idx.shape)
        elif cls in ("Sine", "Cosine"):
            a = np.broadcast_to(np.asarray(c.amplitude, float), idx.shape)
            w = np.broadcast_to(np.asarray(c.omega, float), idx.shape)
            ph = np.broadcast_to(np.asarray(c.phase, float), idx.shape) + (
                np.pi / 2 if cls == "Cosine" else 0.0)
            arg = w * t + ph
            out[0, idx] += a * np.sin(arg)
            if order:
                out[1, idx] += a * w * np.cos(arg)
                out[2, idx] += -a * w * w * np.sin(arg)
        else:
            raise NotImplementedError(cls)
    return out


class NumpyClosedLoop:
    """The letter's two-link study as a plain Python/numpy RK4 loop."""

    def __init__(self, scenario: Scenario):
        s = scenario
        self.s = s
        self.printed = s.plant.model == "printed"
        self.g = s.plant.gravity
        self.act = s.plant.actual
        self.nom = s.plant.nominal
        self.gains = s.gains("ftnhc-ppc")

    def model(self, p, q, v):
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        h12 = p.m2 * p.r1 * p.r2 * c2 + (0.0 if self.printed else p.m2 * p.r2**2)
        H = np.array([[(p.m1 + p.m2) * p.r1**2 + p.m2 * p.r2**2 + 2 * p.m2 * p.r1 * p.r2 * c2
                       + p.J1, h12], [h12, p.m2 * p.r2**2 + p.J2]])
        h = p.m2 * p.r1 * p.r2 * s2
        if self.printed:
            cv = np.array([-h * v[0] ** 2 - 2 * h * v[0] * v[1], h * v[1] ** 2])
            g1 = (p.m1 + p.m2) * p.r1 * np.cos(q[1])
        else:
            cv = np.array([-h * (2 * v[0] * v[1] + v[1] ** 2), h * v[0] ** 2])
            g1 = (p.m1 + p.m2) * p.r1 * np.cos(q[0])
        g2 = p.m2 * p.r2 * np.cos(q[0] + q[1])
        return H, cv + self.g * np.array([g1 + g2, g2])

    def rho(self, t):
        f = self.s.ppf
        if t < f.T_s:
            return (f.rho0 - f.rho_T * (f.T_s + t) / f.T_s) * np.exp(f.kappa * t / (t - f.T_s)) \
                + f.rho_T
        return f.rho_T * np.ones(2)

    def control(self, t, t_act, q, v, eta):
        k = self.gains
        qd = _signal(self.s.reference, 2, t, t_act, order=2)
        x1, x2 = q - qd[0], v - qd[1]
        rho = np.broadcast_to(self.rho(t), (2,))
        sigma = 1.0 / (rho - np.abs(x1))
        phibar = k.k1 * np.abs(x1) ** k.alpha * np.sign(x1)
        b = x1 * phibar
        S = np.sqrt(b @ b + k.beta**2)
        a = x1 * phibar**2
        phi = -(eta + k.k0) * x1 - a / S
        a_dot = k.k1**2 * (2 * k.alpha + 1) * np.abs(x1) ** (2 * k.alpha) * x2
        b2_dot = k.k1**2 * (2 + 2 * k.alpha) * np.abs(x1) ** (1 + 2 * k.alpha) * np.sign(x1) * x2
        S_dot = b2_dot.sum() / (2 * S)
        phi_dot = -sigma * x1 - (eta + k.k0) * x2 - a_dot / S + a * S_dot / S**2
        xi = x2 - phi
        c = 1 / (2 * k.gamma**2) + k.w2**2 / 2 + 0.5
        H0, b0 = self.model(self.nom, q, v)
        r = -k.k2 * np.abs(xi) ** k.alpha * np.sign(xi) + qd[2] + phi_dot - c * xi
        return b0 + H0 @ r, sigma

    def f(self, t, t_act, y):
        q, v, eta = y[:2], y[2:4], y[4:]
        tau_n, sigma = self.control(t, t_act, q, v, eta)
        L = 1.0 + _signal(self.s.faults.effectiveness, 2, t, t_act)[0]
        tbar = _signal(self.s.faults.additive, 2, t, t_act)[0]
        d = _signal(self.s.disturbance, 2, t, t_act)[0]
        H, bias = self.model(self.act, q, v)
        qdd = np.linalg.solve(H, L * tau_n + tbar + d - bias)
        return np.concatenate([v, qdd, sigma])

    def run(self, horizon: float | None = None):
        """Integrate to ``horizon`` (default: the scenario's); returns (t, y) at every step."""
        s = self.s
        horizon = horizon or s.sim.horizon
        grid = time_grid(horizon, s.sim.dt, [b for b in s.breakpoints() if b < horizon])
        y = np.concatenate([s.initial.q, s.initial.dq, np.zeros(2)])
        out = np.empty((grid.size, y.size))
        out[0] = y
        for k in range(grid.size - 1):
            t0, h = grid[k], grid[k + 1] - grid[k]
            tm = t0 + h / 2
            k1 = self.f(t0, tm, y)
            k2 = self.f(tm, tm, y + h / 2 * k1)
            k3 = self.f(tm, tm, y + h / 2 * k2)
            k4 = self.f(t0 + h, tm, y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            out[k + 1] = y
        return grid, out
