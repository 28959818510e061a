"""A study folder: study.toml (resolved base scenario + study spec), results.sqlite (one row
per finished run), summary.csv/json and figures/ once every run is stored.

Layer: ``manipctl.studies``, above ``executor``, ``plots``, ``spec`` and ``store``; imports
``output``, ``metrics``, ``io`` and ``config``. Used by the ``study`` commands, ``replay`` and
the paper.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections import Counter
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from .. import io, output
from ..errors import ConfigError, ManipctlError
from ..metrics import worst_joint
from . import executor
from .spec import StudySpec, percentiles
from .store import FILENAME, LOCKNAME, Store, WriterLock

#: per-run scalars summarized (max over joints where per joint)
SUMMARY_METRICS = ("max_abs_error_after_Ts", "rms_error_after_Ts", "max_abs_torque",
                   "rms_torque", "torque_tv_rate")
#: the statuses of runs without a result: the draw made an invalid scenario, the
#: simulation raised, the worker died (run again on --resume)
NO_RESULT = ("invalid", "error", "failed")


def default_directory(spec: StudySpec, root: str | Path = "studies") -> Path:
    return output.default_directory(f"{spec.scenario.get('name', 'scenario')}-{spec.kind}",
                                    root)


def study_toml(spec: StudySpec, folder: Path) -> str:
    """The text of ``folder``'s study.toml; a trajectory table is written beside it
    (``Samples.save``) and named by that file."""
    import tomli_w

    from ..config import as_table
    from ..scenario.components import textual

    doc = as_table(textual(dict(spec.scenario), lambda s: s.save(folder)))
    doc["study"] = {"kind": spec.kind, "seed": spec.seed, "draws": spec.draws,
                    "controllers": list(spec.controllers), "record_every": spec.record_every,
                    "points": [list(p) for p in spec.points],
                    "grid": {k: list(v) for k, v in spec.grid}}
    return ("# manipctl study: the resolved base scenario and the study spec. Run k is\n"
            "# replayed with `manipctl replay <this folder> k`.\n" + tomli_w.dumps(doc))


def command_of(kind: str, **arguments) -> str:
    """The arguments a study was started with (JSON, stored in its meta as ``command``):
    what a --resume is compared with. Files are named by their absolute path; their content
    is in the spec."""
    from ..controllers.plugins import split_spec

    def law(text):
        file, name = split_spec(text)
        return str(Path(file).expanduser().absolute()) + (f":{name}" if name else "")

    scenario = arguments.get("scenario")
    if isinstance(scenario, str) and scenario.endswith(".toml"):
        arguments["scenario"] = str(Path(scenario).expanduser().absolute())
    arguments["laws"] = [law(text) for text in arguments.get("laws") or ()]
    return json.dumps({"kind": kind, **{k: list(v) if isinstance(v, tuple) else v
                                        for k, v in arguments.items()}},
                      sort_keys=True, default=str)


def stored_spec(out: str | Path | None, command: str) -> StudySpec | None:
    """For --resume: the spec of the study in ``out`` when ``command`` started it, its laws
    registered (the law files and trajectory tables as they were then, from the store:
    nothing is read again); None where ``out`` holds no study, or one that does not record
    its command (then the command is resolved and compared as a whole). A study started by
    another command is a ConfigError, before anything is written."""
    if not out or not io.exists(Path(out) / FILENAME):
        return None
    with Store(out) as store:
        meta = store.meta()
    if "command" not in meta or "spec" not in meta:
        return None
    if meta["command"] != command:
        raise ConfigError(f"--resume: {out} was started with a different study (repeat the "
                          f"original command with --resume)")
    spec = StudySpec.from_json(meta["spec"])
    spec.load_laws()
    return spec


def open_study(spec: StudySpec, out: str | Path | None, resume: bool,
               overwrite: bool = False, command: str | None = None
               ) -> tuple[Path, Store, bool]:
    """Open the study folder for writing; every check is made before anything is written.

    With ``resume``, the study in ``out`` if there is one (it must be the same study), else
    a new one. A new study goes to an absent or empty folder, or with ``overwrite``
    replaces what ``out`` holds (a study too, unless a process is writing it); its
    study.toml and store are made in a staging folder and moved into place complete, so
    an interrupted creation leaves no half-made study. Returns (folder, the writer's store,
    whether this call created the study)."""
    if resume and overwrite:
        raise ConfigError("--resume and --overwrite: choose one (continue the study in "
                          "--out, or replace it)")
    directory = Path(out) if out else default_directory(spec)
    if io.exists(directory / FILENAME):
        if resume:
            return directory, _reopen(spec, directory), False
        if not overwrite:
            raise ConfigError(f"{directory}: a study exists there (add --resume to continue "
                              f"it, or --overwrite to replace it)")
    elif resume and io.exists(directory) and directory.is_dir() and any(directory.iterdir()):
        raise ConfigError(f"--resume: {directory} holds no study ({FILENAME} missing)")
    directory = output.prepare_output(out, directory, overwrite=overwrite)
    # a study being replaced must not be in use: its writer's lock is held while swapping
    replaced = WriterLock(directory / LOCKNAME) if (directory / FILENAME).exists() else None
    try:
        with io.staged_directory(directory, overwrite=overwrite) as stage:
            with Store(stage / FILENAME, create=True) as store:
                store.set_meta(study=study_id(spec), kind=spec.kind, spec=spec.to_json(),
                               envelope_times=spec.envelope_times().tolist(),
                               n_runs=spec.n_runs,
                               **({} if command is None else {"command": command}))
            io.write_text(stage / "study.toml", study_toml(spec, stage))
    finally:
        if replaced is not None:
            replaced.release()
    return directory, Store(directory, write=True), True


def _reopen(spec: StudySpec, directory: Path) -> Store:
    def same_study(meta: dict) -> None:          # before the writer writes anything
        if meta.get("spec") != spec.to_json():
            raise ConfigError(f"--resume: {directory} was started with a different study "
                              f"(repeat the original command with --resume)")

    store = Store(directory, write=True, accept=same_study)
    try:
        toml = directory / "study.toml"
        if not toml.is_file():
            io.write_text(toml, study_toml(spec, directory))
    except BaseException:
        store.close()
        raise
    return store


def study_id(spec: StudySpec) -> str:
    """Deterministic: the same study gives the same store, wherever it ran."""
    return hashlib.sha256(spec.to_json().encode()).hexdigest()[:16]


def load_spec(directory: str | Path) -> StudySpec:
    with Store(directory) as store:
        text = store.meta().get("spec")
    if not text:
        raise ManipctlError(f"{directory}: the store has no study spec")
    return StudySpec.from_json(text)


def run(spec: StudySpec, out=None, *, resume=False, overwrite=False, jobs=None, client=None,
        chunk=None, progress=None, figures=True, on_compile=None,
        command: str | None = None) -> tuple[Path, dict]:
    """Run the study into ``out`` (``resume``: continue it; ``overwrite``: replace what
    ``out`` holds). A study that this call created and that fails or is interrupted before
    a run is stored is removed again. Its engines are compiled first, in this process
    (announced through ``on_compile``: see ``engine.first_call``). ``command``
    (``command_of``): the arguments that started it, recorded for --resume
    (``stored_spec``)."""
    directory, store, created = open_study(spec, out, resume, overwrite, command)
    finished = False
    try:
        # here, announced, before any worker would compile them
        spec.compile_engines(on_compile)
        counts = executor.execute(spec, store, jobs=jobs, client=client, chunk=chunk,
                                  progress=progress)
        summary = finish(spec, directory, store, figures=figures)
        finished = True
    finally:
        empty = created and not finished and _stored(store) == 0
        store.close()
        if empty:
            shutil.rmtree(directory, ignore_errors=True)
    return directory, {"counts": counts, "summary": summary}


def _stored(store: Store) -> int | None:
    try:
        return store.count()
    except ManipctlError:            # an unreadable store is not known to be empty: kept
        return None


# ---------------------------------------------------------------------- summary
def point_labels(spec: StudySpec, point: int) -> dict:
    labels = {}
    for item in spec.points[point]:
        k, v = item.split("=", 1)
        labels[k] = v
    for k, _ in spec.grid:
        labels.setdefault(k, "continuous" if k == "control.rate_hz" else "base")
    return labels


def summarize(spec: StudySpec, rows: Iterable[dict]) -> list[dict]:
    """One row per (grid point, controller): the funnel-kept rate over the simulated runs,
    the runs without a result counted by status (``NO_RESULT``) with the first one's
    error, time to failure and percentiles of the error and torque metrics. One pass over
    ``rows`` (in run order), keeping a few numbers per run, not the rows."""
    groups = {(point, c): _Group() for point in range(len(spec.points))
              for c in spec.controllers}
    for r in rows:
        if (group := groups.get((r["point"], r["controller"]))) is not None:
            group.add(r)
    return [{"point": point, **point_labels(spec, point), "controller": c,
             **groups[point, c].entry()}
            for point in range(len(spec.points)) for c in spec.controllers]


class _Group:
    """What ``summarize`` keeps of the runs of one (grid point, controller)."""

    def __init__(self):
        self.runs = self.kept = 0
        self.statuses: Counter = Counter()
        self.first_error = None
        self.ttf: list[float] = []
        self.values: dict[str, list] = {key: [] for key in SUMMARY_METRICS}

    def add(self, r: dict) -> None:
        self.runs += 1
        if r["metrics"] is None:
            self.statuses[r["status"]] += 1
            if self.first_error is None:
                self.first_error = f"run {r['run']}: {r['error']}"
            return
        self.kept += bool(r["funnel_kept"])
        if r["time_to_failure"] is not None:
            self.ttf.append(r["time_to_failure"])
        for key, values in self.values.items():
            values.append(worst_joint(r["metrics"].get(key), missing="skip"))

    def entry(self) -> dict:
        missing = sum(self.statuses.values())
        simulated = self.runs - missing
        ttf = self.ttf
        out = {"runs": self.runs, "simulated": simulated, "not_simulated": missing,
               **{status: self.statuses[status] for status in NO_RESULT},
               "first_error": self.first_error,
               "funnel_kept": self.kept,
               "funnel_kept_rate": self.kept / simulated if simulated else None,
               "time_to_failure_min": min(ttf) if ttf else None,
               "time_to_failure_median": float(np.median(ttf)) if ttf else None}
        for key, values in self.values.items():
            for q, v in percentiles(values).items():
                out[f"{key}_{q}"] = v
        return out


def finish(spec: StudySpec, directory: Path, store: Store, figures=True) -> list[dict] | None:
    """Write the summary of a complete study (and its figures): None while runs are
    missing. Without figures the rows are read one at a time (``Store.each_row``), so
    a large study's summary holds a few numbers per run, not its rows."""
    rows = store.rows() if figures else None
    summary = summarize(spec, rows if figures else store.each_row())
    if sum(entry["runs"] for entry in summary) < spec.n_runs:
        return None
    import pandas as pd

    for folder in (directory, directory / "figures"):     # files a killed finish left
        io.remove_stale(folder)
    frame = pd.DataFrame(summary)
    io.write_text(directory / "summary.csv", frame.to_csv(index=False))
    io.write_json(directory / "summary.json", {"kind": spec.kind, "summary": summary})
    if figures:
        from . import plots

        plots.study_figures(spec, rows, summary, store.trajectories(), directory / "figures")
    return summary
