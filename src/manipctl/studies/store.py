"""The results store of a study: one SQLite file (stdlib), one row per finished run.

Each run is committed in its own transaction the moment it is stored (WAL journal), under
the unique key (study, run): an interrupted study keeps every finished run, and storing a
run twice is a no-op, so a resumed study neither recomputes nor duplicates anything. The
exception is a run stored with status 'failed' (its worker died, or the cluster lost it:
nothing was computed): it does not count as done, so a resumed study runs it again, and
the new row replaces it.

One process writes a study: the writer holds an exclusive lock on ``results.sqlite.lock``
(flock: the kernel releases it however the holder dies, so a killed study leaves no stale
lock), and a second writer gets a one-line error naming the holder (host and pid).
Readers (``load_study``, ``replay``) open the store read-only, at the same time as the
writer if need be; the writer leaves the file in rollback-journal mode when it closes, so a
finished study is readable from a read-only folder too.

A file that is not a usable store (unreadable, empty, not SQLite, truncated, damaged,
locked by another program) is a one-line ``StoreError`` naming it, and nothing is ever
written into it: a schema written into an empty or damaged file would drop the runs that
its write-ahead log (``results.sqlite-wal``) still holds.

Tables
    meta(key, value)                      study id, kind, spec (JSON), envelope instants
    runs(study, run, point, draw, controller, seed, params JSON, status, funnel_kept,
         time_to_failure, metrics JSON, error, attempts, wall_s, kernel_s, worker,
         finished_at)
    trajectories(study, run, x1 BLOB)     decimated x1 (float64, ENVELOPE_POINTS x n)

``load_study(path)`` returns the runs as a pandas DataFrame (params.* and metric columns
flattened, per-joint lists as _1, _2 ...).

Layer: ``manipctl.studies``, its bottom with ``seeds``; imports only ``errors`` and ``records``
(``flatten``), and pandas inside ``load_study``. Used by ``executor``, ``study``, ``replay``,
the paper and the facade (``load_study``).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import functools
import json
import os
import socket
import sqlite3
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..errors import ManipctlError
from ..records import flatten

FILENAME = "results.sqlite"
LOCKNAME = FILENAME + ".lock"
#: how long a statement waits for a lock held by another program before it is an error
BUSY_TIMEOUT_S = 5.0

SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs (
    study TEXT NOT NULL, run INTEGER NOT NULL, point INTEGER NOT NULL, draw INTEGER NOT NULL,
    controller TEXT NOT NULL, seed INTEGER, params TEXT NOT NULL, status TEXT NOT NULL,
    funnel_kept INTEGER, time_to_failure REAL, metrics TEXT, error TEXT,
    attempts INTEGER NOT NULL DEFAULT 1, wall_s REAL, kernel_s REAL, worker TEXT,
    finished_at TEXT,
    PRIMARY KEY (study, run));
CREATE TABLE trajectories (
    study TEXT NOT NULL, run INTEGER NOT NULL, x1 BLOB NOT NULL, joints INTEGER NOT NULL,
    PRIMARY KEY (study, run));
"""
_TABLES = {"meta", "runs", "trajectories"}

#: the columns of ``runs``, in order
_RUN_COLUMNS = ("study", "run", "point", "draw", "controller", "seed", "params", "status",
                "funnel_kept", "time_to_failure", "metrics", "error", "attempts", "wall_s",
                "kernel_s", "worker", "finished_at")
#: columns that depend on where and when a run executed, not on what it computed
VOLATILE = ("wall_s", "kernel_s", "worker", "finished_at", "attempts")

_MAGIC = b"SQLite format 3\x00"
_SQLITE_REASONS = {
    "file is not a database": "not a results store (not an SQLite database)",
    "database disk image is malformed": "damaged (SQLite: database disk image is malformed)",
    "database or disk is full": "the disk is full",
    "attempt to write a readonly database": "read-only (cannot write the store)",
    "unable to open database file": "cannot open the store",
}


class StoreError(ManipctlError):
    """A results store that cannot be read or written, or a study that another process
    writes: one line naming the file."""


def path_of(path: str | Path) -> Path:
    p = Path(path)
    return p / FILENAME if p.is_dir() or p.suffix != ".sqlite" else p


def _reason(err: sqlite3.Error) -> str:
    text = str(err)
    if text == "database is locked":
        return f"locked by another program (waited {BUSY_TIMEOUT_S:g} s)"
    return _SQLITE_REASONS.get(text, f"SQLite: {text}")


