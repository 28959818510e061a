"""Gains for the comparison by optimization: every law, the letter's included, searched over
its own declared space (``Controller.space``) by Optuna with the same budget of evaluations.

SEARCH: per law, seeded by (``seed``, the law's name), so a law's trials do not depend on
the other laws, on their order or on ``jobs``. Two phases. The first, a third of the budget
(``FIRST_SHARE``), spreads: with several objectives (the default) NSGA-II (the law's front),
with one TPE, both under the constraints. The second closes in: CMA-ES on the first
objective under the cap, warm-started from the first phase's trials (``warm_start``: Optuna's
``source_trials``, a Gaussian over their best tenth, each valued on the second phase's
terms) and told ``penalized`` values (it takes no constraints: an infeasible trial ranks
after every feasible one, by its summed violation). CMA-ES follows the graded violations
into the small region under the cap where a law such as fast-tsm-yu2005 keeps the funnel,
which TPE, told the first phase's results, found less often (docs/tuning.md). With
fewer than ``WARM_MIN`` first-phase trials (a budget under 20), TPE closes in instead. The
first trials are the law's starting points (the scenario's gains -- the letter's printed
gains for its law -- and its design rule's), so the tuned point is never worse than they
are; a fixed field keeps the design rule's value, else the scenario's.

OBJECTIVE (default ``FRONT``): max_i max_{t>=T_s} |x1_i| and max_i max_t |tau_i| (NSGA-II:
each law's own trade-off front); or ``--objective``: named metrics (``METRICS``, worst joint),
or ``FILE.py:function`` of the metrics dict returning a number.

CONSTRAINTS (a trial is feasible when all hold; infeasible trials are kept and counted):
the law's own conditions (its gains dataclass and its scenario conditions,
``compare.check_conditions``: the theorem's), the funnel kept for the whole run, no
chattering, and -- for a single objective
and the point phase, where the peak is not an objective -- the peak |tau_i| at most the cap
on every joint (in the front phase: at most ``FRONT_CAP`` times the cap, the region the front
is drawn in). The
cap is the peak of the letter's law with its printed gains on the same scenario. A run
that diverges or raises is an infeasible trial.

GRADED VIOLATIONS: Optuna's constrained samplers rank infeasible trials by their summed
violation, so each says how far a trial is from feasible, not only whether it is (with
0/1 values, or the share of the horizon after an early exit, nearly flat, a law whose
feasible region is small was never found at 200 evaluations): the funnel (``funnel_grade``,
in (0, 1]): for a law that runs on outside the funnel, how far outside the error went,
log(1 + max_t max_i |x1_i| / rho_i - 1) / log(1e4); for one that stops at its boundary, the
share of the funnel's narrowing (in log rho) and of the horizon still ahead at the exit;
chattering: log10 of the worst TV rate over the threshold; the cap: the worst peak over the
limit, minus 1; a run that diverged, raised or was not run: 1.

THE TUNED POINT: the feasible trial within the cap with the smallest first objective (ties:
the trial's number) that is also resolved by the scenario's step (``step_converged``:
halving dt moves max|x1| after T_s by under 2 %, q by under 1e-4 rad and the torque's TV
rate by under 25 %, and the loop's bandwidth times dt is inside RK4's stability region -- a
stiff point that dt does not resolve breaks the "step" constraint and the next candidate is
tried, up to ``STEP_TRIES``); none such: the scenario's gains are kept, the origin saying
so ("kept: none of n trials feasible within the cap").

BATCHES: all the trials of a batch are asked before any is told (Optuna's ask-and-tell) and
evaluated by one call of ``evaluate``: with ``lanes``, as the lanes of one compiled
lock-step batch engine per law (``simulate_many``; ``batching`` decides, as
``batch_choice`` does for a study). NSGA-II asks a whole generation at a time (the first
with the starting points, which it counts in no generation): it breeds a generation from
the previous one, complete, so these are the trials it asks one by one. CMA-ES asks a
generation (``cma_population``) at a time: the same distribution as one by one, other draws
(Optuna rebuilds its optimizer for each ask before a told trial). TPE asks ``BATCH`` at a
time with the constant liar (a running trial counts as the worst value, which spreads a
batch): its model is refitted once per batch instead of once per trial.
A resumed tune tells the stored trials (``Log``) without a run.

Layer: ``manipctl.paper``, above ``compare`` and ``bandwidth``; imports the core's
``simulation``, ``scenario``, ``controllers``, ``metrics``, ``extras`` (Optuna and cmaes: the
``tune`` extra) and ``studies.executor`` (the cores).
Used by the ``tune`` command, ``fronts`` and the report.
"""

from __future__ import annotations

import functools
import hashlib
import math
import multiprocessing as mp
import re
import runpy
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import controllers
from ..config import as_table
from ..controllers.base import Configured
from ..controllers.design import round_sig
from ..errors import ConfigError
from ..kernels import funnel as kfunnel
from ..metrics import worst_joint
from ..scenario import Scenario
from ..simulation import compile_all, convergence_check, simulate
from ..simulation.batch import batch_choice, simulate_many, width_for
from .bandwidth import local_bandwidth
from .compare import check_conditions, with_gains

