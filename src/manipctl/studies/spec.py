"""A study: a base scenario, grid points, draws and controllers, and how one run is built.

Runs are enumerated point-major, then draw, then controller:
    run = (point * draws + draw) * len(controllers) + controller_index
Draw k of every point and controller uses the same seed, SeedSequence([seed, k]) (common
random numbers: controllers and grid points are compared on the same plants). A study with
``draws = 0`` runs the base scenario of each point once, undrawn.

Layer: ``manipctl.studies``, above ``seeds``; imports the simulation layer (``simulation``,
``batch``), ``engine``, ``scenario``, ``controllers`` and ``io``. Used by every other module of
``studies`` and the paper.
"""

from __future__ import annotations

import base64
import copy
import functools
import json
import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from .. import controllers as _controllers
from ..errors import ConfigError, ManipctlError
from ..io import clean_json
from ..scenario import keypath, montecarlo, trajectories
from ..scenario.scenario import from_table, redrawn, sections_of
from . import seeds

KINDS = ("montecarlo", "sweep", "sampling")
#: instants of the stored (decimated) error trajectory of every run
ENVELOPE_POINTS = 501


@dataclass(frozen=True)
class StudySpec:
    kind: str
    scenario: dict                     # the resolved base scenario table
    controllers: tuple[str, ...]
    points: tuple[tuple[str, ...], ...] = ((),)   # overrides ("key=value") per grid point
    grid: tuple[tuple[str, tuple[str, ...]], ...] = ()   # (key, values) of a sweep
    draws: int = 0
    seed: int = 0
    record_every: int = 20
    laws: tuple[str, ...] = ()         # the source of every law loaded by --law (shipped)
    batch: int = 0                     # runs per lock-step batch (simulation.batch); 0: one by one
    device: str = "cpu"                # "cuda": the runs as CUDA threads (simulation.cuda)

    # ------------------------------------------------------------------ laws
    def load_laws(self) -> None:
        """Import and register the study's own laws (idempotent): what a worker process,
        or a replay, needs before it can build a run."""
        from ..controllers import plugins

        for text in self.laws:
            module = plugins.module_from_source(text.encode(), "the study's law")
            _controllers.register_module(module, "the study's law")

    def compile_engines(self, on_compile=None) -> None:
        """Load (or compile, announced through ``on_compile``: see ``engine.first_call``)
        the engine of every controller of the study in this process, so that its worker
        processes find them compiled on disk."""
        from ..simulation import compile_all

        self.load_laws()
        table = self.point_table(0)
        sim = table.setdefault("sim", {})
        rate = table.get("control", {}).get("rate_hz")
        sim["horizon"] = max(2 * sim.get("dt", 1e-4), 2.0 / rate if rate else 0.0)
        scenario = from_table(table)
        # the arm's loop and every law's entry, side by side on the cores, announced once
        compile_all(scenario, list(self.controllers), on_compile)
        for name in self.controllers:
            law = _controllers.get(name)
            if self.batch and law.compiled:
                from ..simulation import bounds, simulate_many

                simulate_many([scenario], name, lanes=self.batch,  # the law's batch
                              on_compile=on_compile)                # engine, its width
                bounds.forget(law)     # two steps check no run: the first real one is

    # ------------------------------------------------------------------ enumeration
    @property
    def per_point(self) -> int:
        return max(self.draws, 1) * len(self.controllers)

    @property
    def n_runs(self) -> int:
        return len(self.points) * self.per_point

    def locate(self, run: int) -> tuple[int, int, str]:
        """(point, draw, controller) of run index ``run``."""
        if not 0 <= run < self.n_runs:
            raise ManipctlError(f"run {run}: the study has runs 0..{self.n_runs - 1}")
        point, rest = divmod(run, self.per_point)
        draw, c = divmod(rest, len(self.controllers))
        return point, draw, self.controllers[c]

    def horizon(self) -> float:
        return float(self.scenario["sim"]["horizon"])

    def envelope_times(self) -> np.ndarray:
        return np.linspace(0.0, self.horizon(), ENVELOPE_POINTS)

    # ------------------------------------------------------------------ one run
    def _point(self, point: int) -> tuple:
        """(table, [montecarlo] distributions) of grid point ``point``, made once."""
        cache = self.__dict__.setdefault("_points", {})
        if point not in cache:
            table = copy.deepcopy(self.scenario)
            keypath.apply(table, self.points[point])
            cache[point] = (table, montecarlo.parse(table.get("montecarlo", {})))
        return cache[point]

    def point_table(self, point: int) -> dict:
        """The base table with grid point ``point``'s overrides (a fresh copy)."""
        return copy.deepcopy(self._point(point)[0])

    def point_distributions(self, point: int) -> tuple:
        return self._point(point)[1]

    def run_seed(self, draw: int) -> int | None:
        """The seed of draw ``draw`` (stored with its runs); None in an undrawn study."""
        return seeds.run_seed(self.seed, draw) if self.draws else None

    def build(self, run: int):
        """(scenario, drawn values, seed) of run ``run``; the scenario is validated. Only the
        gains of the run's controller are kept: the others are never used by the run. A
        draw re-parses only the sections its keys are in (``scenario.redrawn``: the rest
        of the point's scenario, parsed once per point and controller, is kept)."""
        point, draw, controller = self.locate(run)
        base, table = self._base(point, controller)
        if not self.draws:
            return from_table(copy.deepcopy(table)), {}, None
        drawn = {key: copy.deepcopy(table[key]) for key in self._drawn_sections(point)
                 if key in table}
        drawn.setdefault("control", {})
        table = {**table, **drawn}
        params: dict = {}
        seed = self.run_seed(draw)
        rng = seeds.generator(self.seed, draw)
        for dist in self.point_distributions(point):
            value = dist.draw(rng, keypath.get(table, dist.key))
            keypath.set(table, dist.key, value)
            params[dist.key] = value
        table["control"]["seed"] = seed
        return redrawn(base, table, drawn), params, seed

    def _base(self, point: int, controller: str) -> tuple:
        """(scenario, table) of grid point ``point`` with the gains of ``controller`` only,
        made once; the scenario (``sections_of``: the cross-section rules are checked on
        each draw) is None in an undrawn study, whose runs are built whole."""
        cache = self.__dict__.setdefault("_bases", {})
        key = (point, controller)
        if key not in cache:
            table = self.point_table(point)
            gains = table.get("controllers")
            if isinstance(gains, dict):
                table["controllers"] = {k: v for k, v in gains.items() if k == controller}
            cache[key] = table
        table = cache[key]
        if not self.draws:
            return None, table
        scenarios = self.__dict__.setdefault("_base_scenarios", {})
        if key not in scenarios:
            scenarios[key] = sections_of(copy.deepcopy(table))
        return scenarios[key], table

    def _drawn_sections(self, point: int) -> set:
        """The top-level sections of ``point``'s table that its draws write (and
        ``control``, which holds the draw's seed)."""
        return {keypath.split(d.key)[0] for d in self.point_distributions(point)} | {"control"}

    def to_json(self) -> str:
        """The spec as JSON, whole: a trajectory table's samples go with it (``_encode``),
        so that a worker, a resume and a replay need no file."""
        return json.dumps(asdict(self), sort_keys=True, default=_encode)

    @classmethod
    def from_json(cls, text: str) -> StudySpec:
        d = json.loads(text, object_hook=_decode)
        d["controllers"] = tuple(d["controllers"])
        d["points"] = tuple(tuple(p) for p in d["points"])
        d["grid"] = tuple((k, tuple(v)) for k, v in d["grid"])
        d["laws"] = tuple(d.get("laws", ()))
        return cls(**d)

    def validate(self) -> None:
        """Check every grid point, its [montecarlo] keys and what the study would take
        (bad input fails here, before any file is written)."""
        if self.kind not in KINDS:
            raise ManipctlError(f"study kind {self.kind!r}: expected one of {KINDS}")
        if not self.controllers:
            raise ManipctlError("a study needs at least one controller")
        self.load_laws()
        for name in self.controllers:
            _controllers.get(name)
        if self.draws < 0 or len(self.points) < 1:
            raise ManipctlError("a study needs at least one run")
        check_size(len(self.points), self.draws, len(self.controllers))
        steps = 0
        for point in range(len(self.points)):
            try:
                steps += self._validate_point(point)
            except ConfigError as err:
                where = (f"grid point {', '.join(self.points[point]) or 'continuous'}: "
                         if self.grid else "")
                raise ConfigError(f"{where}{err}") from None
        check_work(steps, self.n_runs)
        n = len(from_table(self.point_table(0)).initial.q)
        check_memory(self.n_runs * ENVELOPE_POINTS * n * 8, self.n_runs, n)

    def _validate_point(self, point: int) -> int:
        """Check grid point ``point`` (every key, all controllers' gains; its [montecarlo]
        keys and their typical draw) and return the steps of its runs."""
        from ..scenario.budget import check_budget

        table = self.point_table(point)
        scenario = from_table(table)
        if self.draws:
            dists = self.point_distributions(point)
            if not dists:
                raise ManipctlError("the scenario declares no [montecarlo] distributions")
            montecarlo.check(dists, table)
            _typical_draw(table, dists)
        return sum(check_budget(scenario, name, record_every=self.record_every,
                                every_key="--record-every").steps * max(self.draws, 1)
                   for name in self.controllers)


