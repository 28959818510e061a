"""The comparison study of the letter's Section IV and the gamma study of Figs. 9-10.

Every controller runs on the identical scenario (plant, uncertainty, disturbance, faults,
initial state, integrator, step). One controller failing -- leaving the funnel, diverging,
chattering, or raising -- is recorded as its outcome; the study goes on. The outcome is the
run's status (``"ok"``, ``"left_funnel"``, ``"diverged"``: the core's one field), or
``"error"`` when the run raised; chattering is a flag of its own.

Beyond the core's metrics, each entry carries what the comparison needs to be fair
(``comparison_metrics``): the control energy over [0, T_s) and over [T_s, end], whether the
run meets the letter's specification (kept the funnel to the horizon and ends within rho_T
after T_s), and the local bandwidth of its closed loop (``bandwidth``). The ranking is the
Pareto front over ``ranking.OBJECTIVES`` (``ranking.pareto``), not one order; the robustness
columns (sampling, Monte Carlo) come from ``robustness``; ``write_study`` writes metrics.json
and the figures (``plots``, ``figures.letter_figures``).

Layer: ``manipctl.paper``, above ``ranking``, ``plots``, ``bandwidth`` and ``robustness``;
imports the core (controllers, scenario, simulation, metrics, figures, io), never the report
or the claims. Used by ``tuning``, the report and the ``compare`` command.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .. import controllers
from ..config import as_table
from ..metrics import FAULT_WINDOW, after, weights
from ..scenario import Scenario
from ..simulation import compile_all, simulate
from .ranking import OBJECTIVES, layer_of, pareto, why_not_ranked

#: The gammas of the Figs. 9-10 study (the gain condition on k0 does not involve gamma).
GAMMAS = (0.2, 0.4, 0.8, 1.6)
@dataclass(frozen=True)
class Entry:
    """One run of the study: a label, the controller (its name) and its scenario; the
    result (None if it raised) and its outcome. ``law`` is the controller (configured)
    that ran; ``extra`` the comparison's own metrics of the run (``comparison_metrics``)."""

    label: str
    controller: str
    scenario: Scenario
    result: object | None
    outcome: str
    message: str = ""
    law: object | None = None
    extra: dict = field(default_factory=dict)

    @property
    def metrics(self) -> dict:
        return self.result.metrics if self.result is not None else {"status": "error"}

    def document(self) -> dict:
        """The metrics.json entry: the keys of ``run``, the comparison's own metrics, the
        outcome and where the gains come from."""
        doc = {**self.metrics, **self.extra}
        doc["outcome"] = self.outcome
        doc["controller"] = self.controller
        if self.law is not None:
            doc["family"] = self.law.controller.family or self.controller
        if self.law is not None:
            doc["gains_origin"] = origin(self.law, self.scenario)
        if self.message:
            doc["message"] = self.message
        return doc


def origin(law, scenario: Scenario) -> str:
    """Where the gains of ``law`` (configured) on ``scenario`` come from: the controller's
    own ``gains_origin`` when they are its shipped defaults, "design rule" when they are
    what its design rule gives for this scenario, else "scenario" (set there)."""
    ctrl = law.controller
    if law.gains == ctrl.gains():
        return ctrl.gains_origin
    if ctrl.design_rule is not None and law.gains == ctrl.make_gains(ctrl.design_rule(scenario)):
        return "design rule"
    return "scenario (not the law's shipped gains)"


def conditions_of(controller):
    """A law's design conditions that depend on the scenario: ``conditions(scenario,
    gains)`` in its module (ConfigError naming the key when they fail), or None."""
    module = sys.modules.get(getattr(controller.law, "py_func", controller.law).__module__)
    return getattr(module, "conditions", None)


def check_conditions(scenario: Scenario, names) -> None:
    """Every law of ``names`` meets its own design conditions on ``scenario``."""
    for name in names:
        law = controllers.resolve(name, scenario)
        check = conditions_of(law.controller)
        if check is not None:
            check(scenario, law.gains)


def comparison_metrics(result) -> dict:
    """The comparison's own metrics of a run (module docstring)."""
    from . import bandwidth

    sc = result.scenario
    t, tau = result.t, result.tau
    wt = weights(t, result.final_time)
    late = after(t, sc.settle_time())
    energy = wt[:, None] * tau**2

    def window(mask):
        return energy[mask].sum(axis=0).tolist() if mask.any() else [None] * tau.shape[1]

    m = result.metrics
    rho_t = sc.funnel_table(result.dof)[:, 2]
    err = m["max_abs_error_after_Ts"]
    meets = bool(m["status"] == "ok" and m["horizon_reached"] and None not in err
                 and all(e < r for e, r in zip(err, rho_t, strict=True)))
    return {"control_energy_transient": window(~late),
            "control_energy_steady": window(late),
            "meets_specification": meets,
            "time_within_2rhoT": time_within(result, 2.0 * rho_t),
            **bandwidth.local_bandwidth(result)}