REFERENCE = "ftnhc-ppc"
#: evaluations per law (the same for every law)
BUDGET = 300
#: NSGA-II's population (at most): a generation is asked and evaluated at once
POPULATION = 20
#: TPE's trials asked and evaluated together (with the constant liar)
BATCH = POPULATION
#: the width of the batch engine that runs a batch (one engine per law): a batch and the
#: law's starting points (at most 2), rounded up to the engine's vector width
LANES = width_for(BATCH + 2)
#: the default objectives: tracking after T_s against peak torque
FRONT = ("max_abs_error_after_Ts", "max_abs_torque")
#: the metrics an objective may name (worst joint of a per-joint one), all minimized
METRICS = {
    "max_abs_error_after_Ts": "max_i max_{t>=T_s} |x1_i| (rad)",
    "rms_error_after_Ts": "max_i RMS_{t>=T_s} x1_i (rad)",
    "max_abs_error": "max_i max_t |x1_i| (rad)",
    "max_abs_torque": "max_i max_t |tau_i| (N m)",
    "rms_torque": "max_i RMS tau_i (N m)",
    "torque_tv_rate": "max_i total variation of tau_i per second (N m/s)",
    "control_energy": "max_i int tau_i^2 dt",
    "settling_time": "max_i settling time (s)",
    "max_abs_error_fault_window": "max_i max |x1_i| in the 1 s after the last fault (rad)",
}
#: an objective's value where the run has none (it stopped, diverged, or was not run)
PENALTY = 1e6
CONSTRAINTS = ("conditions", "funnel", "chattering", "cap")
#: the tuned point's own constraint: converged at the scenario's step (``step_converged``:
#: tests/test_controllers.py's criterion), tried on at most STEP_TRIES candidates; STEP_TV:
#: the torque's TV rate too (numerical chattering in a boundary layer faster than dt moved
#: it 8.6x for atntsm's best candidate, whose error did not move: docs/tuning.md)
STEP_CHANGE, STEP_Q, STEP_TRIES, STEP_HORIZON, STEP_TV = 0.02, 1e-4, 32, 3.0, 0.25
#: and the closed loop's fastest local mode inside RK4's stability region: every
#: left-half-plane h lambda of modulus under 2.6 is (the region's boundary is 2.62 from the
#: origin at the nearest, 2.79 on the real axis); ``bandwidth.local_bandwidth``'s omega_max
STEP_RADIUS = 2.6
#: the front is searched up to this multiple of the cap
FRONT_CAP = 3.0
#: the first phase's share of the budget (NSGA-II's front, or TPE's exploration); the rest
#: is CMA-ES's, which closes in (measured on fast-tsm-yu2005: docs/tuning.md)
FIRST_SHARE = 1.0 / 3.0


# ------------------------------------------------------------------- the objective
@dataclass(frozen=True)
class Objective:
    """What a trial minimizes: named metrics, or ``function(metrics) -> number``."""

    names: tuple = FRONT
    function: Callable | None = None
    label: str = ""

    @property
    def size(self) -> int:
        return 1 if self.function is not None else len(self.names)

    @property
    def text(self) -> str:
        if self.function is not None:
            return self.label
        return ", ".join(f"{n} ({METRICS[n]})" for n in self.names)

    @property
    def capped(self) -> bool:
        """The peak-torque cap is a constraint (it is not an objective)."""
        return self.function is not None or "max_abs_torque" not in self.names

    def values(self, metrics: dict) -> tuple:
        if self.function is None:
            return tuple(_number(metrics.get(n)) for n in self.names)
        try:
            value = self.function(metrics)
        except Exception as err:  # noqa: BLE001 - the user's function, named in one line
            raise ConfigError(f"--objective {self.label}: raised {type(err).__name__}: "
                              f"{err}") from None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"--objective {self.label}: returned {type(value).__name__} "
                              f"({value!r}), expected a number")
        return (float(value) if math.isfinite(value) else PENALTY,)


def _number(value) -> float:
    v = worst_joint(value, missing="none") if value is not None else None
    return float(v) if v is not None and math.isfinite(v) else PENALTY


def parse_objective(text: str | None) -> Objective:
    """``--objective``: metric names, comma-separated, or ``FILE.py:function``."""
    if not text:
        return Objective()
    if ":" in text and text.split(":", 1)[0].endswith(".py"):
        file, name = text.rsplit(":", 1)
        path = Path(file)
        if not path.is_file():
            raise ConfigError(f"--objective {text}: no such file {file}")
        try:
            namespace = runpy.run_path(str(path))
        except Exception as err:  # noqa: BLE001 - the user's file, named in one line
            raise ConfigError(f"--objective {text}: importing {file} raised "
                              f"{type(err).__name__}: {err}") from None
        fn = namespace.get(name)
        if not callable(fn):
            raise ConfigError(f"--objective {text}: {file} defines no function {name!r}")
        return Objective((), fn, text)
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in METRICS]
    if not names or unknown:
        raise ConfigError(f"--objective: unknown metric {', '.join(unknown) or repr(text)}; "
                          f"expected {', '.join(METRICS)}, or FILE.py:function")
    if len(set(names)) != len(names):
        raise ConfigError(f"--objective: {text}: a metric named twice")
    return Objective(names, None, text)