#: the most runs a study may have (each is a row of its store, read whole by its summary)
MAX_RUNS = 1_000_000
#: the most steps all runs of a study may take together: weeks of computing on one core
MAX_STUDY_STEPS = 10**12


#: the keys of a trajectory table's samples in a spec's JSON
SAMPLES_KEYS = {"samples_base64", "columns", "sha256"}


def _encode(obj):
    """A table's ``Samples`` in a spec's JSON: its rows as base64 (one string, parsed at
    C speed, where lists of numbers took seconds per run) and its digest."""
    if isinstance(obj, trajectories.Samples):
        return {"samples_base64": base64.b64encode(obj.to_bytes()).decode("ascii"),
                "columns": obj.values.shape[1], "sha256": obj.digest}
    raise TypeError(f"{type(obj).__name__} is not JSON serializable")


def _decode(d: dict):
    if set(d) != SAMPLES_KEYS:
        return d
    samples = trajectories.Samples.from_bytes(base64.b64decode(d["samples_base64"]),
                                              d["columns"])
    if samples.digest != d["sha256"]:
        raise ManipctlError("the study's trajectory table is damaged (its samples do not "
                            "match their sha256)")
    return samples


def check_size(points: int, draws: int, controllers: int) -> None:
    """A study of ``points`` grid points x ``draws`` draws x ``controllers``: at most
    ``MAX_RUNS`` runs (checked before any grid point is built)."""
    runs = points * max(draws, 1) * controllers
    if runs > MAX_RUNS:
        raise ConfigError(f"study: {points} grid points x {max(draws, 1)} draws x "
                          f"{controllers} controllers is {runs:.3g} runs, more than the "
                          f"{MAX_RUNS:.0e} a study may have; use fewer --runs or grid values")


