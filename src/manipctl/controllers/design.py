"""What the comparison laws' design rules read from a scenario (``Controller.design_rule``).

A design rule turns a scenario into gains by the law's own rules: the sliding time of a
surface, the bound of the lumped uncertainty that a switching gain must exceed, the
contraction rate of the funnel an inner loop must outpace. The quantities those rules need
are computed here once per scenario, from the scenario alone (no closed-loop simulation):

- the initial errors x1(0) = q(0) - q_d(0) and x2(0) = q'(0) - q_d'(0);
- the funnel rho(t), its rate and its fastest relative contraction max |rho'/rho| on
  [0, T_s);
- sup-norms over the horizon of the reference acceleration, the disturbance d(t), the
  additive fault and the smallest effectiveness L(t), sampled every ``SIGNAL_STEP`` s;
- the differences between the actual and the nominal arm (inertia, gravity and the
  velocity-quadratic Coriolis/centripetal terms) and the eigenvalue range of H0, over a grid
  of configurations (``configurations``): an estimate over that grid, not a proof.

``uncertainty_bound`` assembles the standard bound of the lumped disturbance w of the
letter's eq. (2) (in acceleration units, as the laws use it) in the structure of Feng, Yu
and Man (2002), rho = b0 + b1 |q| + b2 |q'|^2:

    b0 = (max|dG| + max|d| + max|tau_bar| + max|dH| max|q''_d| + (1 - L_min) max|tau_ref|)
         / lambda_min(H0)
    b1 = 0        (the gravity torque of a revolute arm is bounded: it sits in b0)
    b2 = max_{q, |u| = 1} |dC(q, u) u| / lambda_min(H0)

with dX = X(actual) - X(nominal), tau_ref = H0(q_d) q''_d + C0 q'_d + G0 the nominal
torque along the reference, and every norm Euclidean. The feedback part of the torque is
not in the (1 - L_min) term (it is what the bound is for), so b0 is the bound near the
reference.

Imports the plants (``plants.build``, ``plants.dynamics``: H, C q' + G of the two models)
and the kernels' signals and funnel; used by the comparison laws' design rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..kernels import funnel, signals
from ..plants import dynamics

#: spacing (s) of the time samples of the scenario's signals
SIGNAL_STEP = 5e-4
#: points per joint of the configuration grid (n <= 3 joints), else random configurations
GRID_POINTS = 24
RANDOM_CONFIGURATIONS = 2000


def round_sig(x: float, digits: int = 4) -> float:
    """``x`` to ``digits`` significant figures: a design rule's gains, as written in a
    scenario file and compared on reading it back."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    return float(f"{x:.{digits - 1}e}")


def transform(x):
    """The error transformation T(x) = ln((1 + x)/(1 - x)) of prescribed performance control."""
    return np.log((1.0 + x) / (1.0 - x))


@dataclass(frozen=True)
class Bound:
    """The bound rho = b0 + b1 |q| + b2 |q'|^2 of the lumped disturbance (rad/s^2), with the
    terms it is made of (N m, or N m s^2 for the Coriolis coefficient)."""

    b0: float
    b1: float
    b2: float
    terms: dict

    def at(self, q_norm: float, dq_norm: float) -> float:
        return self.b0 + self.b1 * q_norm + self.b2 * dq_norm**2


