"""Small named signal components: a signal is the sum of its components.

Each component is a frozen dataclass with the common fields
    joints  1-based joints it acts on (all joints when omitted)
    start   time it switches on (s), default 0
    stop    time it switches off (s), default never
and a few of its own. Per-joint values may be one number (the same on every joint it acts
on) or a list with one entry per joint it acts on. ``rows(n)`` turns a component into rows
of the kernels' signal table (``manipctl.kernels.signals``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..config import as_table, parse, require
from ..errors import ConfigError
from ..kernels import signals as k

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


TYPES: dict[str, type[Component]] = {
    cls.type_name: cls for cls in (Constant, Step, Sine, Cosine, Ramp, SmoothStep)
}


def parse_components(value, where: str) -> tuple[Component, ...]:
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
        if kind not in TYPES:
            raise ConfigError(f"{here}.type: unknown component '{kind}' ({', '.join(TYPES)})")
        rest = {key: val for key, val in table.items() if key != "type"}
        if rest.get("stop") == math.inf:          # stop = inf: never, as when omitted
            del rest["stop"]
        out.append(parse(TYPES[kind], rest, here))
    return tuple(out)


def table(components: tuple[Component, ...], n: int, where: str) -> np.ndarray:
    """The kernel signal table of a sum of components."""
    parts = [c.rows(n, f"{where}.{i}") for i, c in enumerate(components)]
    return np.ascontiguousarray(np.vstack(parts) if parts else k.EMPTY.copy())


def evaluate(components: tuple[Component, ...], n: int, t: float) -> np.ndarray:
    """The value of a sum of components at time t (for validation and tests)."""
    out = np.zeros(n)
    k.value(table(components, n, "signal"), float(t), float(t), out)
    return out


__all__ = ["Component", "TYPES", "parse_components", "table", "evaluate", "per_joint"]
