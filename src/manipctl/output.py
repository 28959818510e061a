"""Where a command writes (``prepare_output``, checked before any computing; default folder
names from ``slug``), writing a run directory (metrics.json, timeseries.npz and CSV,
figures, scenario.toml) and reading it back (``load_run``).

Layer: results (beside ``result`` and ``figures_arm``, above ``figures``); imports ``figures``,
``metrics``, ``io``, ``plants`` and ``scenario``. Used by the commands, ``studies.study`` and
the facade (``load_run``).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import tempfile
import unicodedata
from functools import cached_property
from pathlib import Path

import numpy as np

from . import io, metrics, plants
from .errors import ConfigError

#: the longest slug of a default folder name (a timestamp follows it)
SLUG_LENGTH = 64


def slug(name: str, fallback: str = "scenario") -> str:
    """A scenario name made safe as a folder name: accents dropped, every run of
    characters other than ASCII letters, digits, '.', '_' and '-' replaced by one '-' (so
    no '/', no control character, no space), runs of '.' and '-' shortened to one ('.' if
    only dots, so no '..'), no leading or trailing '.' or '-' (no hidden name, nothing read
    as an option), at most SLUG_LENGTH characters; ``fallback`` where nothing is left.
    E.g. '../../x' -> 'x', 'bras robotisé' -> 'bras-robotise'."""
    text = unicodedata.normalize("NFKD", str(name)).encode("ascii", "ignore").decode()
    text = re.sub(r"[^A-Za-z0-9._-]+", "-", text)
    text = re.sub(r"[.-]{2,}", lambda m: "-" if "-" in m[0] else ".", text).strip(".-")
    return text[:SLUG_LENGTH].rstrip(".-") or fallback


def default_directory(scenario_name: str, root: str | Path = "runs") -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    return Path(root) / f"{slug(scenario_name)}-{stamp}"


def prepare_output(out, default, *, overwrite: bool = False, inputs=()) -> Path:
    """The folder a command will write, ``out`` (its --out) or else ``default``, checked
    before any computing; raises a one-line ConfigError where it cannot be written:

    - a name longer than the file system allows, or a path too long;
    - a file in its place, or as one of its parents;
    - a folder with content, unless ``overwrite`` (then it is replaced whole once the
      command's output is complete: pass ``overwrite`` on to ``write_run`` /
      ``io.staged_directory``); even then not a folder that holds one of ``inputs`` (the
      command's input files or folders) or the working folder;
    - a parent folder this process cannot create a folder in (read-only, no permission).

    A symbolic link to a folder stands for that folder. Returns the folder (not created)."""
    path = Path(out) if out else Path(default)
    what = f"--out {out}" if out else f"output folder {path}"
    try:
        _check_parent(path, what)
        if path.is_symlink() and path.is_dir():
            path = path.resolve()
        if path.exists():
            if not path.is_dir():
                raise ConfigError(f"{what}: is a file, not a folder")
            if any(path.iterdir()):
                if not overwrite:
                    raise ConfigError(f"{what}: the folder is not empty (add --overwrite "
                                      f"to replace what it holds)")
                _check_replaceable(path, inputs, what)
    except OSError as err:
        raise ConfigError(f"{what}: cannot write ({err.strerror})") from None
    return path


def prepare_output_file(path, what: str, *, inputs=()) -> Path:
    """A file a command will write (replacing the file there), checked before any
    computing as ``prepare_output`` checks a folder's parents; not a folder, and not one of
    ``inputs``. ``what``: how the error names it (e.g. "--video x.gif")."""
    path = Path(path)
    try:
        _check_parent(path, what)
        if path.is_dir():
            raise ConfigError(f"{what}: is a folder, not a file")
        for item in inputs:
            if path.exists() and Path(item).exists() and path.samefile(item):
                raise ConfigError(f"{what}: is an input of this command (it would be "
                                  f"overwritten)")
    except OSError as err:
        raise ConfigError(f"{what}: cannot write ({err.strerror})") from None
    return path


def _check_parent(path: Path, what: str) -> None:
    """The deepest existing parent of ``path`` is a folder this process can create a
    folder in (tried: a probe folder made and removed), and the names fit."""
    if "\0" in str(path):
        raise ConfigError(f"{what}: the path contains a NUL character")
    base = path.absolute().parent
    while not io.exists(base):
        base = base.parent
    if not base.is_dir():
        raise ConfigError(f"{what}: {base} is a file, not a folder")
    _check_length(path, base, what)
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".manipctl-probe-", dir=base))
    except OSError as err:
        raise ConfigError(f"{what}: cannot write in {base} ({err.strerror})") from None


def _check_length(path: Path, base: Path, what: str) -> None:
    name_max = _pathconf(base, "PC_NAME_MAX", 255)
    for part in path.parts:
        size = len(os.fsencode(part))
        if size > name_max:
            raise ConfigError(f"{what}: the name {part[:24]!r}... is too long ({size} bytes; "
                              f"the file system allows {name_max})")
    size = len(os.fsencode(path.absolute()))
    path_max = _pathconf(base, "PC_PATH_MAX", 4096)
    if size >= path_max:
        raise ConfigError(f"{what}: the path is too long ({size} bytes; the file system "
                          f"allows {path_max - 1})")


def _pathconf(path: Path, name: str, default: int) -> int:
    try:
        return os.pathconf(path, name)
    except (OSError, ValueError, AttributeError):      # unknown here: the common limit
        return default


def _check_replaceable(path: Path, inputs, what: str) -> None:
    target = path.resolve()
    here = Path.cwd().resolve()
    if here == target or target in here.parents:
        raise ConfigError(f"{what}: --overwrite would replace the working folder")
    for item in inputs:
        item = Path(item).resolve()
        if item == target or target in item.parents:
            raise ConfigError(f"{what}: --overwrite would replace {item}, an input of this "
                              f"command")


def metrics_document(scenario, results, extra: dict | None = None) -> dict:
    doc = {
        "scenario": scenario.name,
        # described from the plant models the runs were made with (they carry them)
        "plant": {"model": scenario.plant.model,
                  **plants.describe(scenario.plant, next((r.models for r in results
                                                          if r.models), None))},
        "control": {"rate_hz": scenario.control.rate_hz},
        "controllers": {r.controller: r.metrics for r in results},
    }
    doc.update(extra or {})
    return doc


def derived(n: int) -> tuple[str, ...]:
    """The columns of ``SimulationResult.columns()`` (n joints) that timeseries.npz does
    not store, because ``load_run`` computes them from the stored ones, bit for bit: the
    errors x1 = q - q_ref, x2 = dq - dq_ref and the L2 series (``metrics.SERIES``)."""
    return (*(f"{e}_{j + 1}" for e in ("x1", "x2") for j in range(n)), *metrics.SERIES)


def stored_columns(result) -> dict[str, np.ndarray]:
    """The columns of ``result`` that timeseries.npz stores (all but ``derived``)."""
    skip = set(derived(result.dof))
    return {k: v for k, v in result.columns().items() if k not in skip}


def write_timeseries(directory: Path, results, labels=None) -> Path:
    """``directory``/timeseries.npz: the ``stored_columns`` of each result, compressed
    (``io.write_npz``); one result's under their names (t, q_1, ...), several under
    LABEL/name, ``labels`` defaulting to the controllers' names. Read it with
    ``load_run``."""
    labels = list(labels) if labels is not None else [r.controller for r in results]
    if len(set(labels)) != len(labels):
        raise ValueError(f"labels must be unique (got {labels})")
    if len(results) == 1:
        arrays = stored_columns(results[0])
    else:
        arrays = {f"{label}/{k}": v for label, r in zip(labels, results, strict=True)
                  for k, v in stored_columns(r).items()}
    return io.write_npz(Path(directory) / "timeseries.npz", arrays)


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> Path:
    names = list(columns)
    data = np.column_stack([np.asarray(columns[k], float) for k in names])
    import io as _io

    buf = _io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    return io.write_text(path, buf.getvalue())


def write_run(directory: Path, scenario, results, *, csv: bool = False, figures: bool = True,
              labels=None, extra: dict | None = None, overwrite: bool = False,
              formats=("png",), dpi: float = 150) -> Path:
    """Write everything a run produced into ``directory`` (atomically: the folder appears
    complete; ``overwrite``: replacing a folder with content, see ``prepare_output``), the
    figures in every format of ``formats`` at ``dpi``."""
    from .figures import letter_figures  # matplotlib only when a run is written

    with io.staged_directory(Path(directory), overwrite=overwrite) as stage:
        io.write_json(stage / "metrics.json", metrics_document(scenario, results, extra))
        write_timeseries(stage, results)
        if csv:
            for r in results:
                write_csv(stage / f"timeseries-{r.controller}.csv", r.columns())
        # a trajectory table beside it, named with its digest (not inline)
        io.write_text(stage / "scenario.toml", scenario.to_toml(lambda s: s.save(stage)))
        if figures:
            letter_figures(results, stage / "figures", labels=labels, formats=formats,
                           dpi=dpi)
    return Path(directory)


# ---------------------------------------------------------------------- reading a run
def load_run(directory, controller: str | None = None) -> Run:
    """The run in ``directory`` (written by ``manipctl run``, ``replay --out`` or
    ``compare --timeseries``): its time series, metrics and scenario. ``controller``: which
    run of a folder of several (a name or label; default: the first). A one-line
    ConfigError for a folder without a readable timeseries.npz, or without ``controller``.

        >>> run = load_run("runs/first")
        >>> run.frame()            # every column of SimulationResult.columns(), by t
        >>> run.metrics["max_abs_error_after_Ts"], run.joints("q")
    """
    directory = Path(directory)
    path = directory / "timeseries.npz"
    if not path.is_file():
        raise ConfigError(f"{directory}: not a run folder (no timeseries.npz)")
    labels = list(dict.fromkeys(n.split("/", 1)[0] for n in io.npz_names(path) if "/" in n))
    if labels:
        chosen = controller or labels[0]
        if chosen not in labels:
            raise ConfigError(f"--controller: '{chosen}' is not in this run "
                              f"({', '.join(labels)})")
        return Run(directory, chosen, io.read_npz(path, f"{chosen}/"))
    run = Run(directory, None, io.read_npz(path))
    if controller is not None and (directory / "metrics.json").is_file():
        names = list(run.document.get("controllers", {}))
        if controller not in names:
            raise ConfigError(f"--controller: '{controller}' is not in this run "
                              f"({', '.join(names)})")
    return run


class Run:
    """A run folder read back (``load_run``): ``stored``, the arrays of its timeseries.npz
    for the run ``label`` (None: the folder's only run); metrics, scenario and the derived
    columns read or computed when first asked for."""

    def __init__(self, directory: Path, label: str | None, stored: dict):
        self.directory, self.label, self.stored = Path(directory), label, stored

    @cached_property
    def document(self) -> dict:
        """metrics.json, all of it."""
        path = self.directory / "metrics.json"
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise ConfigError(f"{path}: not a readable metrics file ({err})") from None

    @property
    def metrics(self) -> dict:
        """This run's metrics (its entry under "controllers" in metrics.json)."""
        runs = self.document.get("controllers", {})
        if self.label is None and len(runs) == 1:
            return next(iter(runs.values()))
        if self.label not in runs:
            raise ConfigError(f"{self.directory}/metrics.json: no metrics for "
                              f"{self.label or 'its run'} (has {', '.join(runs) or 'none'})")
        return runs[self.label]

    @cached_property
    def scenario(self):
        """The resolved scenario (scenario.toml), validated."""
        from .scenario import load

        return load(self.directory / "scenario.toml")

    def joints(self, name: str, n: int | None = None) -> np.ndarray:
        """The per-joint series ``name`` (q, q_ref, tau, x1, eta, ...) as a (records x
        joints) array: ``n`` joints, default as many as there are (KeyError if missing)."""
        columns = self.stored if f"{name}_1" in self.stored or f"{name}1" in self.stored \
            else self.columns
        sep = "_" if f"{name}_1" in columns else ""         # q_1 (current) or q1 (older runs)
        count = n or next(j for j in range(len(columns) + 1)
                          if f"{name}{sep}{j + 1}" not in columns)
        for j in range(max(count, 1)):
            if f"{name}{sep}{j + 1}" not in columns:
                raise KeyError(f"{name}{sep}{j + 1} is not a file in the archive")
        return np.column_stack([columns[f"{name}{sep}{j + 1}"] for j in range(count)])

    @cached_property
    def columns(self) -> dict[str, np.ndarray]:
        """Every column of ``SimulationResult.columns()``, in its order: the stored ones
        and the ``derived`` ones, computed as the result computes them (the L2 series with
        the final time of metrics.json and the weights of scenario.toml)."""
        if "x1_1" in self.stored or "q_ref_1" not in self.stored:    # older runs stored all
            return dict(self.stored)
        q, q_ref = self.joints("q"), self.joints("q_ref")
        dq, dq_ref = self.joints("dq"), self.joints("dq_ref")
        n = q.shape[1]
        errors = {"x1": q - q_ref, "x2": dq - dq_ref}
        out: dict[str, np.ndarray] = {}
        for name, value in self.stored.items():
            out[name] = value
            for e, ref in (("x1", "q_ref"), ("x2", "dq_ref")):
                if name == f"{ref}_{n}":
                    out.update({f"{e}_{j + 1}": errors[e][:, j] for j in range(n)})
        w1, w2 = self._performance_weights()
        z = np.hstack([w1 * errors["x1"], w2 * errors["x2"]])
        out.update(metrics.l2_series(self.stored["t"], self.metrics["final_time"], z,
                                     self.joints("w")).series)
        return out

    def _performance_weights(self) -> tuple[float, float]:
        import tomllib

        path = self.directory / "scenario.toml"
        try:
            return tuple(tomllib.loads(path.read_text())["metrics"]["performance_weights"])
        except (OSError, ValueError, KeyError) as err:
            raise ConfigError(f"{path}: no [metrics] performance_weights ({err})") from None

    def frame(self):
        """``columns`` as a pandas DataFrame indexed by t (as ``SimulationResult.to_pandas``)."""
        import pandas as pd

        return pd.DataFrame(self.columns).set_index("t")