@dataclass(frozen=True)
class Setting:
    """The scenario as the design rules see it (``setting(scenario)``)."""

    e0: np.ndarray              # x1(0) per joint (rad)
    de0: np.ndarray             # x2(0) per joint (rad/s)
    t: np.ndarray               # the time samples of the signals (s)
    qd: np.ndarray              # q_d, q_d', q_d'' at those samples
    dqd: np.ndarray
    ddqd: np.ndarray
    t_funnel: np.ndarray        # the samples before T_s
    rho: np.ndarray             # rho(t) and rho'(t) there (per joint)
    drho: np.ndarray
    rho_T: float                # the funnel's final width (min over joints)
    T_s: float                  # the time it reaches it (max over joints)
    d_sup: float                # max_t |d(t)|
    tau_bar_sup: float          # max_t |tau_bar(t)|
    L_min: float                # min_{t, i} L_i(t)
    ddqd_sup: float             # max_t |q''_d(t)|
    dqd_sup: float              # max_t |q'_d(t)|
    qd_sup: float               # max_t |q_d(t)|
    tau_ref_sup: float          # max_t |tau_ref(t)| (Euclidean)
    tau_ref_peak: float         # max_{t, i} |tau_ref,i(t)|
    dG: float                   # max_q |G(q) - G0(q)|
    dH: float                   # max_q ||H(q) - H0(q)||_2
    dC: float                   # max_{q, |u|=1} |(C(q,u) - C0(q,u)) u|
    lambda_min: float           # min_q lambda_min(H0(q))
    lambda_max: float           # max_q lambda_max(H0(q))

    @property
    def contraction(self) -> np.ndarray:
        """|rho'/rho|(t), max over joints, at the samples."""
        return np.max(np.abs(self.drho / self.rho), axis=1)

    def fastest_contraction(self) -> tuple[float, float]:
        """(max_t |rho'/rho| on [0, T_s), the instant of it)."""
        rate = self.contraction
        k = int(np.argmax(rate))
        return float(rate[k]), float(self.t_funnel[k])


def configurations(model) -> np.ndarray:
    """The configurations the model differences are taken over: a grid of ``GRID_POINTS``
    per joint over the joint range (its limits, else [-pi, pi]) for up to 3 joints, else
    ``RANDOM_CONFIGURATIONS`` seeded uniform draws."""
    n = model.dof
    limits = (np.asarray(model.position_limits, float) if model.position_limits is not None
              else np.tile([-np.pi, np.pi], (n, 1)))
    limits = np.where(np.isfinite(limits), limits, np.tile([-np.pi, np.pi], (n, 1)))
    if n <= 3:
        axes = [np.linspace(lo, hi, GRID_POINTS) for lo, hi in limits]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n)
    rng = np.random.default_rng(0)
    return rng.uniform(limits[:, 0], limits[:, 1], size=(RANDOM_CONFIGURATIONS, n))


def _directions(n: int) -> np.ndarray:
    """Unit velocity directions: the axes, their pairwise diagonals, and seeded draws."""
    rows = [np.eye(n)]
    pairs = [(np.eye(n)[i] + s * np.eye(n)[j]) / np.sqrt(2.0)
             for i in range(n) for j in range(i + 1, n) for s in (1.0, -1.0)]
    if pairs:
        rows.append(np.array(pairs))
    draws = np.random.default_rng(1).standard_normal((16, n))
    rows.append(draws / np.linalg.norm(draws, axis=1, keepdims=True))
    return np.vstack(rows)


def _model_terms(actual, nominal) -> dict:
    n = actual.dof
    dG = dH = dC = 0.0
    lo, hi = math.inf, 0.0
    zero = np.zeros(n)
    units = _directions(n)
    for q in configurations(nominal):
        h, h0 = dynamics.mass_matrix(actual, q), dynamics.mass_matrix(nominal, q)
        eig = np.linalg.eigvalsh(h0)
        lo, hi = min(lo, eig[0]), max(hi, eig[-1])
        dH = max(dH, float(np.linalg.norm(h - h0, 2)))
        g, g0 = dynamics.bias(actual, q, zero), dynamics.bias(nominal, q, zero)
        dG = max(dG, float(np.linalg.norm(g - g0)))
        for u in units:
            cu = dynamics.bias(actual, q, u) - g - (dynamics.bias(nominal, q, u) - g0)
            dC = max(dC, float(np.linalg.norm(cu)))
    return {"dG": dG, "dH": dH, "dC": dC, "lambda_min": float(lo), "lambda_max": float(hi)}


def _key(scenario) -> str:
    """What ``setting`` depends on, as text (scenarios hold dicts: not hashable)."""
    s = scenario
    return repr((s.plant, s.initial, s.reference, s.disturbance, s.faults, s.ppf,
                 s.sim.horizon))


_SETTINGS: dict[str, Setting] = {}


