"""The results store of a study: one SQLite file (stdlib), one row per finished run.

Each run is committed in its own transaction the moment it is stored (WAL journal), under
the unique key (study, run): an interrupted study keeps every finished run, and storing a
run twice is a no-op, so a resumed study neither recomputes nor duplicates anything. The
exception is a run stored with status 'failed' (its worker died, or the cluster lost it:
nothing was computed): it does not count as done, so a resumed study runs it again, and
the new row replaces it.

Tables
    meta(key, value)                      study id, kind, spec (JSON), envelope instants
    runs(study, run, point, draw, controller, seed, params JSON, status, funnel_kept,
         time_to_failure, metrics JSON, error, attempts, wall_s, kernel_s, worker,
         finished_at)
    trajectories(study, run, x1 BLOB)     decimated x1 (float64, ENVELOPE_POINTS x n)

``load_study(path)`` returns the runs as a pandas DataFrame (params.* and metric columns
flattened, per-joint lists as _1, _2 ...).
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import socket
import sqlite3
from pathlib import Path

import numpy as np

from ..errors import ManipctlError

FILENAME = "results.sqlite"

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    study TEXT NOT NULL, run INTEGER NOT NULL, point INTEGER NOT NULL, draw INTEGER NOT NULL,
    controller TEXT NOT NULL, seed INTEGER, params TEXT NOT NULL, status TEXT NOT NULL,
    funnel_kept INTEGER, time_to_failure REAL, metrics TEXT, error TEXT,
    attempts INTEGER NOT NULL DEFAULT 1, wall_s REAL, kernel_s REAL, worker TEXT,
    finished_at TEXT,
    PRIMARY KEY (study, run));
CREATE TABLE IF NOT EXISTS trajectories (
    study TEXT NOT NULL, run INTEGER NOT NULL, x1 BLOB NOT NULL, joints INTEGER NOT NULL,
    PRIMARY KEY (study, run));
"""

#: the columns of ``runs``, in order
_RUN_COLUMNS = ("study", "run", "point", "draw", "controller", "seed", "params", "status",
                "funnel_kept", "time_to_failure", "metrics", "error", "attempts", "wall_s",
                "kernel_s", "worker", "finished_at")
#: columns that depend on where and when a run executed, not on what it computed
VOLATILE = ("wall_s", "kernel_s", "worker", "finished_at", "attempts")


def path_of(path: str | Path) -> Path:
    p = Path(path)
    return p / FILENAME if p.is_dir() or p.suffix != ".sqlite" else p


class Store:
    def __init__(self, path: str | Path, create: bool = False):
        self.path = path_of(path)
        if not create and not self.path.is_file():
            raise ManipctlError(f"{self.path}: no results store here")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=30.0)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        self.db.executescript(SCHEMA)
        self.db.commit()

    def close(self) -> None:
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ meta
    def set_meta(self, **values) -> None:
        with self.db:
            self.db.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                                [(k, json.dumps(v)) for k, v in values.items()])

    def meta(self) -> dict:
        return {k: json.loads(v) for k, v in self.db.execute("SELECT key, value FROM meta")}

    @property
    def study(self) -> str:
        value = self.meta().get("study")
        if value is None:
            raise ManipctlError(f"{self.path}: not a study store (no study id)")
        return value

    # ------------------------------------------------------------------ runs
    def done(self) -> set[int]:
        """The runs stored with a result (every status but 'failed')."""
        return {r for (r,) in self.db.execute(
            "SELECT run FROM runs WHERE study = ? AND status != 'failed'", (self.study,))}

    def add(self, row: dict, attempts: int = 1, worker: str | None = None) -> bool:
        """Store one finished run atomically; False if it was already stored. A stored
        'failed' row is replaced (its attempts are added to the new row's)."""
        study = self.study
        traj = row.get("trajectory")
        with self.db:
            cur = self.db.execute(
                "INSERT INTO runs VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?) "
                "ON CONFLICT (study, run) DO UPDATE SET "
                + ", ".join(f"{c} = excluded.{c}" for c in _RUN_COLUMNS[2:]
                            if c != "attempts")
                + ", attempts = runs.attempts + excluded.attempts "
                "WHERE runs.status = 'failed'",
                (study, row["run"], row["point"], row["draw"], row["controller"], row["seed"],
                 json.dumps(row["params"], sort_keys=True), row["status"],
                 None if row["funnel_kept"] is None else int(row["funnel_kept"]),
                 row["time_to_failure"],
                 None if row["metrics"] is None else json.dumps(row["metrics"], sort_keys=True),
                 row["error"], attempts, row.get("wall_s"), row.get("kernel_s"),
                 worker or row.get("worker") or f"{socket.gethostname()}:{os.getpid()}",
                 _dt.datetime.now(_dt.UTC).isoformat(timespec="milliseconds")))
            if cur.rowcount and traj is not None:
                arr = np.ascontiguousarray(traj, dtype=np.float64)
                self.db.execute("INSERT OR REPLACE INTO trajectories VALUES (?,?,?,?)",
                                (study, row["run"], arr.tobytes(), arr.shape[1]))
        return bool(cur.rowcount)

    def row(self, run: int) -> dict | None:
        """The stored row of run ``run`` (None if it is not stored)."""
        found = self._select("AND run = ?", (run,))
        return found[0] if found else None

    def rows(self) -> list[dict]:
        return self._select()

    def _select(self, where: str = "", args: tuple = ()) -> list[dict]:
        cur = self.db.execute(f"SELECT * FROM runs WHERE study = ? {where} ORDER BY run",
                              (self.study, *args))
        names = [d[0] for d in cur.description]
        out = []
        for values in cur:
            r = dict(zip(names, values, strict=True))
            r["params"] = json.loads(r["params"])
            r["metrics"] = json.loads(r["metrics"]) if r["metrics"] else None
            out.append(r)
        return out

    def trajectories(self) -> dict[int, np.ndarray]:
        out = {}
        for run, blob, joints in self.db.execute(
                "SELECT run, x1, joints FROM trajectories WHERE study = ? ORDER BY run",
                (self.study,)):
            out[run] = np.frombuffer(blob, dtype=np.float64).reshape(-1, joints)
        return out


def _flatten(prefix: str, value, out: dict) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else k, v, out)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _flatten(f"{prefix}_{i + 1}", v, out)
    else:
        out[prefix] = value


def load_study(path: str | Path):
    """The runs of a study (its folder or its results.sqlite) as a pandas DataFrame, one row
    per run, indexed by run: identity columns, params.<key>, and the flattened metrics."""
    import pandas as pd

    with Store(path) as store:
        records = []
        for r in store.rows():
            flat = {k: v for k, v in r.items() if k not in ("params", "metrics")}
            flat["funnel_kept"] = None if r["funnel_kept"] is None else bool(r["funnel_kept"])
            _flatten("params", r["params"], flat)
            metrics = dict(r["metrics"] or {})
            metrics.pop("status", None)
            _flatten("", metrics, flat)
            records.append(flat)
    frame = pd.DataFrame.from_records(records)
    return frame.set_index("run") if len(frame) else frame