def check_budget(budget: int, seed: int) -> None:
    if budget < 1:
        raise ConfigError(f"--budget: must be >= 1 (got {budget})")
    if seed < 0:
        raise ConfigError(f"--seed: must be >= 0 (got {seed})")


# ------------------------------------------------------------------- a trial
@dataclass(frozen=True)
class Trial:
    """One evaluated candidate: its gains, what it measured and its constraints."""

    number: int
    values: dict
    objectives: tuple
    violations: dict            # constraint -> amount (> 0: violated)
    status: str
    final_time: float
    error: float | None         # max_i max_{t>=T_s} |x1_i|
    peak: list
    within_cap: bool
    message: str = ""
    phase: str = ""             # "front" (NSGA-II), "explore" (TPE) or "point" (under the cap)

    @property
    def feasible(self) -> bool:
        return all(v <= 0.0 for v in self.violations.values())

    def document(self) -> dict:
        return {**self.__dict__, "feasible": self.feasible}


#: the relative excess |x1| / rho - 1 at which the funnel's graded violation reaches 1
EXCESS_FULL = 1e4
#: the smallest violation of a broken constraint (a graded amount never rounds to "kept")
TINY = 1e-9


def funnel_grade(scenario: Scenario, result) -> float | None:
    """How far a run is from keeping the funnel, in (0, 1] (module docstring: GRADED
    VIOLATIONS); None where it kept it."""
    first = result.first_violation
    if result.status == "ok" and first is None:
        return None
    if result.status == "diverged":
        return 1.0
    if result.horizon_reached and result.t.size:
        # ran on outside the funnel: how far outside, relative to the funnel's width
        excess = float(np.max(np.abs(result.e) / result.rho)) - 1.0
        return min(1.0, max(TINY, math.log1p(max(excess, 0.0)) / math.log(EXCESS_FULL)))
    # stopped at the boundary: how much of the narrowing and of the horizon was still ahead
    table = scenario.funnel_table(len(scenario.initial.q))
    joint = (first or {}).get("joint") or 1
    rho0, rho_t = table[joint - 1, kfunnel.RHO0], table[joint - 1, kfunnel.RHO_T]
    at = (first or {}).get("rho") or rho0
    share = (math.log(max(at, rho_t) / rho_t) / math.log(rho0 / rho_t)
             if rho0 > rho_t else 0.0)
    ahead = 1.0 - float(result.final_time) / scenario.sim.horizon
    return min(1.0, max(TINY, 0.5 * min(share, 1.0) + 0.5 * max(ahead, 0.0)))


def _chattering(metrics: dict, threshold: float | None) -> float:
    """The chattering violation: log10 of the worst TV rate over ``threshold`` (None, or
    no rates: 1 for a chattering run)."""
    if not metrics.get("chattering"):
        return 0.0
    rates = [r for r in (metrics.get("torque_tv_rate") or []) if r is not None]
    if threshold is None or not rates:
        return 1.0
    return max(TINY, math.log10(max(rates) / threshold))


def judge(number: int, values: dict, metrics: dict, cap, objective: Objective,
          horizon: float, phase: str = "", chatter: float | None = None) -> Trial:
    """A trial from its run's metrics (``status`` "invalid": its gains broke the law's own
    conditions and it was not run), against the constraints, graded (module docstring;
    ``chatter``: the scenario's chattering threshold; the funnel's grade is the metrics'
    ``funnel_grade``, from ``evaluate``, else the share of the horizon after the exit)."""
    status = metrics.get("status", "error")
    peak = list(metrics.get("max_abs_torque") or [None] * len(cap))
    within = all(p is not None and p <= c * (1 + 1e-9) for p, c in zip(peak, cap, strict=True))
    kept = status == "ok" and bool(metrics.get("horizon_reached"))
    exit_time = metrics.get("first_violation_time", metrics.get("final_time")) or 0.0
    grade = metrics.get("funnel_grade")
    violations = {
        "conditions": 1.0 if status == "invalid" else 0.0,
        "funnel": 0.0 if kept else (1.0 if status in ("invalid", "error", "diverged")
                                    else float(grade) if grade is not None
                                    else max(1e-6, 1.0 - float(exit_time) / horizon)),
        "chattering": _chattering(metrics, chatter),
    }
    limit = 1.0 if objective.capped else FRONT_CAP
    worst = max((p / c for p, c in zip(peak, cap, strict=True) if p is not None),
                default=math.inf)
    violations["cap"] = max(0.0, worst / limit - 1.0) if peak and None not in peak else 1.0
    runnable = status not in ("invalid", "error")
    objectives = objective.values(metrics) if runnable else (PENALTY,) * objective.size
    return Trial(number, values, objectives, violations, status,
                 float(metrics.get("final_time") or 0.0),
                 worst_joint(metrics.get("max_abs_error_after_Ts"), missing="none")
                 if runnable else None, peak, within and runnable,
                 metrics.get("message", ""), phase)


