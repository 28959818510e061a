"""Small named signal components: a signal is the sum of its components.

Each component is a frozen dataclass with the common fields
    joints  1-based joints it acts on (all joints when omitted)
    start   time it switches on (s), default 0
    stop    time it switches off (s), default never
and a few of its own. Per-joint values may be one number (the same on every joint it acts
on) or a list with one entry per joint it acts on. ``rows(n)`` turns a component into rows
of the kernels' signal table (``manipctl.kernels.signals``).

Two components are trajectories, piecewise polynomials whose segments follow the table's
term rows (``Piecewise``; the fits are in ``scenario.trajectories``):

- ``table``: samples of q (and optionally q', q'') at times t, from a CSV or npz ``file``
  (a relative path is relative to the scenario file) or given inline as ``t`` and
  ``samples``, joined by a C2 spline. They are read and checked once (``Samples``) and
  carried as arrays; a run's scenario.toml names a copy written beside it
  (``table-<digest>.npz``, with its ``sha256``; ``source`` records the file they came
  from), so that it replays anywhere, identically, and refuses a copy that changed;
- ``quintic``: minimum-jerk segments at rest through via ``points`` with ``durations``.

Layer: ``manipctl.scenario``; imports ``scenario.trajectories``, ``config``, ``errors`` and
``kernels.signals``. Used by ``scenario.scenario``, ``scenario.sections`` and the simulation
layer.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..config import as_table, coerce, parse, require, unknown_key
from ..errors import ConfigError
from ..kernels import signals as k
from . import trajectories

PerJoint = float | tuple[float, ...]


def per_joint(value: PerJoint, count: int, where: str, per: str = "joint") -> np.ndarray:
    """Broadcast a per-joint value to ``count`` entries, or fail naming ``where``; ``per``
    says which joints the entries are for (``listed joint`` for a component's joints)."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.size == 1:
        return np.full(count, float(arr[0]))
    if arr.size != count:
        raise ConfigError(f"{where}: expected 1 value, or one per {per} ({count}) "
                          f"(got {arr.size})")
    return arr.copy()


@dataclass(frozen=True, kw_only=True)
class Component:
    type_name: ClassVar[str] = ""
    joints: tuple[int, ...] | None = None
    start: float = 0.0
    stop: float = math.inf

    def __post_init__(self):
        require(self.start >= 0.0, "start", "must be >= 0", self.start)
        require(self.stop > self.start, "stop", "must be greater than start", self.stop)
        if self.joints is not None:
            require(len(self.joints) > 0, "joints", "must list at least one joint")
            require(all(j >= 1 for j in self.joints), "joints", "are 1-based", self.joints)
            require(len(set(self.joints)) == len(self.joints), "joints",
                    "must not list a joint twice", self.joints)

    def targets(self, n: int, where: str) -> list[int]:
        joints = list(range(1, n + 1)) if self.joints is None else list(self.joints)
        for j in joints:
            if j > n:
                raise ConfigError(f"{where}.joints: joint {j} does not exist (the arm has {n})")
        return [j - 1 for j in joints]

    def breakpoints(self) -> list[float]:
        return [t for t in (self.start, self.stop) if math.isfinite(t)]

    def rows(self, n: int, where: str) -> np.ndarray:
        raise NotImplementedError

    def horizon_error(self, horizon: float) -> str | None:
        """Why this component cannot serve a run of ``horizon`` seconds (None: it can)."""
        return None

    def broadcast(self, name: str, n: int, where: str) -> np.ndarray:
        """The field ``name`` broadcast to the joints this component acts on."""
        count = len(self.targets(n, where))
        per = "joint" if self.joints is None else "listed joint"
        return per_joint(getattr(self, name), count, f"{where}.{name}", per)

    def _rows(self, n, where, kind, a, b=0.0, c=0.0):
        """Rows of kind ``kind``; a, b, c are field names (or arrays broadcast already)."""
        idx = self.targets(n, where)
        out = np.zeros((len(idx), k.ROW_WIDTH))
        out[:, k.CHANNEL] = idx
        out[:, k.KIND] = kind
        out[:, k.START] = self.start
        out[:, k.STOP] = self.stop
        for col, value in ((k.A, a), (k.B, b), (k.C, c)):
            out[:, col] = self.broadcast(value, n, where) if isinstance(value, str) else value
        return out

    def to_table(self) -> dict:
        table = {"type": self.type_name}
        for key, value in as_table(self).items():
            if key == "stop" and value == math.inf:
                continue
            table[key] = value
        return table


@dataclass(frozen=True, kw_only=True)
class Constant(Component):
    """value (from start to stop)."""

    type_name: ClassVar[str] = "constant"
    value: PerJoint

    def rows(self, n, where):
        return self._rows(n, where, k.CONSTANT, "value")


@dataclass(frozen=True, kw_only=True)
class Step(Constant):
    """value from ``start`` on: a step (a constant with a start time)."""

    type_name: ClassVar[str] = "step"


@dataclass(frozen=True, kw_only=True)
class Sine(Component):
    """amplitude sin(omega t + phase), omega in rad/s, t absolute time."""

    type_name: ClassVar[str] = "sine"
    amplitude: PerJoint
    omega: PerJoint
    phase: PerJoint = 0.0

    def rows(self, n, where):
        return self._rows(n, where, k.SINE, "amplitude", "omega", "phase")


@dataclass(frozen=True, kw_only=True)
class Cosine(Sine):
    """amplitude cos(omega t + phase)."""

    type_name: ClassVar[str] = "cosine"

    def rows(self, n, where):
        phase = self.broadcast("phase", n, where) + math.pi / 2
        return self._rows(n, where, k.SINE, "amplitude", "omega", phase)


@dataclass(frozen=True, kw_only=True)
class Ramp(Component):
    """slope (t - start) from start to stop."""

    type_name: ClassVar[str] = "ramp"
    slope: PerJoint

    def rows(self, n, where):
        return self._rows(n, where, k.RAMP, "slope")


@dataclass(frozen=True, kw_only=True)
class SmoothStep(Component):
    """A quintic (C2) transition from 0 to ``value`` over ``duration`` seconds after start."""

    type_name: ClassVar[str] = "smoothstep"
    value: PerJoint
    duration: float

    def __post_init__(self):
        super().__post_init__()
        require(self.duration > 0, "duration", "must be > 0", self.duration)

    def rows(self, n, where):
        return self._rows(n, where, k.SMOOTHSTEP, "value", "duration")


@dataclass(frozen=True, kw_only=True)
class Piecewise(Component):
    """A trajectory of polynomial segments, one PPOLY row per joint it acts on."""

    def pieces(self, n: int, where: str) -> tuple[np.ndarray, np.ndarray]:
        """(knots (S,), coefficients (joints it acts on, S, 6)): segment s is
        sum_j c_j (t - knot_s)^j from knot s on."""
        raise NotImplementedError

    def rows(self, n, where):
        return self.rows_of(self.pieces(n, where), n, where)

    def rows_of(self, pieces: tuple[np.ndarray, np.ndarray], n: int, where: str
                ) -> np.ndarray:
        """The PPOLY rows of ``pieces`` (``pieces(n, where)``, made once by the caller):
        row j's column A is its joint's block index here (``table`` places the blocks)."""
        knots, coeff = pieces
        return self._rows(n, where, k.PPOLY, np.arange(coeff.shape[0], dtype=float),
                          float(knots.size))


@dataclass(frozen=True, kw_only=True)
class Table(Piecewise):
    """Samples at times t joined by a C2 spline (``trajectories.spline``). ``samples``
    (``trajectories.Samples``, read and checked once) has one row per time and, like the
    columns of a CSV after t, c columns q_1..q_c, then optionally c columns q'_1..q'_c and
    c columns q''_1..q''_c, for the c joints it acts on. ``parse_components`` makes them
    from ``file`` (CSV or npz, ``trajectories.read``) or from inline ``t`` and ``samples``
    lists; ``source`` is the file they came from (recorded, not read back)."""

    type_name: ClassVar[str] = "table"
    samples: trajectories.Samples
    source: str | None = None

    @property
    def t(self) -> np.ndarray:
        return self.samples.t

    def _from(self) -> str:
        return f" (file '{self.source}')" if self.source else ""

    def blocks(self, n: int, where: str) -> list[np.ndarray]:
        """[q] or [q, q'] or [q, q', q''] (samples x joints) for the joints it acts on."""
        count = len(self.targets(n, where))
        data = self.samples.values
        width = data.shape[1]
        if width not in (count, 2 * count, 3 * count):
            raise ConfigError(
                f"{where}: {width} columns after t{self._from()}; for {count} joint"
                f"{'s' if count > 1 else ''} expected {count} (q), {2 * count} (q, q') or "
                f"{3 * count} (q, q', q'')")
        return [data[:, i * count:(i + 1) * count] for i in range(width // count)]

    def pieces(self, n, where):
        return trajectories.spline(self.samples.t, *self.blocks(n, where))

    def horizon_error(self, horizon):
        until = min(self.stop, horizon)
        table = f"the table{self._from()}"
        if self.t[0] > self.start:
            return (f"{table} starts at t = {self.t[0]:g} s, after the component's start "
                    f"{self.start:g} s: it must cover [start, horizon]")
        if self.t[-1] < until:
            return (f"{table} ends at t = {self.t[-1]:g} s, before the horizon {until:g} s "
                    "(sim.horizon): it must cover [start, horizon]")
        return None


@dataclass(frozen=True, kw_only=True)
class Quintic(Piecewise):
    """Minimum-jerk segments at rest through via ``points`` (each one value per joint it
    acts on), the i-th segment taking ``durations[i]`` seconds, from ``start`` on; the last
    point is held afterwards (``trajectories.min_jerk``)."""

    type_name: ClassVar[str] = "quintic"
    points: tuple[tuple[float, ...], ...]
    durations: tuple[float, ...]

    def __post_init__(self):
        super().__post_init__()
        require(len(self.points) >= 2, "points", "give at least two via points")
        require(len({len(p) for p in self.points}) == 1, "points",
                "every via point needs the same number of values")
        require(len(self.durations) == len(self.points) - 1, "durations",
                f"expected one per segment ({len(self.points) - 1}) "
                f"(got {len(self.durations)})")
        require(all(d > 0 for d in self.durations), "durations", "must be > 0",
                self.durations)

    def times(self) -> np.ndarray:
        return self.start + np.concatenate([[0.0], np.cumsum(self.durations)])

    def pieces(self, n, where):
        count = len(self.targets(n, where))
        width = len(self.points[0])
        if width not in (1, count):
            per = "joint" if self.joints is None else "listed joint"
            raise ConfigError(f"{where}.points: expected 1 value, or one per {per} "
                              f"({count}), in every via point (got {width})")
        points = np.asarray(self.points, dtype=float)
        return trajectories.min_jerk(self.times(), np.broadcast_to(points, (len(points),
                                                                            count)))

    def breakpoints(self) -> list[float]:
        """Start, stop and the via times: the jerk jumps there."""
        return sorted(set(super().breakpoints()) | set(self.times().tolist()))


TYPES: dict[str, type[Component]] = {
    cls.type_name: cls for cls in (Constant, Step, Sine, Cosine, Ramp, SmoothStep, Table,
                                   Quintic)
}


#: the keys of a table component in a scenario file
TABLE_KEYS = ("joints", "start", "stop", "file", "sha256", "t", "samples", "source")


def _table_samples(rest: dict, here: str, base: Path | None) -> dict:
    """A table component's ``file``, or its inline ``t`` and ``samples`` lists, replaced by
    its ``Samples`` (read and checked once; one that is given already is kept). ``sha256``,
    written with a table's file (``textual``): the samples must be those it names."""
    for key in rest:
        if key not in TABLE_KEYS:
            raise unknown_key(key, TABLE_KEYS, here)
    digest = rest.pop("sha256", None)
    if "file" in rest:
        for key in ("t", "samples"):
            if key in rest:
                raise ConfigError(f"{here}.{key}: give either file or the samples, not both")
        path, samples = _read_table_file(rest.pop("file"), here, base)
        rest.setdefault("source", str(path))
        where = f"{here}.file '{path}'"
    elif isinstance(rest.get("samples"), trajectories.Samples):
        samples, where = rest["samples"], f"{here}.samples"
    else:
        for key in ("t", "samples"):
            if key not in rest:
                raise ConfigError(f"{here}.{key}: missing (required: a table gives a file, "
                                  "or t and samples)")
        t = coerce(rest.pop("t"), tuple[float, ...], f"{here}.t")
        rows = coerce(rest["samples"], tuple[tuple[float, ...], ...], f"{here}.samples")
        source = f" (file '{rest['source']}')" if rest.get("source") else ""
        if len({len(row) for row in rows}) > 1:
            raise ConfigError(f"{here}.samples: every row needs the same number of "
                              f"values{source}")
        try:
            samples = trajectories.Samples(np.asarray(t), np.asarray(rows))
        except trajectories.TableError as err:
            raise ConfigError(f"{here}.samples: {err}{source}") from None
        where = f"{here}.samples"
    if digest is not None and digest != samples.digest:
        raise ConfigError(f"{where}: not the samples this scenario was written with (sha256 "
                          f"{str(digest)[:16]}..., these {samples.digest[:16]}...): restore "
                          "them")
    return {**rest, "samples": samples}


def _read_table_file(file, here: str, base: Path | None
                     ) -> tuple[Path, trajectories.Samples]:
    """(the resolved path, its samples) of a table component's ``file``."""
    path = Path(str(file))
    if not path.is_absolute():
        path = (base or Path.cwd()) / path
    try:
        path = path.resolve()
    except (OSError, RuntimeError):         # a loop of symbolic links
        raise ConfigError(f"{here}.file: '{path}' is a loop of symbolic links") from None
    if path.is_dir():
        raise ConfigError(f"{here}.file: '{path}' is a folder, not a table of samples")
    if not path.exists():
        raise ConfigError(f"{here}.file: no such file '{path}'")
    if not path.is_file():                  # read, a FIFO would wait for ever
        raise ConfigError(f"{here}.file: '{path}' is not a regular file (a FIFO, a "
                          "device?), not a table of samples")
    try:
        return path, trajectories.Samples(*trajectories.read(path))
    except trajectories.TableError as err:
        raise ConfigError(f"{here}.file '{path}': {err}") from None


def textual(value, table_file=None):
    """``value`` (a scenario table, or any part of one) ready for TOML or JSON: each
    trajectory table's ``Samples`` written by ``table_file(samples)`` (which returns the
    file's name, relative to the written scenario) and named by it and its ``sha256``, or,
    without ``table_file``, inline ``t`` and ``samples`` lists (a small table)."""
    if isinstance(value, dict):
        samples = value.get("samples")
        if isinstance(samples, trajectories.Samples):
            rest = {k: textual(v) for k, v in value.items() if k != "samples"}
            if table_file is None:
                return {**rest, "t": samples.t.tolist(), "samples": samples.values.tolist()}
            return {**rest, "file": table_file(samples), "sha256": samples.digest}
        return {k: textual(v, table_file) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [textual(v, table_file) for v in value]
    return value


def parse_components(value, where: str, base: Path | None = None) -> tuple[Component, ...]:
    """Components from their tables; ``base`` is the folder relative files are in (the
    scenario file's; default the working folder)."""
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list | tuple):
        raise ConfigError(f"{where}: expected a list of components (got {value!r})")
    out = []
    for i, table in enumerate(value):
        here = f"{where}.{i}"
        if isinstance(table, Component):
            out.append(table)
            continue
        if not isinstance(table, dict) or "type" not in table:
            raise ConfigError(f"{here}: a component needs a 'type' ({', '.join(TYPES)})")
        kind = table["type"]
        if not isinstance(kind, str) or kind not in TYPES:
            raise ConfigError(f"{here}.type: unknown component {kind!r} ({', '.join(TYPES)})")
        rest = {key: val for key, val in table.items() if key != "type"}
        if rest.get("stop") == math.inf:          # stop = inf: never, as when omitted
            del rest["stop"]
        if kind == Table.type_name:
            rest = _table_samples(rest, here, base)
        out.append(parse(TYPES[kind], rest, here))
    return tuple(out)


#: the kernel tables of sums with a trajectory table, shared by the process (``table``):
#: at most SHARED_TABLES of them, and beyond the newest at most SHARED_BYTES (a 150 MB
#: CSV of two joints is a 0.3 GB table), least recently used first out
SHARED_TABLES = 4
SHARED_BYTES = 1 << 30
_SHARED: OrderedDict[tuple, np.ndarray] = OrderedDict()
_SHARED_LOCK = threading.Lock()


def table(components: tuple[Component, ...], n: int, where: str) -> np.ndarray:
    """The kernel signal table of a sum of components: their term rows, then (when a
    component is piecewise) an END row and the segment blocks its PPOLY rows point to.

    One with a trajectory table is made once per process and the same array is returned
    to every caller, every run of a study (keyed by the components, the samples by their
    digest, and n: all its content depends on; a bounded cache, ``SHARED_TABLES``): read
    it, never write it. It is not flagged read-only because numba types a read-only array
    apart, which would compile the closed loop a second time; the kernels that read it
    are tested not to write it (tests/test_table_sharing.py)."""
    components = tuple(components)
    if not any(isinstance(c, Table) for c in components):
        return _table(components, n, where)
    key = (components, n)
    with _SHARED_LOCK:          # one build at a time: a second caller waits for the first
        if key in _SHARED:
            _SHARED.move_to_end(key)
            return _SHARED[key]
        made = _table(components, n, where)
        _SHARED[key] = made
        while len(_SHARED) > 1 and (len(_SHARED) > SHARED_TABLES or sum(
                a.nbytes for a in _SHARED.values()) > SHARED_BYTES + made.nbytes):
            _SHARED.popitem(last=False)
        return made


def shared_tables() -> int:
    """How many kernel tables ``table`` holds now (for tests and benchmarks)."""
    return len(_SHARED)


def _table(components: tuple[Component, ...], n: int, where: str) -> np.ndarray:
    """The table made: the segment blocks written in place into the one array (a large
    trajectory's blocks are not made apart and stacked: that held it twice)."""
    parts, blocks = [], []          # blocks: (knots, coefficients) of one PPOLY row
    for i, c in enumerate(components):
        here = f"{where}.{i}"
        if isinstance(c, Piecewise):
            knots, coeff = c.pieces(n, here)
            rows = c.rows_of((knots, coeff), n, here)
            rows[:, k.A] += len(blocks)                # this table's block index
            blocks += [(knots, joint) for joint in coeff]
        else:
            rows = c.rows(n, here)
        parts.append(rows)
    terms = np.vstack(parts) if parts else k.EMPTY.copy()
    if not blocks:
        return np.ascontiguousarray(terms)
    sizes = [knots.size for knots, _ in blocks]
    first = terms.shape[0] + 1                          # after the terms and END
    starts = first + np.concatenate([[0], np.cumsum(sizes[:-1])]).astype(int)
    ppoly = terms[:, k.KIND] == k.PPOLY
    terms[ppoly, k.A] = starts[terms[ppoly, k.A].astype(int)]
    out = np.zeros((first + sum(sizes), k.ROW_WIDTH))
    out[:terms.shape[0]] = terms
    out[terms.shape[0], k.KIND] = k.END
    for start, (knots, coeff) in zip(starts, blocks, strict=True):
        out[start:start + knots.size, k.SEG_T] = knots
        out[start:start + knots.size, k.SEG_C:k.SEG_C + k.SEG_COEFFICIENTS] = coeff
    return out


def horizon_errors(components: tuple[Component, ...], horizon: float, where: str) -> None:
    """Fail naming the first component that cannot serve a run of ``horizon`` seconds."""
    for i, c in enumerate(components):
        why = c.horizon_error(horizon)
        if why:
            raise ConfigError(f"{where}.{i}: {why}")


def evaluate(components: tuple[Component, ...], n: int, t: float) -> np.ndarray:
    """The value of a sum of components at time t (for validation and tests)."""
    out = np.zeros(n)
    k.value(table(components, n, "signal"), float(t), float(t), out)
    return out


__all__ = ["Component", "TYPES", "parse_components", "table", "evaluate", "per_joint",
           "horizon_errors", "textual"]
