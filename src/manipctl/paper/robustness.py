"""The comparison's robustness columns and the runs behind the claims that can fail, run as
studies (``manipctl.studies``) on the local cores.

For one scenario (one plant model):

- ``sampled``    every law under zero-order-hold sampling at ``SAMPLING_RATE`` (1 kHz; not
  for MuJoCo as the plant, which runs sampled at the scenario's own rate);
- ``montecarlo`` every law over ``DRAWS`` draws of the scenario's ``[montecarlo]`` (the
  same seeded draws for every law: common random numbers), summarized as the number of draws
  in which it kept the funnel (the studies' ``funnel_kept``: status "ok");
- ``ladder``     the letter's law at every rate of ``LADDER`` (the highest rate at which it
  leaves the funnel or diverges is what the funnel claim reports; not for MuJoCo either);
- ``apriori``    the letter's law for every (rho_T, T_s) of ``APRIORI_RHO_T`` x
  ``APRIORI_T_S``, everything else unchanged (the 'a-priori' claim: the specification is a
  free choice, so it is checked at several); a setting whose run leaves the funnel (or
  diverges) is run again at dt/2 and dt/4 (``REFINE``, ``refined``: recorded every step, and
  cheap, since such a run stops where it leaves): whether its exit and its peak torque move
  with the step says whether the law or the integrator is at its limit there (not for
  MuJoCo as the plant, which steps its model's own timestep);
- ``long_run``   the letter's law over ``LONG_HORIZON`` s (the funnel claim's horizon), at the
  scenario's step and at half of it (``long_run_fine``): the law's adaptive gain, hence its
  loop's bandwidth, grows without bound, and a fixed step resolves it only up to a point, so
  a long run that leaves the funnel at dt but not at dt/2 has met the integrator's limit, not
  the law's.

Each group is one study in a temporary folder (its store is read back and dropped): the runs
are the studies' own (``studies.spec.run_one``), each seeded and replayable from the
resolved scenario. Records are decimated (``RECORD_EVERY``, ``MONTECARLO_RECORD_EVERY``): the
columns need the status, the funnel and the error after T_s, not the torque's fine grain.

Layer: ``manipctl.paper`` (beside ``bandwidth``, ``plots`` and ``verdicts``); imports
``manipctl.studies`` and ``simulation.batch`` (the batch choice), nothing of the paper. Used
by ``compare.run_study``, the report and its tables.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..simulation.batch import batch_choice
from ..studies import builders, study
from ..studies.executor import default_jobs
from ..studies.spec import StudySpec
from ..studies.store import Store

SAMPLING_RATE = 1000.0
LADDER = (10000.0, 5000.0, 2000.0, 1000.0, 500.0)
APRIORI_RHO_T = (0.001, 0.01, 0.05)
APRIORI_T_S = (0.5, 1.0, 2.0)
LONG_HORIZON = 40.0
#: the steps (dt / k) an a-priori setting that left the funnel is run at again
REFINE = (1, 2, 4)
DRAWS = 100
RECORD_EVERY = 10
MONTECARLO_RECORD_EVERY = 100


@dataclass(frozen=True)
class Robustness:
    """What the robustness studies gave for one scenario (metrics dictionaries as stored)."""

    sampled: dict = field(default_factory=dict)       # label -> metrics at SAMPLING_RATE
    montecarlo: dict = field(default_factory=dict)    # label -> {"kept", "runs", ...}
    ladder: dict = field(default_factory=dict)        # rate (Hz) -> metrics of the reference
    apriori: list = field(default_factory=list)       # {"rho_T", "T_s", "metrics"}
    long_run: dict | None = None                      # metrics of the reference over 40 s
    long_run_fine: dict | None = None                 # the same at dt/2
    draws: int = 0
    seconds: dict = field(default_factory=dict)
    montecarlo_engine: str | None = None              # how the draws ran, and why

    def document(self) -> dict:
        return {"sampling_rate_hz": SAMPLING_RATE, "sampled": self.sampled,
                "montecarlo": {"draws": self.draws, "laws": self.montecarlo,
                               "engine": self.montecarlo_engine},
                "ladder": {f"{rate:g}": m for rate, m in self.ladder.items()},
                "apriori": self.apriori, "long_horizon_s": LONG_HORIZON,
                "long_run": self.long_run, "long_run_half_step": self.long_run_fine,
                "wall_time_s": self.seconds}


def _rate(rate: float) -> str:
    return str(int(rate)) if float(rate).is_integer() else repr(float(rate))


def _run(spec: StudySpec, progress, jobs, on_compile=None) -> list[dict]:
    """The rows of ``spec`` run in a temporary study folder."""
    spec.validate()
    with tempfile.TemporaryDirectory(prefix="manipctl-compare-") as tmp:
        out = Path(tmp) / "study"
        study.run(spec, out, jobs=jobs, progress=progress, figures=False,
                  on_compile=on_compile)
        with Store(out) as store:
            return store.rows()


def run(scenario, names, reference: str = "ftnhc-ppc", draws: int = DRAWS,
        jobs: int | None = None,
        progress: Callable[[str, int, int], None] | None = None,
        on_compile=None) -> Robustness:
    """The robustness studies of ``names`` (controller names) on ``scenario``; the ladder,
    a-priori and long runs only when ``reference`` is among them; no Monte Carlo when
    ``draws`` is 0 or the scenario declares no [montecarlo]."""
    table = scenario.to_table()
    names = tuple(names)
    laws = builders.law_sources(names)
    seconds = {}

    def tick(what):
        return (lambda done, total: progress(what, done, total)) if progress else None

    # MuJoCo as the plant is itself sampled, at the scenario's rate (a whole number of its
    # steps): the sampling column and the ladder are the compiled loop's
    sampling = scenario.plant.engine != "mujoco"
    sampled = {}
    if sampling:
        start = time.perf_counter()
        rows = _run(StudySpec(kind="sampling", scenario=table, controllers=names,
                              points=((f"control.rate_hz={_rate(SAMPLING_RATE)}",),),
                              grid=(("control.rate_hz", (_rate(SAMPLING_RATE),)),),
                              record_every=RECORD_EVERY, laws=laws),
                    tick(f"{_rate(SAMPLING_RATE)} Hz sampling"), jobs, on_compile)
        sampled = {r["controller"]: _metrics(r) for r in rows}
        seconds["sampled"] = time.perf_counter() - start

    ladder, apriori, long_run, long_fine = {}, [], None, None
    if reference in names:
        start = time.perf_counter()
        rates = [r for r in LADDER if r != SAMPLING_RATE] if sampling else []
        settings = [(rho_t, t_s) for rho_t in APRIORI_RHO_T for t_s in APRIORI_T_S]
        points = ([(f"control.rate_hz={_rate(r)}",) for r in rates]
                  + [(f"ppf.rho_T={rho_t!r}", f"ppf.T_s={t_s!r}") for rho_t, t_s in settings]
                  + [(f"sim.horizon={LONG_HORIZON!r}",),
                     (f"sim.horizon={LONG_HORIZON!r}", f"sim.dt={scenario.sim.dt / 2!r}")])
        rows = _run(StudySpec(kind="sweep", scenario=table, controllers=(reference,),
                              points=tuple(points), record_every=RECORD_EVERY, laws=laws),
                    tick(f"{reference}: sampling ladder, a-priori settings, "
                         f"{LONG_HORIZON:g} s"), jobs, on_compile)
        by_point = {r["point"]: _metrics(r) for r in rows}
        ladder = {r: by_point[i] for i, r in enumerate(rates)}
        if SAMPLING_RATE in LADDER and sampling:
            ladder[SAMPLING_RATE] = sampled[reference]
        ladder = dict(sorted(ladder.items(), reverse=True))
        apriori = [{"rho_T": rho_t, "T_s": t_s, "metrics": by_point[len(rates) + i]}
                   for i, (rho_t, t_s) in enumerate(settings)]
        for item in apriori:
            # MuJoCo as the plant steps its model's own timestep: no refinement there
            if sampling and not (item["metrics"].get("status") == "ok"
                                 and item["metrics"].get("horizon_reached")):
                item["refined"] = refined(scenario, reference, item["rho_T"], item["T_s"])
        long_run, long_fine = by_point[len(points) - 2], by_point[len(points) - 1]
        seconds["reference"] = time.perf_counter() - start

    montecarlo, engine_line = {}, None
    if draws and scenario.montecarlo:
        start = time.perf_counter()
        # the lock-step batch engine where it wins (decided from the shape: the draws, the
        # laws, the cores and what is compiled already), else one run at a time
        lanes, engine_line = batch_choice(scenario, names, draws, jobs or default_jobs())
        rows = _run(StudySpec(kind="montecarlo", scenario=table, controllers=names,
                              draws=draws, record_every=MONTECARLO_RECORD_EVERY, laws=laws,
                              batch=min(lanes, draws) if lanes else 0),
                    tick(f"Monte Carlo, {draws} draws"), jobs, on_compile)
        for name in names:
            mine = [r for r in rows if r["controller"] == name]
            simulated = [r for r in mine if r["metrics"] is not None]
            failures = [r["time_to_failure"] for r in simulated
                        if r["time_to_failure"] is not None]
            montecarlo[name] = {
                "runs": len(mine), "simulated": len(simulated),
                "kept": sum(1 for r in simulated if r["funnel_kept"]),
                "diverged": sum(1 for r in simulated if r["status"] == "diverged"),
                "earliest_failure": min(failures) if failures else None}
        seconds["montecarlo"] = time.perf_counter() - start
    return Robustness(sampled=sampled, montecarlo=montecarlo, ladder=ladder, apriori=apriori,
                      long_run=long_run, long_run_fine=long_fine,
                      draws=draws if montecarlo else 0, seconds=seconds,
                      montecarlo_engine=engine_line)


def refined(scenario, reference: str, rho_t: float, t_s: float) -> list[dict]:
    """The letter's law at the a-priori setting (rho_T, T_s) at dt/k for k of ``REFINE``
    (nested grids, recorded every step): per step its status, exit (the first instant
    outside the funnel, or where it stopped) and worst-joint peak |tau| (N m; None for a
    run stopped before it recorded one)."""
    from ..metrics import worst_joint
    from ..simulation import simulate

    sc = scenario.with_overrides([f"ppf.rho_T={rho_t!r}", f"ppf.T_s={t_s!r}"])
    out = []
    for k in REFINE:
        m = simulate(sc, reference, refine=k, record_every=1).metrics
        exit_time = m.get("first_violation_time")
        out.append({"dt": sc.sim.dt / k, "status": m["status"],
                    "exit": m["final_time"] if exit_time is None else exit_time,
                    "peak": worst_joint(m["max_abs_torque"], missing="none")})
    return out


def _metrics(row: dict) -> dict:
    """A stored run's metrics, or its status and error when it has none."""
    if row["metrics"] is not None:
        return row["metrics"]
    return {"status": "error", "horizon_reached": False, "error": row.get("error")}