# ------------------------------------------------------------------- evaluation
def evaluate(scenario: Scenario, name: str, points: list[dict], *,
             lanes: int | None = None) -> list[dict]:
    """The metrics of a run of law ``name`` with each set of gains of ``points`` on
    ``scenario`` ({"status": "invalid", "message"} where the gains break the law's own
    conditions, {"status": "error", ...} where the run raised): the one evaluation of the
    tuning, a list in and a list out. ``lanes``: the valid points run together as lanes of
    the lock-step batch engine (``simulate_many``, an engine ``lanes`` wide); None: one
    run at a time."""
    ctrl = controllers.get(name)
    out: list = [None] * len(points)
    runs = []
    for i, values in enumerate(points):
        try:
            gains = ctrl.make_gains(values)
            check_conditions(with_gains(scenario, name, **values), [name])
        except ConfigError as err:
            out[i] = {"status": "invalid", "message": str(err)}
            continue
        runs.append((i, Configured(ctrl, gains)))
    if lanes and runs:
        try:
            done = simulate_many([scenario] * len(runs), [c for _, c in runs], lanes=lanes)
        except Exception:  # noqa: BLE001 - rerun one by one: the error is the trial's own
            done = None
        if done is not None:
            for (i, _), result in zip(runs, done, strict=True):
                out[i] = graded(scenario, result)
            return out
    for i, law in runs:
        try:
            out[i] = graded(scenario, simulate(scenario, law))
        except Exception as err:  # noqa: BLE001 - a trial that fails is counted, not fatal
            out[i] = {"status": "error", "message": f"{type(err).__name__}: {err}"}
    return out


def graded(scenario: Scenario, result) -> dict:
    """A run's metrics with its ``funnel_grade`` (``judge``'s funnel violation)."""
    return {**result.metrics, "funnel_grade": funnel_grade(scenario, result)}


def evaluator_for(lanes: int | None) -> Callable:
    """``evaluate`` one run at a time (``lanes`` None) or in lock-step batches."""
    return evaluate if not lanes else functools.partial(evaluate, lanes=lanes)


def batching(scenario: Scenario, names, budget: int) -> tuple[int | None, str]:
    """(the batch engine's width for the trials of ``names``, or None for one run at a
    time; the line that says which and why): ``batch_choice`` for ``budget`` runs per law,
    counted on one worker (each law's search is one process: the choice, and with it the
    result's last bits, must not depend on ``--jobs``)."""
    lanes, line = batch_choice(scenario, list(names), budget, 1,
                               words=(f"{BATCH} trials", "--batch", "--no-batch"))
    return (LANES if lanes else None), line


# ------------------------------------------------------------------- the search
@dataclass(frozen=True)
class Tuned:
    controller: str
    values: dict
    origin: str
    trials: list = field(default_factory=list)
    cap: list = field(default_factory=list)
    seed: int = 0
    sampler: str = ""
    start: dict = field(default_factory=dict)
    best: int | None = None            # the number of the tuned trial

    @property
    def gains(self):
        return controllers.get(self.controller).make_gains(self.values)

    @property
    def n_feasible(self) -> int:
        return sum(t.feasible for t in self.trials)

    def document(self) -> dict:
        return {"controller": self.controller, "gains": self.values, "origin": self.origin,
                "seed": self.seed, "sampler": self.sampler, "start": self.start,
                "best": self.best, "cap": self.cap, "feasible": self.n_feasible,
                "trials": [t.document() for t in self.trials]}


def law_seed(seed: int, name: str) -> int:
    """The seed of law ``name``'s sampler: stable across runs, laws and job counts."""
    return int.from_bytes(hashlib.sha256(f"{seed}:{name}".encode()).digest()[:4], "big")


def _optuna():
    from ..extras import require

    optuna = require("tune", "optuna")
    require("tune", "cmaes")                   # Optuna's CMA-ES sampler imports it late
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _violations(trial) -> list:
    return list(trial.user_attrs.get("violations", [1.0]))


