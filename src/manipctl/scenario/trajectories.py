"""Sampled and via-point trajectories as piecewise polynomials (the PPOLY rows of
``kernels.signals``): a few lines of numpy, no spline library.

``spline(t, q, dq=None, ddq=None)`` turns samples into segments of degree <= 5 whose value,
slope and curvature are continuous at every sample (C2), so that the q_d, q_d' and q_d''
a law reads are one consistent trajectory:

- t and q only: the cubic spline with not-a-knot ends (scipy's ``CubicSpline`` and
  ``make_interp_spline(k=3)`` default, which it equals to rounding); not-a-knot needs
  four samples;
- t, q and q': the quintic through q and q' at every sample, its curvature at the samples
  the not-a-knot spline of the given q' (so q'' is the slope of a C2 fit of q');
- t, q, q' and q'': the quintic Hermite segments through all three.

``min_jerk(times, points)`` gives the minimum-jerk segments through via points at rest:
each segment is the quintic with zero velocity and acceleration at both ends (the
minimum-jerk motion between two rest states, Flash and Hogan 1985).

``read(path)`` reads a table file: CSV (columns t, q_1..q_c, optionally q'_1..q'_c and
q''_1..q''_c; an optional header line; '#' comments) or npz (arrays t, q and optionally
dq, ddq, each samples x joints; or t and ``samples``, the columns of a CSV after t, as
``save`` writes them).

``Samples`` is a table read and checked once: read-only arrays and their digest, compared,
hashed, copied and pickled by what they hold, never element by element, so that a scenario
(or a study's thousand runs) carries a table of millions of samples at no cost per run.

Layer: ``manipctl.scenario``, its bottom; imports numpy, numba (one tridiagonal solve) and
``io``. Used by ``scenario.components`` and the studies (``spec``).
"""

from __future__ import annotations

import hashlib
from io import StringIO
from pathlib import Path

import numba
import numpy as np

from .. import io

#: fewest samples of a table: a not-a-knot cubic needs four
MIN_SAMPLES = 4


class TableError(ValueError):
    """A table that breaks a rule (the message states the rule)."""


def check(t: np.ndarray, columns: dict[str, np.ndarray]) -> None:
    """The rules of a table: at least four samples, t strictly increasing, every value
    finite, each of ``columns`` (name -> samples x joints) one row per sample."""
    if t.ndim != 1:
        raise TableError(f"t must be one time per sample (got shape {t.shape})")
    if t.size < MIN_SAMPLES:
        raise TableError(f"needs at least {MIN_SAMPLES} samples for a C2 spline "
                         f"(got {t.size})")
    for name, values in {"t": t, **columns}.items():
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            raise TableError(f"{name} must be finite (sample {bad[0][0] + 1}: "
                             f"{values[tuple(bad[0])]})")
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        raise TableError(f"t must increase strictly (sample {i + 1}: t = {t[i]:g} after "
                         f"{t[i - 1]:g})")
    for name, values in columns.items():
        if values.ndim != 2 or values.shape[0] != t.size:
            raise TableError(f"{name} must have one row per sample ({t.size}) "
                             f"(got shape {values.shape})")


class Samples:
    """The samples of a table, checked (``check``) once: ``t`` (N,) and ``values`` (N, k),
    the columns of a CSV after t, read-only float64; ``digest``, the SHA-256 of both (the
    table's identity: equal digests, equal samples)."""

    __slots__ = ("t", "values", "digest")

    def __init__(self, t, values):
        t = np.ascontiguousarray(t, dtype=np.float64)
        values = np.ascontiguousarray(values, dtype=np.float64)
        if values.ndim == 1:
            values = values[:, None]
        check(t, {"samples": values})
        for array in (t, values):
            array.flags.writeable = False
        digest = hashlib.sha256(f"{values.shape}".encode())
        digest.update(t.astype("<f8").tobytes())
        digest.update(values.astype("<f8").tobytes())
        self.t, self.values, self.digest = t, values, digest.hexdigest()

    def __eq__(self, other):
        return isinstance(other, Samples) and other.digest == self.digest

    def __hash__(self):
        return hash(self.digest)

    def __repr__(self):
        return f"Samples({self.t.size} x {self.values.shape[1]}, sha256 {self.digest[:12]})"

    def __copy__(self):
        return self                                 # immutable: a copy is itself

    def __deepcopy__(self, memo):
        return self

    def name(self) -> str:
        """The file name ``save`` gives it: ``table-<first 16 hex digits>.npz``."""
        return f"table-{self.digest[:16]}.npz"

    def save(self, folder: Path) -> str:
        """Write it into ``folder`` (atomically; once: the name is its digest) and return
        the file's name, which ``read`` reads back bit for bit."""
        path = Path(folder) / self.name()
        if not path.is_file():
            io.write_npz(path, {"t": self.t, "samples": self.values})
        return path.name

    def to_bytes(self) -> bytes:
        """Rows (N, 1 + k), t first, little-endian float64 (``from_bytes``'s input)."""
        return np.column_stack([self.t, self.values]).astype("<f8").tobytes()

    @classmethod
    def from_bytes(cls, data: bytes, columns: int) -> Samples:
        rows = np.frombuffer(data, dtype="<f8").reshape(-1, columns + 1)
        return cls(rows[:, 0], rows[:, 1:])


