"""A study folder: study.toml (resolved base scenario + study spec), results.sqlite (one row
per finished run), summary.csv/json and figures/ once every run is stored."""

from __future__ import annotations

import datetime as _dt
import hashlib
from pathlib import Path

import numpy as np

from .. import io
from ..errors import ConfigError, ManipctlError
from ..metrics import worst_joint
from . import executor
from .spec import StudySpec, percentiles
from .store import FILENAME, Store

#: per-run scalars summarized (max over joints where per joint)
SUMMARY_METRICS = ("max_abs_error_after_Ts", "rms_error_after_Ts", "max_abs_torque",
                   "rms_torque", "torque_tv_rate")


def default_directory(spec: StudySpec, root: str | Path = "studies") -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    return Path(root) / f"{spec.scenario.get('name', 'scenario')}-{spec.kind}-{stamp}"


def study_toml(spec: StudySpec) -> str:
    import tomli_w

    from ..config import as_table

    doc = as_table(dict(spec.scenario))
    doc["study"] = {"kind": spec.kind, "seed": spec.seed, "draws": spec.draws,
                    "controllers": list(spec.controllers), "record_every": spec.record_every,
                    "points": [list(p) for p in spec.points],
                    "grid": {k: list(v) for k, v in spec.grid}}
    return ("# manipctl study: the resolved base scenario and the study spec. Run k is\n"
            "# replayed with `manipctl replay <this folder> k`.\n" + tomli_w.dumps(doc))


def open_study(spec: StudySpec, out: str | Path | None, resume: bool) -> tuple[Path, Store]:
    """Create (or, with ``resume``, reopen) the study folder; nothing is written on error.
    A new study's study.toml and store (with its metadata) are made in a staging folder and
    moved into place complete, so an interrupted creation leaves no half-made study."""
    directory = Path(out) if out else default_directory(spec)
    db = directory / FILENAME
    toml = directory / "study.toml"
    if resume:
        if not db.is_file():
            raise ConfigError(f"--resume: {directory} holds no study ({FILENAME} missing)")
        store = Store(db)
        stored = store.meta().get("spec")
        if stored != spec.to_json():
            store.close()
            raise ConfigError(f"--resume: {directory} was started with a different study "
                              f"(repeat the original command with --resume)")
        if not toml.is_file():          # moved in after the store: completes the folder
            io.write_text(toml, study_toml(spec))
        return directory, store
    if db.exists() or toml.exists():
        raise ConfigError(f"{directory}: a study exists there (add --resume to continue it)")
    with io.staged_directory(directory) as stage:
        with Store(stage / FILENAME, create=True) as store:
            store.set_meta(study=study_id(spec), kind=spec.kind, spec=spec.to_json(),
                           envelope_times=spec.envelope_times().tolist(), n_runs=spec.n_runs)
        io.write_text(stage / "study.toml", study_toml(spec))
    return directory, Store(db)


def study_id(spec: StudySpec) -> str:
    """Deterministic: the same study gives the same store, wherever it ran."""
    return hashlib.sha256(spec.to_json().encode()).hexdigest()[:16]


def load_spec(directory: str | Path) -> StudySpec:
    with Store(directory) as store:
        text = store.meta().get("spec")
    if not text:
        raise ManipctlError(f"{directory}: the store has no study spec")
    return StudySpec.from_json(text)


def run(spec: StudySpec, out=None, *, resume=False, jobs=None, client=None, chunk=None,
        progress=None, figures=True) -> tuple[Path, dict]:
    directory, store = open_study(spec, out, resume)
    try:
        counts = executor.execute(spec, store, jobs=jobs, client=client, chunk=chunk,
                                  progress=progress)
        summary = finish(spec, directory, store, figures=figures)
    finally:
        store.close()
    return directory, {"counts": counts, "summary": summary}


# ---------------------------------------------------------------------- summary
def point_labels(spec: StudySpec, point: int) -> dict:
    labels = {}
    for item in spec.points[point]:
        k, v = item.split("=", 1)
        labels[k] = v
    for k, _ in spec.grid:
        labels.setdefault(k, "continuous" if k == "control.rate_hz" else "base")
    return labels


def summarize(spec: StudySpec, rows: list[dict]) -> list[dict]:
    """One row per (grid point, controller): funnel-kept rate, time to failure and
    percentiles of the error and torque metrics."""
    out = []
    for point in range(len(spec.points)):
        for controller in spec.controllers:
            mine = [r for r in rows if r["point"] == point and r["controller"] == controller]
            simulated = [r for r in mine if r["metrics"] is not None]
            kept = [r for r in simulated if r["funnel_kept"]]
            ttf = [r["time_to_failure"] for r in simulated if r["time_to_failure"] is not None]
            entry = {"point": point, **point_labels(spec, point), "controller": controller,
                     "runs": len(mine), "simulated": len(simulated),
                     "not_simulated": len(mine) - len(simulated),
                     "funnel_kept": len(kept),
                     "funnel_kept_rate": len(kept) / len(simulated) if simulated else None,
                     "time_to_failure_min": min(ttf) if ttf else None,
                     "time_to_failure_median": float(np.median(ttf)) if ttf else None}
            for key in SUMMARY_METRICS:
                for q, v in percentiles([worst_joint(r["metrics"].get(key), missing="skip")
                                         for r in simulated]).items():
                    entry[f"{key}_{q}"] = v
            out.append(entry)
    return out


def finish(spec: StudySpec, directory: Path, store: Store, figures=True) -> list[dict] | None:
    rows = store.rows()
    if len(rows) < spec.n_runs:
        return None
    summary = summarize(spec, rows)
    import pandas as pd

    frame = pd.DataFrame(summary)
    io.write_text(directory / "summary.csv", frame.to_csv(index=False))
    io.write_json(directory / "summary.json", {"kind": spec.kind, "summary": summary})
    if figures:
        from . import plots

        plots.study_figures(spec, rows, summary, store.trajectories(), directory / "figures")
    return summary