def time_within(result, band) -> list:
    """Per joint, the time from which |x1_i| <= band_i to the end of the run (0 if always;
    None if it ends outside, or the run did not reach the horizon)."""
    e, t = np.abs(result.e), result.t
    out = []
    for i in range(e.shape[1]):
        outside = np.flatnonzero(e[:, i] > band[i])
        if not result.horizon_reached or (outside.size and outside[-1] == t.size - 1):
            out.append(None)
        else:
            out.append(float(t[outside[-1] + 1]) if outside.size else 0.0)
    return out


def window_error(result, start: float, length: float = FAULT_WINDOW) -> list:
    """Per joint, max |x1_i| over [start, start + length) (None where no sample)."""
    mask = (result.t >= start - 1e-12) & (result.t < start + length)
    if not mask.any():
        return [None] * result.dof
    return np.max(np.abs(result.e[mask]), axis=0).tolist()


def run_one(scenario: Scenario, controller, label: str | None = None, *,
            on_compile=None) -> Entry:
    """Run ``controller`` (a name, a Controller or a configured one) on ``scenario``
    (``on_compile``: see ``engine.first_call``)."""
    law = controllers.resolve(controller, scenario)
    label = label or law.name
    try:
        result = simulate(scenario, law, on_compile=on_compile)
        extra = comparison_metrics(result)
    except Exception as err:  # noqa: BLE001 - one controller never stops the study
        msg = f"{type(err).__name__}: {err}"
        return Entry(label, law.name, scenario, None, "error",
                     msg + " | " + traceback.format_exc(limit=1).strip().splitlines()[-1],
                     law=law)
    return Entry(label, law.name, scenario, result, result.status, law=law, extra=extra)


def compare(scenario: Scenario, laws=None,
            progress: Callable[[str], None] | None = None, *,
            on_compile=None) -> list[Entry]:
    """Run every controller in ``laws`` (names, Controllers or configured controllers;
    default: every registered one) on ``scenario``."""
    out = []
    for law in [controllers.resolve(c, scenario) for c in (laws or controllers.names())]:
        if progress:
            progress(law.name)
        out.append(run_one(scenario, law, on_compile=on_compile))
    return out


def with_gains(scenario: Scenario, name: str, **values) -> Scenario:
    """``scenario`` with some gains of controller ``name`` replaced (validated)."""
    ctrl = controllers.get(name)
    gains = ctrl.make_gains({**scenario.gains(name).values(), **values})
    return scenario.with_controllers({**scenario.controllers, name: gains})


def gamma_study(scenario: Scenario, gammas=GAMMAS, controller: str = "ftnhc-ppc",
                progress: Callable[[str], None] | None = None, reuse=(), *,
                on_compile=None) -> list[Entry]:
    """``controller`` (the letter's law) for each gamma, everything else unchanged.
    ``reuse``: entries already run on ``scenario`` (``compare``'s); a gamma that leaves the
    gains as they are reuses ``controller``'s entry instead of simulating it again."""
    same = next((e for e in reuse if e.controller == controller and e.label == controller
                 and e.scenario is scenario), None)
    base = scenario.gains(controller).values()
    out = []
    for g in gammas:
        label = f"gamma={g:g}"
        sc = with_gains(scenario, controller, gamma=float(g))
        if same is not None and sc.gains(controller).values() == base:
            out.append(replace(same, label=label))
            continue
        if progress:
            progress(label)
        out.append(run_one(sc, controller, label, on_compile=on_compile))
    return out


def variants(scenario: Scenario, *, on_compile=None) -> list[Entry]:
    """Extra runs the report discusses: NTSM with the source's pure sgn (phi = 0)."""
    out = []
    if "ntsm-feng2002" in controllers.registry():
        out.append(run_one(with_gains(scenario, "ntsm-feng2002", phi=0.0), "ntsm-feng2002",
                           "ntsm-feng2002 (sgn, phi=0)", on_compile=on_compile))
    return out


#: the longer horizon of the gamma study (the 'l2' claim's ratio depends on the horizon)
L2_HORIZON = 20.0


