"""Writing a run directory: metrics.json, timeseries.npz (and CSV), figures, scenario.toml."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import numpy as np

from . import io, plants
from .figures import letter_figures


def default_directory(scenario_name: str, root: str | Path = "runs") -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    return Path(root) / f"{scenario_name}-{stamp}"


def metrics_document(scenario, results, extra: dict | None = None) -> dict:
    doc = {
        "scenario": scenario.name,
        "plant": {"model": scenario.plant.model, **plants.describe(scenario.plant)},
        "control": {"rate_hz": scenario.control.rate_hz},
        "controllers": {r.controller: r.metrics for r in results},
    }
    doc.update(extra or {})
    return doc


def timeseries_arrays(results, columns=None) -> dict[str, np.ndarray]:
    """The arrays of timeseries.npz; ``columns``: each result's ``columns()`` if at hand."""
    columns = columns or [r.columns() for r in results]
    if len(results) == 1:
        return columns[0]
    return {f"{r.controller}/{k}": v
            for r, cols in zip(results, columns, strict=True) for k, v in cols.items()}


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    names = list(columns)
    data = np.column_stack([np.asarray(columns[k], float) for k in names])
    import io as _io

    buf = _io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    return io.write_text(path, buf.getvalue())


def write_run(directory: Path, scenario, results, *, csv: bool = False, figures: bool = True,
              labels=None, extra: dict | None = None) -> Path:
    """Write everything a run produced into ``directory`` (atomically)."""
    with io.staged_directory(Path(directory)) as stage:
        io.write_json(stage / "metrics.json", metrics_document(scenario, results, extra))
        columns = [r.columns() for r in results]
        io.write_npz(stage / "timeseries.npz", timeseries_arrays(results, columns))
        if csv:
            for r, cols in zip(results, columns, strict=True):
                write_csv(stage / f"timeseries-{r.controller}.csv", cols)
        io.write_text(stage / "scenario.toml", scenario.to_toml())
        if figures:
            letter_figures(results, stage / "figures", labels=labels)
    return Path(directory)