def sampler_for(objective: Objective, seed: int, budget: int):
    optuna = _optuna()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # constraints_func is "experimental"
        if objective.size == 1:
            return optuna.samplers.TPESampler(
                seed=seed, constraints_func=_violations, constant_liar=True,
                n_startup_trials=max(1, min(20, budget // 5)))
        return optuna.samplers.NSGAIISampler(
            seed=seed, constraints_func=_violations,
            population_size=max(2, min(POPULATION, budget // 4)))


#: the least first-phase trials the CMA-ES phase is warm-started from (``cmaes`` takes the
#: best tenth of them); fewer (a budget under 20): TPE closes in instead
WARM_MIN = 10
#: the value told a sampler without constraints for an infeasible trial, before its violation
INFEASIBLE = 1e12


def penalized(trial: Trial) -> float:
    """A trial's value for a sampler that ranks by value alone (CMA-ES): the first
    objective where feasible; else above every feasible value, by its summed violation
    (feasible first, then the least violation)."""
    if trial.feasible:
        return float(trial.objectives[0])
    return INFEASIBLE * (1.0 + sum(trial.violations.values()))


def cma_population(dim: int) -> int:
    """CMA-ES's default population for ``dim`` parameters (``cmaes``: 4 + floor(3 ln n)),
    the trials asked and evaluated together in the point phase."""
    return 4 + math.floor(3.0 * math.log(max(dim, 1)))


def warm_start(optuna, study, replay, scenario: Scenario, cap, point: Objective) -> list:
    """The first phase's trials as the CMA-ES phase's source trials (its warm start: a
    Gaussian over the best tenth), each valued on the point phase's terms (``penalized``,
    the cap a constraint); [] with fewer than ``WARM_MIN``."""
    if len(replay) < WARM_MIN:
        return []
    # the told trials only: a starting point enqueued in a short first phase is never asked
    told = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    out = []
    for frozen, (_, values, metrics) in zip(told, replay, strict=True):
        trial = judge(0, values, metrics, cap, point, scenario.sim.horizon,
                      chatter=scenario.metrics.chatter_tv_rate)
        try:
            out.append(optuna.trial.create_trial(params=frozen.params, value=penalized(trial),
                                                 distributions=frozen.distributions))
        except ValueError:        # a starting point outside the searched range: not a source
            continue
    return out if len(out) >= WARM_MIN else []


def cma_sampler(optuna, sources: list, seed: int, size: int):
    """Optuna's CMA-ES, warm-started from ``sources`` (``warm_start``), a generation of
    ``size``; from its first trial (the study is told the sources, which give the space)."""
    return optuna.samplers.CmaEsSampler(source_trials=sources, seed=seed, popsize=size,
                                        n_startup_trials=0, warn_independent_sampling=False)


def _bounds(space, ratio) -> tuple[float, float]:
    """The range of num/den searched for ``ratio`` (strict ends nudged inside)."""
    num, den = space.ranges[ratio.num], space.ranges[ratio.den]
    lo = max(ratio.low, num.low / den.high)
    hi = num.high / den.low if ratio.high is None else min(ratio.high, num.high / den.low)
    eps = 1e-9 * max(1.0, abs(lo), abs(hi))
    return (lo + eps if lo == ratio.low else lo), (hi - eps if hi == ratio.high else hi)


def _suggest_range(trial, key, rng):
    if rng.integer:
        low = math.ceil(rng.low)
        step = 2 if rng.odd else 1
        if rng.odd and low % 2 == 0:
            low += 1
        high = low + step * ((math.floor(rng.high) - low) // step)
        return trial.suggest_int(key, low, high, step=step)
    # 4 significant figures: the gains as a scenario file writes them, run as written
    return rng.clip(round_sig(trial.suggest_float(key, rng.low, rng.high, log=rng.log)))


def suggest(trial, space, base: dict) -> tuple[dict, str]:
    """(gains for ``trial`` from ``space``, the fixed fields from ``base``; "" or why the
    sample has no valid gains)."""
    values = dict(base)
    for key, rng in space.ranges.items():
        if space.ratio_of(key) is None:
            values[key] = _suggest_range(trial, key, rng)
    for ratio in space.ratios:
        rng, den = space.ranges[ratio.num], values[ratio.den]
        lo, hi = _bounds(space, ratio)
        u = trial.suggest_float(f"{ratio.num}/{ratio.den}", lo, hi,
                                log=rng.log or space.ranges[ratio.den].log)
        if rng.integer:
            found = rng.values_between(ratio.low * den,
                                       math.inf if ratio.high is None else ratio.high * den)
            if not found:
                return values, f"no {ratio.num} in its range meets {ratio.text()} at " \
                               f"{ratio.den} = {den}"
            values[ratio.num] = min(found, key=lambda v: (abs(v - u * den), v))
        else:
            values[ratio.num] = rng.clip(round_sig(u * den))
            if not ratio.holds(values[ratio.num], den):
                return values, f"no {ratio.num} in its range meets {ratio.text()} at " \
                               f"{ratio.den} = {den:g}"
    return values, ""


def start_params(space, start: dict) -> dict:
    """The trial parameters that give the gains ``start`` (enqueued as the first trial)."""
    params = {k: start[k] for k in space.ranges if space.ratio_of(k) is None}
    for ratio in space.ratios:
        params[f"{ratio.num}/{ratio.den}"] = start[ratio.num] / start[ratio.den]
    return params


def starting_points(scenario: Scenario, name: str) -> list[dict]:
    """The gains the search starts from: the scenario's (the letter's printed gains for its
    law, the shipped tuned ones for the others) and the law's design rule's, when it has
    one and they differ."""
    ctrl = controllers.get(name)
    own = scenario.gains(name).values()
    rule = {**own, **ctrl.design_rule(scenario)} if ctrl.design_rule else None
    return [own] + ([rule] if rule is not None and rule != own else [])


@dataclass
class Log:
    """A law's trials already stored (a resumed tune: number -> (gains, metrics), told to
    the sampler without a run) and where its new ones go (``record(name, number, trial,
    metrics)``, or None)."""

    stored: dict = field(default_factory=dict)
    record: Callable | None = None


def _run_phase(study, scenario, name, space, base, cap, objective, phase, n, trials,
               replay=(), evaluator=evaluate, progress=None, total=0, batch=BATCH,
               log: Log | None = None, first: int = 0, penalize: bool = False) -> list:
    """Tell ``study`` the ``replay`` trials' known results (no run), then ask, evaluate and
    tell ``n`` new trials, ``batch`` at a time (all asked before any is told: one call of
    ``evaluator``, one batch of lanes; the first batch ``first`` more: the enqueued
    starting points, which NSGA-II counts in no generation, so that the first batch is
    a whole generation with them); append them to ``trials``. A trial stored in
    ``log`` is told its stored metrics (it must ask the stored gains: a search is
    determined by its seed). ``penalize``: the study is told ``penalized`` values (a
    sampler without constraints). Returns the metrics of the new trials (for a later
    phase's replay)."""
    horizon = scenario.sim.horizon
    log = log or Log()

    def tell(t, number, values, metrics) -> Trial:
        trial = judge(number, values, metrics, cap, objective, horizon, phase,
                      scenario.metrics.chatter_tv_rate)
        t.set_user_attr("violations", [trial.violations[k] for k in CONSTRAINTS
                                       if k in trial.violations])
        study.tell(t, [penalized(trial)] if penalize else list(trial.objectives))
        return trial

    for params, values, metrics in replay:
        study.enqueue_trial(params)
        t = study.ask()
        suggest(t, space, base)                  # the enqueued parameters, registered
        tell(t, 0, values, metrics)
    new = []
    while len(new) < n:
        asked = [study.ask() for _ in range(min(batch + (first if not new else 0),
                                                n - len(new)))]
        points = [suggest(t, space, base) for t in asked]
        numbers = range(len(trials), len(trials) + len(asked))
        known = [_stored(log, name, k, values) for k, (values, _) in zip(numbers, points,
                                                                        strict=True)]
        todo = [p for (p, why), m in zip(points, known, strict=True) if not why and m is None]
        measured = iter(evaluator(scenario, name, todo) if todo else ())
        for t, k, (values, why), m in zip(asked, numbers, points, known, strict=True):
            fresh = m is None
            metrics = m if not fresh else ({"status": "invalid", "message": why} if why
                                           else next(measured))
            trial = tell(t, k, values, metrics)
            trials.append(trial)
            new.append((t.params, values, metrics))
            if fresh and log.record:
                log.record(name, k, trial, metrics)
        if progress:
            progress(len(trials), total)
    return new


def _stored(log: Log, name: str, number: int, values: dict) -> dict | None:
    """The stored metrics of trial ``number`` (None: not stored); a stored trial with other
    gains is one line (the store belongs to another search)."""
    if number not in log.stored:
        return None
    gains, metrics = log.stored[number]
    if gains != values:
        raise ConfigError(f"the stored trial {number} of {name} has gains {gains}, this "
                          f"search asks {values}: the store holds another search's trials")
    return metrics


def search(scenario: Scenario, name: str, cap, *, budget: int = BUDGET, seed: int = 0,
           objective: Objective | None = None,
           progress: Callable[[int, int], None] | None = None,
           evaluator: Callable = evaluate, log: Log | None = None,
           batch: int | None = None, step_check: bool = False) -> Tuned:
    """One law's search (module docstring): a third of the budget spread (NSGA-II's front
    for several objectives, a generation at a time; TPE for one, ``BATCH`` at a time), the
    rest CMA-ES on the first objective under the cap, warm-started from those trials, a
    generation at a time (no run repeated). ``batch``: trials asked at a time in both phases
    instead (1: one by one). ``step_check``: the tuned point must also be converged at
    the scenario's step (``choose``, ``step_converged``)."""
    optuna = _optuna()
    objective = objective or Objective()
    ctrl = controllers.get(name)
    starts = starting_points(scenario, name)
    if ctrl.space is None:
        return Tuned(name, scenario.gains(name).values(), ctrl.gains_origin, [], list(cap),
                     seed, "", starts[0])
    s = law_seed(seed, name)
    point = objective if objective.size == 1 else Objective(objective.names[:1])
    n_first = budget - math.floor(budget * (1.0 - FIRST_SHARE))
    trials: list[Trial] = []
    common = {"evaluator": evaluator, "progress": progress, "total": budget, "log": log}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sampler = sampler_for(objective, s, n_first)
        first = optuna.create_study(directions=["minimize"] * objective.size, sampler=sampler)
        for p in starts:
            first.enqueue_trial(start_params(ctrl.space, p))
        replay = _run_phase(first, scenario, name, ctrl.space, starts[-1], cap, objective,
                            "front" if objective.size > 1 else "explore", n_first, trials,
                            first=0 if batch else len(starts),
                            batch=batch or getattr(sampler, "population_size", BATCH),
                            **common)
        sources = warm_start(optuna, first, replay, scenario, cap, point)
        if sources:
            size = cma_population(len(sources[0].params))
            single = optuna.create_study(direction="minimize", sampler=cma_sampler(
                optuna, sources, s, size))
            single.add_trials(sources)        # the search space known from the first ask
            _run_phase(single, scenario, name, ctrl.space, starts[-1], cap, point, "point",
                       budget - n_first, trials, batch=batch or size, penalize=True,
                       **common)
        elif budget > n_first:
            single = optuna.create_study(direction="minimize",
                                         sampler=sampler_for(point, s, budget - n_first))
            _run_phase(single, scenario, name, ctrl.space, starts[-1], cap, point, "point",
                       budget - n_first, trials, replay, batch=batch or BATCH, **common)
    closing = " + CMA-ES" if sources else " + TPE" if budget > n_first else ""
    sampler = "NSGA-II front" + closing if objective.size > 1 else \
        "TPE" + (closing if sources else "")
    best, trials = choose(trials, functools.partial(step_converged, scenario, name)
                          if step_check else None)
    if best is None:
        stepped = sum("step" in t.violations for t in trials)
        origin = ((f"kept: the {stepped} best feasible trials within the cap are not "
                   f"converged at the step" if stepped else
                   f"kept: none of {len(trials)} trials feasible within the cap")
                  + f" ({sampler} seed {seed})")
        values = starts[0]
    else:
        origin = (f"tuned: {sampler} seed {seed}, {sum(t.feasible for t in trials)} of "
                  f"{len(trials)} feasible")
        values = best.values
    return Tuned(name, values, origin, trials, list(cap), seed, sampler, starts[0],
                 best.number if best else None)


def select(trials: list[Trial]) -> Trial | None:
    """The tuned trial: feasible, within the cap, the smallest first objective."""
    fit = [t for t in trials if t.feasible and t.within_cap]
    return min(fit, key=lambda t: (t.objectives[0], t.number)) if fit else None


def choose(trials: list[Trial], check: Callable | None) -> tuple[Trial | None, list]:
    """(the tuned trial, the trials with the step violation set): ``select``'s order, the
    first whose ``check(values)`` (the step-halving check) says "" -- a candidate that
    fails it breaks the "step" constraint and the next is tried, at most ``STEP_TRIES``."""
    trials = list(trials)
    for _ in range(STEP_TRIES if check else 1):
        best = select(trials)
        why = check(best.values) if best is not None and check else ""
        if not why:
            return best, trials
        trials[trials.index(best)] = replace(best, violations={**best.violations, "step": 1.0},
                                      message=why)
    return None, trials


def step_converged(scenario: Scenario, name: str, values: dict) -> str:
    """"" when the run with ``values`` is converged at the scenario's step (the suite's
    criterion: halving dt moves max|x1| after T_s by under ``STEP_CHANGE`` and q by under
    ``STEP_Q`` rad, with the same status; and the torque's TV rate by under ``STEP_TV``),
    on the whole horizon and on its first ``STEP_HORIZON`` s (the suite's own check: there
    the faults' window after T_s weighs most); and over the whole horizon the loop's
    bandwidth times dt under ``STEP_RADIUS``; else why not (one line)."""
    tuned = with_gains(scenario, name, **values)
    horizons = [None] + ([STEP_HORIZON] if STEP_HORIZON < scenario.sim.horizon else [])
    for horizon in horizons:
        sc = tuned if horizon is None else tuned.with_overrides([f"sim.horizon={horizon!r}"])
        run = simulate(sc, name)
        rep = convergence_check(sc, base=run)
        if not (rep.status[0] == rep.status[1] and rep.relative_change < STEP_CHANGE
                and rep.max_state_difference < STEP_Q
                and not rep.tv_rate_change >= STEP_TV):     # nan (no rate): not judged
            return (f"not converged at the step over {sc.sim.horizon:g} s: "
                    + rep.describe())
        omega = local_bandwidth(run)["omega_max"] if horizon is None else None
        if omega is not None and omega * sc.sim.dt >= STEP_RADIUS:
            return (f"not resolved by the step: the closed loop's bandwidth omega_max = "
                    f"{omega:.3g} rad/s gives omega dt = {omega * sc.sim.dt:.2f} >= "
                    f"{STEP_RADIUS} (outside RK4's stability region)")
    return ""


def feasible_for_front(t: dict, cap) -> bool:
    """A trial document on the front's terms: every constraint but the cap met, and the
    peak within ``FRONT_CAP`` times the cap (a trial of the point phase is judged against
    the cap itself)."""
    peak = t.get("peak") or []
    return (all(v <= 0 for k, v in t["violations"].items() if k != "cap")
            and bool(peak) and None not in peak
            and all(p <= FRONT_CAP * c * (1 + 1e-9) for p, c in zip(peak, cap, strict=True)))


def reference_cap(scenario: Scenario, on_compile=None) -> tuple[list, dict]:
    """(the peak |tau_i| of the letter's law with the scenario's gains, its metrics)."""
    metrics = simulate(scenario, REFERENCE, on_compile=on_compile).metrics
    return list(metrics["max_abs_torque"]), metrics


def tune(scenario: Scenario, names=None, *, budget: int = BUDGET, seed: int = 0,
         objective: Objective | None = None, jobs: int | None = None,
         progress: Callable[[str, int, int], None] | None = None,
         on_compile=None, lanes: int | None = None, stored: dict | None = None,
         record: Callable | None = None) -> list[Tuned]:
    """Every law of ``names`` (default: every registered one, the letter's included) tuned
    with the same budget (module docstring); ``jobs`` laws side by side (default: every
    core; each law's search is sequential, so the result does not depend on ``jobs``).
    ``lanes``: the trials of a batch run as lanes of the batch engine (``batching``);
    None: one run at a time. ``stored``: per law, its trials already stored (``Log``),
    told without a run; ``record(name, number, trial, metrics)``: called in this process
    with every new trial (after each batch with one job, after each law with several)."""
    check_budget(budget, seed)
    _optuna()                                  # a missing extra is one line, before any run
    objective = objective or Objective()
    names = list(names or controllers.names())
    tasks = [n for n in names if controllers.get(n).space is not None]
    compile_all(scenario, list(dict.fromkeys([REFERENCE, *names])), on_compile,
                batch=[(scenario, n) for n in tasks] if lanes else (), lanes=lanes or 1)
    cap, ref_metrics = reference_cap(scenario, on_compile)
    objective.values(ref_metrics)              # a user's objective checked before tuning
    if jobs is None:
        from ..studies.executor import default_jobs

        jobs = default_jobs()
    jobs = max(1, min(jobs, len(tasks) or 1))
    stored = stored or {}
    settings = {"budget": budget, "seed": seed, "objective": objective,
                "evaluator": evaluator_for(lanes), "step_check": True}
    done = {}
    if jobs == 1:
        for n in tasks:
            done[n] = search(scenario, n, cap, **settings,
                             progress=(lambda d, t, n=n: progress(n, d, t)) if progress
                             else None, log=Log(stored.get(n, {}), record))
    else:
        # fork: the workers inherit the compiled loop and the laws loaded from files; their
        # trials come back with their search and are recorded here (one writer)
        with ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork")) as pool:
            futures = {n: pool.submit(_search_with_metrics, scenario, n, cap, settings,
                                      stored.get(n, {})) for n in tasks}
            for n in futures if progress else ():
                progress(n, 0, budget)
            for n, fut in futures.items():
                done[n], fresh = fut.result()
                for number, trial, metrics in fresh if record else ():
                    record(n, number, trial, metrics)
                if progress:
                    progress(n, budget, budget)
    return [done.get(n) or search(scenario, n, cap, **settings) for n in names]


def _search_with_metrics(scenario, name, cap, settings, stored) -> tuple:
    """A worker's ``search``: (its result, its new trials as (number, trial, metrics))."""
    fresh = []
    found = search(scenario, name, cap, **settings,
                   log=Log(stored, lambda _n, k, trial, metrics: fresh.append(
                       (k, trial, metrics))))
    return found, fresh


# ---------------------------------------------------------------------- TOML
def toml_section(name: str, gains, note: str = "") -> str:
    """A ``[controllers.<name>]`` section of a scenario file."""
    head = f"[controllers.{name}]" + (f"    # {note}" if note else "")
    lines = [head]
    for key, value in as_table(gains).items():
        lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return str(value)


def update_sections(text: str, sections: dict[str, str]) -> str:
    """Replace (or append) the ``[controllers.<name>]`` sections of a scenario file's text,
    leaving everything else, comments included, untouched."""
    for name, body in sections.items():
        pattern = re.compile(rf"^\[controllers\.{re.escape(name)}\][^\n]*\n(?:(?!\[)[^\n]+\n)*\n?",
                             re.MULTILINE)
        if pattern.search(text):
            text = pattern.sub(lambda _m, b=body: b + "\n", text, count=1)
        else:
            marker = re.search(r"^(?:#[^\n]*\n)*\[sim\]", text, re.MULTILINE)
            at = marker.start() if marker else len(text)
            text = text[:at] + body + "\n" + text[at:]
    return text