def fault_free(scenario: Scenario, names, *, on_compile=None) -> dict:
    """label -> per joint max|x1| in the fault window (the 1 s after the last fault onset)
    of each law's run on ``scenario`` without its faults: the denominator of the fault
    sensitivity ('faults' claim). Empty when the scenario has no faults."""
    from ..metrics import fault_onsets

    onsets = fault_onsets(scenario)
    if not onsets:
        return {}
    clean = scenario.with_overrides(["faults.effectiveness=[]", "faults.additive=[]"])
    out = {}
    for name in names:
        entry = run_one(clean, name, on_compile=on_compile)
        if entry.result is not None and entry.result.horizon_reached:
            out[entry.label] = window_error(entry.result, onsets[-1])
    return out


def timed(fn, *args, **kwargs):
    start = time.perf_counter()
    value = fn(*args, **kwargs)
    return value, time.perf_counter() - start


@dataclass(frozen=True)
class Study:
    """The comparison, its robustness studies and the gamma study on one scenario (one
    plant model)."""

    scenario: Scenario
    entries: list
    gammas: list
    variants: list
    seconds: dict
    convergence: dict = field(default_factory=dict)   # label -> ConvergenceReport.as_dict()
    robustness: object | None = None                  # robustness.Robustness
    gamma_long: list = field(default_factory=list)    # the gamma study over L2_HORIZON
    faultless: dict = field(default_factory=dict)     # label -> fault window's max|x1|,
                                                      # the same run without the faults

    @property
    def model(self) -> str:
        return self.scenario.plant.model

    def _doc(self, e: Entry) -> dict:
        """An entry's metrics.json item: ``Entry.document`` plus its convergence check."""
        doc = e.document()
        if e.label in self.convergence:
            doc["convergence"] = self.convergence[e.label]
        return doc

    def document(self) -> dict:
        """metrics.json: one entry per controller under "controllers" (the keys of ``run``,
        the comparison's metrics, outcome, gains origin), the Pareto layers, the robustness
        studies, the gamma study and the variants."""
        docs = {e.label: e.document() for e in self.entries}
        layers, rest = pareto(docs)
        return {
            "scenario": self.scenario.name,
            "plant": {"model": self.model},
            "control": {"rate_hz": self.scenario.control.rate_hz},
            "controllers": {e.label: self._doc(e) for e in self.entries},
            "pareto": {"objectives": [label for label, _ in OBJECTIVES], "layers": layers,
                       "not_ranked": {k: why_not_ranked(k, docs) for k in rest}},
            "robustness": self.robustness.document() if self.robustness else None,
            "gamma_study": {e.label: self._doc(e) for e in self.gammas},
            "gamma_study_long": {e.label: e.document() for e in self.gamma_long},
            "fault_window_without_faults": self.faultless,
            "variants": {e.label: self._doc(e) for e in self.variants},
            "gains": {e.controller: {"values": as_table(e.scenario.gains(e.controller)),
                                     "origin": origin(e.law, e.scenario)}
                      for e in self.entries if e.law is not None},
            "wall_time_s": self.seconds,
        }


def convergence(entries, *, on_compile=None) -> dict:
    """simulation.convergence_check (dt against dt/2) for every entry with a result."""
    from ..simulation import convergence_check

    out, checked = {}, {}
    for e in entries:
        if e.result is None:
            continue
        if id(e.result) not in checked:          # a reused entry (gamma study) is checked once
            try:
                checked[id(e.result)] = convergence_check(
                    e.scenario, base=e.result, on_compile=on_compile).as_dict()
            except Exception as err:  # noqa: BLE001 - reported, never fatal
                checked[id(e.result)] = {"error": f"{type(err).__name__}: {err}"}
        out[e.label] = checked[id(e.result)]
    return out