def _reported(method):
    """Store methods raise StoreError (one line, naming the file) for any SQLite error."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except sqlite3.Error as err:
            raise StoreError(f"{self.path}: {_reason(err)}") from None
    return wrapper


def check_file(path: Path) -> bool:
    """What can be told of ``path`` before SQLite opens it: readable, not empty, an SQLite
    file. Returns whether it is shorter than its header says: a truncated copy, or a store
    whose write-ahead log (``-wal``) still holds pages a checkpoint had begun to copy (a
    full disk or a kill during a save, or a reader during one): SQLite tells which
    (``Store`` runs its ``quick_check`` then)."""
    try:
        with open(path, "rb") as fh:
            header = fh.read(100)
            size = os.fstat(fh.fileno()).st_size
    except FileNotFoundError:
        raise StoreError(f"{path}: no results store here") from None
    except OSError as err:
        raise StoreError(f"{path}: cannot read the store ({err.strerror})") from None
    wal = path.with_name(path.name + "-wal")
    if size == 0:
        kept = f"; {wal.name} is left as it is" if wal.exists() else ""
        raise StoreError(f"{path}: empty file (0 bytes), not a results store{kept}")
    if len(header) < 100 or not header.startswith(_MAGIC):
        raise StoreError(f"{path}: not a results store (not an SQLite database)")
    return header[24:28] == header[92:96] and size < _header_size(header)  # size field valid


def _header_size(header: bytes) -> int:
    page = int.from_bytes(header[16:18], "big")
    return (65536 if page == 1 else page) * int.from_bytes(header[28:32], "big")


class WriterLock:
    """The exclusive lock of a study's writer: flock on ``path``, which names the holder.
    The holder removes the file when it is done; a process that locked a file just removed
    takes the new one instead (the inode check)."""

    def __init__(self, path: Path):
        self.path = path
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
            except OSError as err:          # e.g. a read-only folder: no writer there
                raise StoreError(f"{path.parent}: cannot write the study here "
                                 f"({err.strerror})") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.read(fd, 256).decode(errors="replace").strip()
                os.close(fd)
                raise StoreError(f"{path.parent}: the study is being written by "
                                 f"{holder or 'another process'}; wait for it to finish "
                                 f"(or stop it) and --resume") from None
            try:
                current = os.stat(path)
            except FileNotFoundError:
                current = None
            if current is not None and os.path.samestat(os.fstat(fd), current):
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{socket.gethostname()} pid {os.getpid()}\n".encode())
        self.fd = fd

    def release(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            if os.path.samestat(os.fstat(self.fd), os.stat(self.path)):   # still ours
                os.unlink(self.path)
        os.close(self.fd)


class Store:
    """A study's store: read-only by default; ``write``: the study's one writer (takes the
    lock); ``create``: a new store (the file must not exist), the writer of it. ``accept``:
    called with the stored meta before anything is written (it raises to refuse the
    store: then nothing at all is written into it)."""

    def __init__(self, path: str | Path, create: bool = False, write: bool = False,
                 accept=None):
        self.path = path_of(path)
        self.writable = create or write
        self.db = None
        self._lock = None
        self._opened = False             # the file proved a store: close() may write to it
        short = False
        if create:
            if self.path.exists():
                raise StoreError(f"{self.path}: exists already (a new store is made only "
                                 f"where none is)")
            self.path.parent.mkdir(parents=True, exist_ok=True)
        else:
            short = check_file(self.path)
        try:
            self._open(create, short, accept)
        except BaseException:
            self.close()
            raise

    @_reported
    def _open(self, create: bool, short: bool = False, accept=None) -> None:
        if self.writable:
            self._lock = WriterLock(self.path.with_name(LOCKNAME))
            self.db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S)
        else:
            self.db = sqlite3.connect(f"{self.path.absolute().as_uri()}?mode=ro", uri=True,
                                      timeout=BUSY_TIMEOUT_S)
        if create:
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.executescript(SCHEMA)
        else:                    # read before anything is written: a damaged file stops here
            if short:
                self._check_short()
            tables = {name for (name,) in self.db.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            if not _TABLES <= tables:
                raise StoreError(f"{self.path}: not a results store (an SQLite file without "
                                 f"the study tables)")
            if accept is not None:
                accept(self.meta())
            if self.writable:
                self.db.execute("PRAGMA journal_mode=WAL")
        if self.writable:
            self.db.execute("PRAGMA synchronous=NORMAL")
        self._opened = True

    def _check_short(self) -> None:
        """A file shorter than its header: usable if SQLite reads every page (from the file
        or from the write-ahead log), else truncated."""
        try:
            verdict = self.db.execute("PRAGMA quick_check").fetchall()
        except sqlite3.DatabaseError:
            verdict = None
        if verdict != [("ok",)]:
            with open(self.path, "rb") as fh:
                header = fh.read(100)
                size = os.fstat(fh.fileno()).st_size
            raise StoreError(f"{self.path}: truncated ({size} of {_header_size(header)} "
                             f"bytes), not a usable results store")

    def close(self) -> None:
        if self.db is not None:
            if self.writable and self._opened:
                # back to a rollback journal, readable from a read-only folder; skipped
                # (the store stays in WAL mode) while a reader has it open
                with contextlib.suppress(sqlite3.Error):
                    self.db.execute("PRAGMA busy_timeout = 0")
                    self.db.execute("PRAGMA journal_mode=DELETE")
            self.db.close()
            self.db = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ meta
    @_reported
    def set_meta(self, **values) -> None:
        with self.db:
            self.db.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                                [(k, json.dumps(v)) for k, v in values.items()])

    @_reported
    def meta(self) -> dict:
        return {k: json.loads(v) for k, v in self.db.execute("SELECT key, value FROM meta")}

    @_reported
    def meta_value(self, key: str):
        """One entry of ``meta`` (None when absent), the others not read: the spec, with a
        trajectory table's samples, may be tens of MB of JSON."""
        row = self.db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else json.loads(row[0])

    @property
    def study(self) -> str:
        value = self.meta_value("study")        # read at every run stored
        if value is None:
            raise StoreError(f"{self.path}: not a study store (no study id)")
        return value

    # ------------------------------------------------------------------ runs
    @_reported
    def done(self) -> set[int]:
        """The runs stored with a result (every status but 'failed')."""
        return {r for (r,) in self.db.execute(
            "SELECT run FROM runs WHERE study = ? AND status != 'failed'", (self.study,))}

    @_reported
    def count(self) -> int:
        """The number of stored rows ('failed' ones included)."""
        return self.db.execute("SELECT count(*) FROM runs").fetchone()[0]

    @_reported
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

    @_reported
    def row(self, run: int) -> dict | None:
        """The stored row of run ``run`` (None if it is not stored)."""
        found = self._select("AND run = ?", (run,))
        return found[0] if found else None

    @_reported
    def rows(self) -> list[dict]:
        return self._select()

    def each_row(self) -> Iterator[dict]:
        """The stored rows one at a time, in run order (``rows`` without holding them all:
        a study's summary of 100,000 runs)."""
        try:
            yield from self._parsed(self._cursor())
        except sqlite3.Error as err:
            raise StoreError(f"{self.path}: {_reason(err)}") from None

    def _select(self, where: str = "", args: tuple = ()) -> list[dict]:
        return list(self._parsed(self._cursor(where, args)))

    def _cursor(self, where: str = "", args: tuple = ()):
        return self.db.execute(f"SELECT * FROM runs WHERE study = ? {where} ORDER BY run",
                               (self.study, *args))

    @staticmethod
    def _parsed(cur) -> Iterator[dict]:
        names = [d[0] for d in cur.description]
        for values in cur:
            r = dict(zip(names, values, strict=True))
            r["params"] = json.loads(r["params"])
            r["metrics"] = json.loads(r["metrics"]) if r["metrics"] else None
            yield r

    @_reported
    def trajectories(self) -> dict[int, np.ndarray]:
        out = {}
        for run, blob, joints in self.db.execute(
                "SELECT run, x1, joints FROM trajectories WHERE study = ? ORDER BY run",
                (self.study,)):
            out[run] = np.frombuffer(blob, dtype=np.float64).reshape(-1, joints)
        return out


def load_study(path: str | Path):
    """The runs of a study (its folder or its results.sqlite) as a pandas DataFrame, one row
    per run, indexed by run: identity columns, params.<key>, and the flattened metrics.
    The store is opened read-only (a study being written can be read); StoreError for a
    file that is not a usable store."""
    import pandas as pd

    with Store(path) as store:
        records = []
        for r in store.rows():
            flat = {k: v for k, v in r.items() if k not in ("params", "metrics")}
            flat["funnel_kept"] = None if r["funnel_kept"] is None else bool(r["funnel_kept"])
            flatten("params", r["params"], flat)
            metrics = dict(r["metrics"] or {})
            metrics.pop("status", None)
            flatten("", metrics, flat)
            records.append(flat)
    frame = pd.DataFrame.from_records(records)
    return frame.set_index("run") if len(frame) else frame