def check_work(steps: int, runs: int) -> None:
    if steps > MAX_STUDY_STEPS:
        raise ConfigError(f"study: the study's {runs} runs take {steps:.3g} steps in "
                          f"all, more than the {MAX_STUDY_STEPS:.0e} a study may take "
                          "(weeks of computing); use fewer --runs or grid values, a shorter "
                          "sim.horizon or a longer sim.dt")


def check_memory(need: int, runs: int, n: int) -> None:
    """The error trajectories of every run (read together for the study's figures) must
    fit this machine's memory."""
    from ..scenario.budget import MEMORY_SHARE, available_memory

    free = available_memory()
    if free is not None and need > MEMORY_SHARE * free:
        fit = int(MEMORY_SHARE * free // (need / runs))
        raise ConfigError(f"study: the error trajectories of {runs} runs ({n} joints, "
                          f"{ENVELOPE_POINTS} instants each) need {need / 1e9:.3g} GB, more "
                          f"than this machine can spare ({MEMORY_SHARE * free / 1e9:.3g} GB); "
                          f"use at most {fit} runs")


def _typical_draw(table: dict, dists) -> None:
    """The scenario must accept the typical draw (every distribution at its centre): else
    every run would be invalid. Names the key whose value it refuses."""
    centred = copy.deepcopy(table)
    for d in dists:
        keypath.set(centred, d.key, d.typical(keypath.get(table, d.key)))
    try:
        from_table(centred)
    except ConfigError:
        for d in dists:
            alone = copy.deepcopy(table)
            value = d.typical(keypath.get(table, d.key))
            keypath.set(alone, d.key, value)
            try:
                from_table(alone)
            except ConfigError as err:
                raise ConfigError(f"montecarlo.vary.{d.key}: the scenario refuses its typical "
                                  f"draw ({value!r}): {err}") from None
        raise


def run_one(spec: StudySpec, run: int) -> dict:
    """Simulate run ``run`` and return its store row (never raises for a run's failure)."""
    return simulate_run(spec, run)[0]


def simulate_run(spec: StudySpec, run: int) -> tuple[dict, object | None, object | None]:
    """(store row, scenario, result) of run ``run``: the scenario is None when it could not
    be built, the result None when the run raised (the row says why). A study with
    ``batch`` runs it through the batch engine, as its batch did (the same bits)."""
    return simulate_runs(spec, [run])[0]


def simulate_runs(spec: StudySpec, runs) -> list[tuple[dict, object | None, object | None]]:
    """``simulate_run`` of each of ``runs``; with ``spec.batch`` the runs that build go
    through the lock-step batch engine together (``batch.simulate_many``; each row's
    ``wall_s`` is its build and its share of the batch)."""
    from ..simulation import simulate

    out = []
    for run in runs:
        start = time.perf_counter()
        row, scenario = _build(spec, run)
        out.append((row, scenario, time.perf_counter() - start))
    built = [(row, scenario) for row, scenario, _ in out if scenario is not None]
    results: dict[int, object] = {}
    simulate_many = _many(spec)
    if simulate_many and built:
        start = time.perf_counter()
        try:
            many = simulate_many([sc for _, sc in built], [r["controller"] for r, _ in built],
                                 record_every=spec.record_every)
        except Exception:  # noqa: BLE001 - one run's failure: each on its own, below
            many = None
        if many is not None:
            share = (time.perf_counter() - start) / len(built)
            results = {row["run"]: (res, share) for (row, _), res in zip(built, many,
                                                                          strict=True)}
    finished = []
    for row, scenario, build_s in out:
        result = None
        if scenario is not None:
            start = time.perf_counter()
            try:
                if row["run"] in results:
                    result, share = results[row["run"]]
                    start -= share
                elif simulate_many:  # alone: the one lane of a batch of the study's
                    result = simulate_many([scenario], row["controller"],  # width (the
                                           record_every=spec.record_every)[0]  # same bits)
                else:
                    result = simulate(scenario, row["controller"],
                                      record_every=spec.record_every)
                _finish(spec, row, result)
            except ManipctlError as err:
                row.update(status="invalid", error=str(err))
                result = None
            except Exception as err:  # noqa: BLE001 - a run's crash is a stored result
                row.update(status="error", error=f"{type(err).__name__}: {err}")
                result = None
            build_s += time.perf_counter() - start
        row["wall_s"] = build_s
        finished.append((row, scenario, result))
    return finished


def _many(spec: StudySpec):
    """What runs ``spec``'s runs together: CUDA threads (``device`` "cuda"), the CPU's
    lock-step batches of ``spec.batch`` lanes, or None (one run at a time)."""
    if spec.device == "cuda":
        from ..simulation.cuda import simulate_many_cuda

        return simulate_many_cuda
    if spec.batch:
        from ..simulation import simulate_many

        return functools.partial(simulate_many, lanes=spec.batch)
    return None


def _build(spec: StudySpec, run: int) -> tuple[dict, object | None]:
    """(row, scenario) of run ``run``, built; the scenario None when it could not be."""
    point, draw, controller = spec.locate(run)
    row = {"run": run, "point": point, "draw": draw, "controller": controller,
           "seed": None, "params": {}, "status": "error", "funnel_kept": None,
           "time_to_failure": None, "metrics": None, "error": None, "trajectory": None}
    try:
        spec.load_laws()
        scenario, params, seed = spec.build(run)
        row.update(seed=seed, params=params)
        return row, scenario
    except ManipctlError as err:
        row.update(status="invalid", error=str(err))
    except Exception as err:  # noqa: BLE001 - a run's crash is a stored result
        row.update(status="error", error=f"{type(err).__name__}: {err}")
    return row, None


def _finish(spec: StudySpec, row: dict, result) -> None:
    """Fill ``row`` from the run's result."""
    metrics = dict(result.metrics)
    row["kernel_s"] = metrics.pop("sim_wall_time_s", None)
    row["metrics"] = clean_json(metrics)
    row["status"] = result.status
    row["funnel_kept"] = bool(metrics["funnel_kept"])
    row["time_to_failure"] = time_to_failure(result)
    row["trajectory"] = envelope_samples(spec.envelope_times(), result)


def time_to_failure(result) -> float | None:
    """The first instant outside the funnel, else where the run stopped (left the funnel
    on the measured state, or diverged); None when the funnel was kept to the horizon."""
    times = []
    if result.first_violation:
        times.append(result.first_violation["time"])
    if result.event:
        times.append(result.event["time"])
    return float(min(times)) if times else None


def envelope_samples(times: np.ndarray, result) -> np.ndarray:
    """x1 at ``times`` (linear interpolation of the record; NaN after the run stopped)."""
    e = result.e
    out = np.full((times.size, e.shape[1]), np.nan)
    if result.t.size < 2:
        return out
    t_end = result.t[-1]
    inside = times <= t_end + 1e-12
    for j in range(e.shape[1]):
        out[inside, j] = np.interp(times[inside], result.t, e[:, j])
    return out


def percentiles(values, qs=(5, 50, 95)) -> dict:
    arr = np.asarray([v for v in values if v is not None and math.isfinite(v)], float)
    if not arr.size:
        return {f"p{q}": None for q in qs} | {"max": None}
    return {f"p{q}": float(np.percentile(arr, q)) for q in qs} | {"max": float(arr.max())}