def run_study(scenario: Scenario, names=None, gammas=GAMMAS, check_convergence: bool = False,
              progress: Callable[[str], None] | None = None, draws: int | None = None,
              robust: bool = True, jobs: int | None = None,
              study_progress: Callable[[str, int, int], None] | None = None,
              on_compile=None) -> Study:
    """The comparison of ``names`` on ``scenario``: the runs, the robustness studies
    (``robust``; ``draws`` Monte Carlo draws, default ``robustness.DRAWS``), the gamma study,
    the variants and, with ``check_convergence``, the step-halving checks. ``progress(label)``
    before each of the comparison's own runs, ``progress("")`` once they are done (they run
    beside the robustness studies); ``study_progress(what, done, total)`` for the studies;
    ``on_compile`` around a first compilation (``engine.first_call``)."""
    from . import robustness

    names = [controllers.resolve(c, scenario).name for c in (names or controllers.names())]
    # every part the runs need (the arm's loop, each law's entry), compiled side by side
    # before the first run, announced once
    compile_all(scenario, names, on_compile)

    def here():
        entries, t1 = timed(compare, scenario, names, progress, on_compile=on_compile)
        gamma_entries, t2 = timed(gamma_study, scenario, gammas, progress=progress,
                                  reuse=entries, on_compile=on_compile
                                  ) if gammas else ([], 0.0)
        extra, t3 = timed(variants, scenario, on_compile=on_compile)
        long_gammas, t4 = timed(gamma_study, scenario.with_overrides(
            [f"sim.horizon={max(L2_HORIZON, scenario.sim.horizon):g}"]), gammas,
            progress=progress, on_compile=on_compile) if gammas else ([], 0.0)
        clean, t5 = timed(fault_free, scenario, names, on_compile=on_compile)
        if progress:
            progress("")
        return entries, gamma_entries, extra, long_gammas, clean, {
            "controllers": t1, "gamma_study": t2, "variants": t3, "gamma_study_long": t4,
            "fault_free": t5}

    robust_result = None
    if robust:
        # the studies' workers and this process's own runs side by side: the main thread
        # drives the studies (their worker processes are tied to it), a thread runs the
        # comparison's own runs meanwhile
        done: dict = {}

        def in_thread():
            try:
                done["value"] = here()
            except BaseException as err:  # noqa: BLE001 - raised again in the caller
                done["error"] = err

        worker = threading.Thread(target=in_thread, name="manipctl-compare", daemon=True)
        worker.start()
        robust_result, robust_s = timed(
            robustness.run, scenario, names,
            draws=robustness.DRAWS if draws is None else draws, jobs=jobs,
            progress=study_progress, on_compile=on_compile)
        worker.join()
        if "error" in done:
            raise done["error"]
        entries, gamma_entries, extra, long_gammas, clean, seconds = done["value"]
        seconds["robustness"] = robust_s
    else:
        entries, gamma_entries, extra, long_gammas, clean, seconds = here()
    checks = {}
    if check_convergence:
        checks, seconds["convergence_check"] = timed(convergence,
                                                     entries + gamma_entries + extra,
                                                     on_compile=on_compile)
    return Study(scenario, entries, gamma_entries, extra, seconds, checks, robust_result,
                 long_gammas, clean)


def plotted(entries) -> list:
    """Entries worth overlaying: every result with samples (a run that stopped early, or
    diverged, is drawn up to where it stopped)."""
    return [e for e in entries if e.result is not None and e.result.t.size
            and e.outcome != "error"]


def write_study(directory, study: Study, figures: bool = True, formats=("png",),
                dpi: float = 150, highlight=()) -> dict:
    """metrics.json, figures/ (Figs. 1-10 overlaid) and gamma/ under ``directory``
    (an existing staging directory), the figures in every format of ``formats`` (png or
    svg first: the HTML report embeds the first); ``highlight``: the controllers Figs.
    1-10 draw in colour over the others in grey. Returns the figure paths, relative to
    it."""
    from pathlib import Path

    from .. import io
    from ..figures import letter_figures
    from .plots import comparison_figures, gamma_figures

    directory = Path(directory)
    io.write_json(directory / "metrics.json", study.document())
    io.write_text(directory / "scenario.toml",
                  study.scenario.to_toml(lambda s: s.save(directory)))
    paths: dict = {"letter": [], "gamma": {}, "comparison": {}}
    if figures:
        files = comparison_figures(study.entries, layer_of(study.entries),
                                   directory / "figures", formats=formats, dpi=dpi)
        paths["comparison"] = {k: Path(f).relative_to(directory).as_posix()
                               for k, f in files.items()}
        shown = plotted(study.entries)
        if shown:
            # Figs. 9-10 with one performance vector for every law, as the table's L2 ratio
            files = letter_figures([e.result for e in shown], directory / "figures",
                                   labels=[e.label for e in shown], formats=formats, dpi=dpi,
                                   common_performance=True, highlight=highlight)
            paths["letter"] = [Path(f).relative_to(directory).as_posix() for f in files]
        if study.gammas:
            files = gamma_figures(study.gammas, directory / "gamma", formats=formats, dpi=dpi)
            paths["gamma"] = {k: Path(f).relative_to(directory).as_posix()
                              for k, f in files.items()}
    return paths