def setting(scenario) -> Setting:
    """The design rules' view of ``scenario`` (computed once per distinct scenario)."""
    key = _key(scenario)
    if key not in _SETTINGS:
        if len(_SETTINGS) >= 16:
            _SETTINGS.pop(next(iter(_SETTINGS)))
        _SETTINGS[key] = _setting(scenario)
    return _SETTINGS[key]


def _setting(scenario) -> Setting:
    actual, nominal = scenario.models()
    n = actual.dof
    tables = scenario.signal_tables(n)
    ftable = scenario.funnel_table(n)
    horizon = scenario.sim.horizon
    t = np.arange(0.0, horizon, SIGNAL_STEP)
    qd, dqd, ddqd, rho, drho = (np.zeros((t.size, n)) for _ in range(5))
    d, tau_bar, eff = (np.zeros((t.size, n)) for _ in range(3))
    for k, tk in enumerate(t):
        signals.value_and_derivatives(tables["reference"], tk, tk, qd[k], dqd[k], ddqd[k])
        signals.value(tables["disturbance"], tk, tk, d[k])
        signals.value(tables["additive"], tk, tk, tau_bar[k])
        signals.value(tables["effectiveness"], tk, tk, eff[k])
        funnel.rho_and_rate(ftable, tk, rho[k], drho[k])
    tau_ref = np.array([dynamics.mass_matrix(nominal, qd[k]) @ ddqd[k]
                        + dynamics.bias(nominal, qd[k], dqd[k]) for k in range(t.size)])
    model = _model_terms(actual, nominal)
    t_s = scenario.settle_time()
    before = t < t_s
    return Setting(
        e0=np.asarray(scenario.initial.q, float) - qd[0],
        de0=np.asarray(scenario.initial.dq, float) - dqd[0],
        t=t, qd=qd, dqd=dqd, ddqd=ddqd, t_funnel=t[before], rho=rho[before],
        drho=drho[before],
        rho_T=float(np.min(ftable[:, funnel.RHO_T])), T_s=t_s,
        d_sup=float(np.max(np.linalg.norm(d, axis=1))),
        tau_bar_sup=float(np.max(np.linalg.norm(tau_bar, axis=1))),
        L_min=float(np.min(eff)),
        ddqd_sup=float(np.max(np.linalg.norm(ddqd, axis=1))),
        dqd_sup=float(np.max(np.linalg.norm(dqd, axis=1))),
        qd_sup=float(np.max(np.linalg.norm(qd, axis=1))),
        tau_ref_sup=float(np.max(np.linalg.norm(tau_ref, axis=1))),
        tau_ref_peak=float(np.max(np.abs(tau_ref))),
        **model)


def uncertainty_bound(scenario) -> Bound:
    """The bound rho = b0 + b1 |q| + b2 |q'|^2 of the lumped disturbance (module docstring)."""
    s = setting(scenario)
    terms = {"gravity difference": s.dG, "disturbance": s.d_sup,
             "additive fault": s.tau_bar_sup,
             "inertia difference x reference acceleration": s.dH * s.ddqd_sup,
             "loss of effectiveness x reference torque": (1.0 - min(s.L_min, 1.0))
             * s.tau_ref_sup}
    torque = sum(terms.values())
    return Bound(b0=torque / s.lambda_min, b1=0.0, b2=s.dC / s.lambda_min,
                 terms={**terms, "total (N m)": torque, "Coriolis coefficient (N m s^2)": s.dC,
                        "lambda_min(H0)": s.lambda_min})


def reference_bound(scenario) -> float:
    """The bound of the lumped disturbance along the reference (rad/s^2): b0 + b1 |q_d| +
    b2 |q'_d|^2 at their sup-norms. What a continuous reaching law must dominate near the
    reference."""
    s = setting(scenario)
    return uncertainty_bound(scenario).at(s.qd_sup, s.dqd_sup)


def bisect(f, lo: float, hi: float, iterations: int = 80) -> float:
    """The point where the increasing function ``f`` crosses 0 in [lo, hi] (geometric
    bisection: the gains span decades); ``hi`` if f(hi) < 0, ``lo`` if f(lo) >= 0."""
    if f(lo) >= 0:
        return lo
    if f(hi) < 0:
        return hi
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        if f(mid) >= 0:
            hi = mid
        else:
            lo = mid
    return hi