def _not_a_knot_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Slopes at the knots of the not-a-knot cubic spline through (x, y) (y: samples x
    columns): the tridiagonal system of scipy's CubicSpline."""
    dx = np.diff(x)
    slope = np.diff(y, axis=0) / dx[:, None]
    n = x.size
    lower, diag, upper = np.zeros(n), np.zeros(n), np.zeros(n)
    rhs = np.zeros_like(y)
    diag[1:-1] = 2.0 * (dx[:-1] + dx[1:])
    lower[1:-1] = dx[1:]                       # coefficient of s[i-1] in row i
    upper[1:-1] = dx[:-1]                      # coefficient of s[i+1] in row i
    rhs[1:-1] = 3.0 * (dx[1:, None] * slope[:-1] + dx[:-1, None] * slope[1:])
    # not-a-knot: the third derivative is continuous at the second and last-but-one knots
    d0 = x[2] - x[0]
    diag[0], upper[0] = dx[1], d0
    rhs[0] = ((dx[0] + 2.0 * d0) * dx[1] * slope[0] + dx[0] ** 2 * slope[1]) / d0
    d1 = x[-1] - x[-3]
    lower[-1], diag[-1] = d1, dx[-2]
    rhs[-1] = (dx[-1] ** 2 * slope[-2] + (2.0 * d1 + dx[-1]) * dx[-2] * slope[-1]) / d1
    return _tridiagonal(lower, diag, upper, rhs)


@numba.njit(cache=True)
def _tridiagonal(lower, diag, upper, rhs):
    """x with lower[i] x[i-1] + diag[i] x[i] + upper[i] x[i+1] = rhs[i] (rhs: rows x
    columns): forward elimination, then back substitution (every pivot stays positive);
    compiled, as a loop over 10^5 knots took seconds in Python."""
    n = diag.size
    c, d = np.zeros(n), np.zeros_like(rhs)
    c[0] = upper[0] / diag[0]
    d[0] = rhs[0] / diag[0]
    for i in range(1, n):
        pivot = diag[i] - lower[i] * c[i - 1]
        c[i] = upper[i] / pivot
        d[i] = (rhs[i] - lower[i] * d[i - 1]) / pivot
    s = np.zeros_like(rhs)
    s[-1] = d[-1]
    for i in range(n - 2, -1, -1):
        s[i] = d[i] - c[i] * s[i + 1]
    return s


def _quintic(h, p0, v0, a0, p1, v1, a1) -> np.ndarray:
    """Coefficients (..., 6) of the quintic on [0, h] with value, slope and curvature
    p, v, a at both ends."""
    dp = p1 - p0
    c3 = (20.0 * dp - (8.0 * v1 + 12.0 * v0) * h - (3.0 * a0 - a1) * h**2) / (2.0 * h**3)
    c4 = (-30.0 * dp + (14.0 * v1 + 16.0 * v0) * h + (3.0 * a0 - 2.0 * a1) * h**2) / (
        2.0 * h**4)
    c5 = (12.0 * dp - 6.0 * (v1 + v0) * h - (a0 - a1) * h**2) / (2.0 * h**5)
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5], axis=-1)


def spline(t, q, dq=None, ddq=None) -> tuple[np.ndarray, np.ndarray]:
    """(knots (segments,), coefficients (joints, segments, 6)) of the C2 interpolant of
    the samples (see the module docstring); segment k holds from knot k on."""
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    h = np.diff(t)[:, None]
    # each coefficient computed samples x joints and written joints first: no transposed
    # copy of the whole (a large table's coefficients are hundreds of MB)
    if dq is None:
        s = _not_a_knot_slopes(t, q)
        m = np.diff(q, axis=0) / h
        coeff = np.zeros((q.shape[1], t.size - 1, 6))
        coeff[..., 0] = q[:-1].T
        coeff[..., 1] = s[:-1].T
        coeff[..., 2] = ((3.0 * m - 2.0 * s[:-1] - s[1:]) / h).T
        coeff[..., 3] = ((s[:-1] + s[1:] - 2.0 * m) / h**2).T
        return t[:-1].copy(), coeff
    dq = np.asarray(dq, float)
    ddq = _not_a_knot_slopes(t, dq) if ddq is None else np.asarray(ddq, float)
    coeff = _quintic(h.T, q[:-1].T, dq[:-1].T, ddq[:-1].T, q[1:].T, dq[1:].T, ddq[1:].T)
    return t[:-1].copy(), coeff


def min_jerk(times, points) -> tuple[np.ndarray, np.ndarray]:
    """(knots, coefficients (joints, segments, 6)) of rest-to-rest minimum-jerk segments
    through ``points`` (via points x joints) reached at ``times``, then a constant segment
    holding the last point."""
    times = np.asarray(times, float)
    p = np.asarray(points, float)
    h = np.diff(times)[:, None]
    zero = np.zeros_like(p[1:])
    moves = _quintic(h, p[:-1], zero, zero, p[1:], zero, zero)
    hold = np.zeros((1, p.shape[1], 6))
    hold[..., 0] = p[-1]
    coeff = np.concatenate([moves, hold])
    return times.copy(), np.ascontiguousarray(coeff.transpose(1, 0, 2))


