"""The trials of a tune in a study store (``studies.store``): one row per trial, committed as
it is told, so that ``load_study`` reads them like any study's runs, an interrupted tune
resumes (``manipctl tune ... --store DIR`` again: the stored trials are told to the
samplers without a run, and a search determined by its seed asks them again first), and a
stored trial replays alone (``replay``: the same gains on the same scenario, the same
engine, the same metrics).

A row: run = the law's position x budget + the trial's number, point = the law's position,
draw = the trial's number, controller, seed (the law's sampler's), params (the gains),
status, funnel_kept, time_to_failure (the exit time of a run that left the funnel), and
metrics: the run's metrics dictionary with the trial's verdict under ``tuning``
(objectives, violations, feasible, within_cap, phase).

The store's meta holds the tune's spec (the scenario's table, the laws, budget, seed,
objective, the batch engine's width or None): a store is resumed only by the tune it
holds, anything else is one line naming what differs. It also holds ``search_seconds``:
the wall time of the sessions that ran the stored trials (each session's, up to its last
stored trial, or to its end, ``finish``), so a resumed tune reports the search's own time,
not the resume's (which runs only what was missing).

Layer: ``manipctl.paper``, above ``tuning`` (its evaluation, for the replay); imports
``studies.store`` and the ``scenario``. Used by the ``tune`` command.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path

from ..errors import ConfigError
from ..scenario import Scenario
from ..scenario.scenario import from_table
from ..studies.store import FILENAME, Store
from . import tuning

KIND = "tune"
#: metrics that depend on where and when a run executed, not on what it computed
VOLATILE = ("sim_wall_time_s",)
#: the clock of the search's wall time (``TrialStore.search_seconds``)
clock = time.perf_counter


def spec_of(scenario: Scenario, names, budget: int, seed: int, objective: str,
            lanes: int | None) -> dict:
    """What a tune's trials depend on (JSON)."""
    return {"kind": KIND, "scenario": json.loads(json.dumps(scenario.to_table())),
            "controllers": list(names), "budget": budget, "seed": seed,
            "objective": objective, "lanes": lanes}


def study_id(spec: dict) -> str:
    text = json.dumps(spec, sort_keys=True)
    return f"tune-{spec['scenario'].get('name', 'scenario')}-" \
           f"{hashlib.sha256(text.encode()).hexdigest()[:12]}"


def _plain(value):
    """``value`` as JSON keeps it (numpy scalars and arrays as numbers and lists)."""
    return json.loads(json.dumps(value, default=lambda o: o.tolist() if hasattr(o, "tolist")
                                 else str(o)))


def _differences(stored: dict, spec: dict) -> list[str]:
    return [k for k in sorted(set(stored) | set(spec)) if stored.get(k) != spec.get(k)]


class TrialStore:
    """The store of one tune in ``directory`` (``results.sqlite``): a new one, or the one
    this tune wrote before (resumed); the tune's one writer while open."""

    def __init__(self, directory, spec: dict):
        self.directory = Path(directory)
        self.spec = spec
        path = self.directory / FILENAME
        self.resumed = path.exists()
        if self.directory.exists() and not self.directory.is_dir():
            raise ConfigError(f"--store {directory}: not a folder")
        if self.resumed:
            self.store = Store(path, write=True, accept=self._accept)
        else:
            self.store = Store(path, create=True)
            self.store.set_meta(study=study_id(spec), kind=KIND, spec=spec, search_seconds=0.0)
        #: the earlier sessions' search time; this session's runs from its start
        self.earlier = float(self.store.meta().get("search_seconds") or 0.0)
        self.started = clock()
        self.ran = False

    @property
    def search_seconds(self) -> float:
        """The search's own wall time: the earlier sessions' and, where it stored a trial,
        this one's so far."""
        return self.earlier + (clock() - self.started if self.ran else 0.0)

    def finish(self) -> float:
        """This session's end: its time counted where it stored a trial; the search's
        time (``search_seconds``)."""
        seconds = self.search_seconds
        self.store.set_meta(search_seconds=seconds)
        return seconds

    def _accept(self, meta: dict) -> None:
        if meta.get("kind") != KIND:
            raise ConfigError(f"--store {self.directory}: holds a {meta.get('kind')} study, "
                              f"not a tune's trials")
        if meta.get("spec") != self.spec:
            raise ConfigError(f"--store {self.directory}: holds another tune's trials "
                              f"(differs in {', '.join(_differences(meta['spec'], self.spec))}"
                              f"); name a new folder")

    def stored(self) -> dict:
        """Per law, number -> (gains, metrics) of its stored trials (``tuning.Log``)."""
        out: dict = {}
        for r in self.store.rows():
            metrics = dict(r["metrics"] or {})
            metrics.pop("tuning", None)
            out.setdefault(r["controller"], {})[r["draw"]] = (r["params"], metrics)
        return out

    def record(self, name: str, number: int, trial, metrics: dict) -> None:
        """Store trial ``number`` of law ``name`` (atomically, at once)."""
        point = self.spec["controllers"].index(name)
        kept = trial.violations.get("funnel", 1.0) <= 0.0
        exit_time = metrics.get("first_violation_time")
        self.store.add({
            "run": point * self.spec["budget"] + number, "point": point, "draw": number,
            "controller": name, "seed": tuning.law_seed(self.spec["seed"], name),
            "params": _plain(trial.values), "status": trial.status, "funnel_kept": kept,
            "time_to_failure": None if kept or exit_time is None else float(exit_time),
            "metrics": _plain({**metrics, "tuning": {
                "objectives": list(trial.objectives), "violations": trial.violations,
                "feasible": trial.feasible, "within_cap": trial.within_cap,
                "phase": trial.phase}}),
            "error": trial.message or None})
        self.ran = True
        self.store.set_meta(search_seconds=self.search_seconds)

    def close(self) -> None:
        self.store.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _spec(directory) -> dict:
    """The spec of the tune stored in ``directory`` (read-only)."""
    path = Path(directory) / FILENAME
    with Store(path) as store:
        meta = store.meta()
    if meta.get("kind") != KIND:
        raise ConfigError(f"{directory}: holds a {meta.get('kind')} study, not a tune's "
                          f"trials")
    return meta["spec"]


def stored_lanes(directory) -> int | None:
    """The batch engine's width the tune stored in ``directory`` ran with (None: one run
    at a time): a resumed tune keeps it."""
    return _spec(directory).get("lanes")


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def replay(directory, run: int) -> dict:
    """Run trial ``run`` of the tune stored in ``directory`` again, alone (the same gains,
    scenario and engine: the batch engine's lane bits depend only on their own run), and
    compare its metrics with the stored ones: {"controller", "number", "gains",
    "identical", "differences" (the metrics that differ), "metrics"}."""
    path = Path(directory) / FILENAME
    if not path.is_file():
        raise ConfigError(f"{directory}: no tune store here ({FILENAME} missing)")
    spec = _spec(directory)
    with Store(path) as store:
        row = store.row(run)
    if row is None:
        raise ConfigError(f"{directory}: no trial {run} stored")
    scenario = from_table(spec["scenario"])
    (metrics,) = tuning.evaluate(scenario, row["controller"], [row["params"]],
                                 lanes=spec["lanes"])
    stored = dict(row["metrics"] or {})
    stored.pop("tuning", None)
    fresh = _plain(metrics)
    differences = [k for k in sorted(set(stored) | set(fresh))
                   if k not in VOLATILE and not _same(stored.get(k), fresh.get(k))]
    return {"controller": row["controller"], "number": row["draw"], "gains": row["params"],
            "identical": not differences, "differences": differences, "metrics": fresh}