def evaluate(knots, coeff, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Value, first and second derivative (joints,) at time t (numpy, for checks)."""
    k = max(int(np.searchsorted(knots, t, side="right")) - 1, 0)
    x = t - knots[k]
    c = coeff[:, k]
    powers = x ** np.arange(6)
    value = c @ powers
    d1 = c[:, 1:] @ (np.arange(1, 6) * powers[:5])
    d2 = c[:, 2:] @ (np.arange(2, 6) * np.arange(1, 5) * powers[:4])
    return value, d1, d2


# ---------------------------------------------------------------------- files
def read(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t (N,), samples (N, k)) of a table file, the samples laid out as a CSV's columns
    after t: q, then q' and q'' when present. Raises TableError."""
    if path.suffix.lower() == ".npz":
        return _read_npz(path)
    data = _read_csv(path)
    if data.shape[1] < 2:
        raise TableError("has only a t column (expected t, q_1..q_c, optionally "
                         "q'_1..q'_c and q''_1..q''_c)")
    return data[:, 0], data[:, 1:]


def _read_npz(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {key: np.asarray(archive[key], float) for key in archive.files}
    except (OSError, ValueError) as err:
        raise TableError(f"not a readable npz archive ({err})") from None
    if set(arrays) == {"t", "samples"}:              # as Samples.save writes them
        samples = arrays["samples"]
        if arrays["t"].ndim != 1 or samples.ndim != 2:
            raise TableError(f"t must be (N,) and samples (N, columns) (got t "
                             f"{arrays['t'].shape}, samples {samples.shape})")
        return arrays["t"], samples
    for key in arrays:
        if key not in ("t", "q", "dq", "ddq"):
            raise TableError(f"unknown array '{key}' (expected t, q and optionally dq, ddq; "
                             "or t and samples)")
    for key in ("t", "q"):
        if key not in arrays:
            raise TableError(f"needs an array '{key}' (t, q and optionally dq, ddq)")
    if "ddq" in arrays and "dq" not in arrays:
        raise TableError("gives ddq without dq (q'' needs q')")
    blocks = [arrays[key] for key in ("q", "dq", "ddq") if key in arrays]
    blocks = [b[:, None] if b.ndim == 1 else b for b in blocks]         # one joint
    t = arrays["t"]
    if t.ndim != 1 or any(b.ndim != 2 or b.shape != blocks[0].shape for b in blocks):
        raise TableError(f"t must be (N,) and q, dq, ddq (N, joints) alike (got t "
                         f"{t.shape}, " + ", ".join(str(b.shape) for b in blocks) + ")")
    return t, np.hstack(blocks)


def _number(cell: str) -> bool:
    try:
        float(cell)
        return True
    except ValueError:
        return False


def _read_csv(path: Path) -> np.ndarray:
    try:
        with path.open(encoding="utf-8-sig") as f:    # a spreadsheet's BOM is no header
            header, names = _header_line(f)
        # numpy's parser reads the file in chunks (rounding as float() does)
        data = np.loadtxt(path, delimiter=",", comments="#", skiprows=header, ndmin=2,
                          dtype=np.float64, encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise TableError(f"cannot be read ({getattr(err, 'strerror', None) or err})") from None
    except ValueError:
        data = None
    if data is None or not data.size or (names and data.shape[1] != names):
        return _parse_rows(path.read_text(encoding="utf-8-sig"), header)  # names the line
    return data


def _header_line(lines) -> tuple[int, int]:
    """(lines to skip before the samples, columns the header names): through the header
    when the first line that is not blank or a comment is one (every cell a name, none a
    number), else (0, 0)."""
    for number, line in enumerate(lines, 1):
        line = line.split("#", 1)[0].strip()
        if line:
            cells = line.split(",")
            return (number, len(cells)) if not any(_number(c) for c in cells) else (0, 0)
    return 0, 0


def _parse_rows(text: str, header: int) -> np.ndarray:
    """The samples parsed line by line: a cell that is not a number, or a row whose
    column count differs from the first row's (or the header's), one TableError naming the
    line."""
    rows: list[list[float]] = []
    names = None
    for number, line in enumerate(StringIO(text, newline=None), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        cells = line.split(",")
        if number == header:
            names = len(cells)
            continue
        try:
            values = [float(c) for c in cells]
        except ValueError:
            bad = next(c.strip() for c in cells if not _number(c))
            raise TableError(f"line {number}: {bad!r} is not a number (in {line!r})") from None
        if rows and len(values) != len(rows[0]):
            raise TableError(f"line {number}: {len(values)} columns, the first row has "
                             f"{len(rows[0])}")
        if names is not None and len(values) != names:
            raise TableError(f"line {number}: {len(values)} columns, the header (line "
                             f"{header}) names {names}")
        rows.append(values)
    if not rows:
        raise TableError("holds no samples")
    return np.array(rows)
