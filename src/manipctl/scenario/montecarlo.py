"""The ``[montecarlo]`` section of a scenario: distributions of scenario keys.

    [montecarlo.vary]
    "plant.actual.m2" = { dist = "scale", low = 0.8, high = 1.2 }
    "faults.additive.0.start" = { dist = "uniform", low = 0.8, high = 1.2 }
    "initial.q" = { dist = "normal", mean = [1.0, 0.5], std = 0.05 }

Keys are scenario key paths (as for ``--set``; list items by index). Distributions:
``uniform`` (low < high), ``normal`` (mean, std > 0), ``scale`` (the base value times a
uniform factor in [low, high], 0 <= low < high). A key whose base value is a list draws
one value per entry; parameters may be one number or one per entry.

Layer: ``manipctl.scenario``; imports ``scenario.keypath`` and ``errors``. Used by
``scenario.scenario`` and ``studies.spec``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from . import keypath

PARAMS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "scale": ("low", "high")}


@dataclass(frozen=True)
class Distribution:
    key: str
    dist: str
    a: tuple[float, ...]          # low | mean
    b: tuple[float, ...]          # high | std

    def to_table(self) -> dict:
        first, second = PARAMS[self.dist]
        return {"dist": self.dist, first: _unwrap(self.a), second: _unwrap(self.b)}

    def draw(self, rng: np.random.Generator, base: Any) -> Any:
        """One draw, shaped like ``base`` (a number or a list)."""
        size = len(base) if isinstance(base, list | tuple) else None
        count = size or 1
        a, b = _broadcast(self.a, count, self.key), _broadcast(self.b, count, self.key)
        if self.dist == "uniform":
            x = rng.uniform(a, b)
        elif self.dist == "normal":
            x = rng.normal(a, b)
        else:
            if base is None:
                raise ConfigError(f"montecarlo.vary.{self.key}: 'scale' needs a value in the "
                                  f"scenario to scale")
            ref = np.asarray(base if size else [base], dtype=float)
            x = ref * rng.uniform(a, b)
        values = [float(v) for v in x]
        return values if size else values[0]

    def typical(self, base: Any) -> Any:
        """The centre of the distribution (the mean), shaped like ``base``: the draw that
        validation tries."""
        size = len(base) if isinstance(base, list | tuple) else None
        count = size or 1
        a, b = _broadcast(self.a, count, self.key), _broadcast(self.b, count, self.key)
        if self.dist == "normal":
            x = a
        elif self.dist == "uniform":
            x = (a + b) / 2
        else:
            if base is None:
                raise ConfigError(f"montecarlo.vary.{self.key}: 'scale' needs a value in the "
                                  f"scenario to scale")
            x = np.asarray(base if size else [base], dtype=float) * (a + b) / 2
        values = [float(v) for v in x]
        return values if size else values[0]


def _is_number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float)


def check(distributions, table: dict) -> None:
    """Every key of ``distributions`` addresses, in the resolved scenario table ``table``,
    a number, a list of numbers, or nothing yet (``uniform`` and ``normal`` then set it),
    with parameters of its length: else one ConfigError naming the key. (Whether the
    scenario accepts the values drawn is for ``from_table`` to say.)"""
    for d in distributions:
        where = f"montecarlo.vary.{d.key}"
        try:
            base = keypath.get(table, d.key)
        except ConfigError as err:
            raise ConfigError(f"{where}: {err}") from None
        if base is not None and not _is_number(base) and not (
                isinstance(base, list) and base and all(_is_number(v) for v in base)):
            raise ConfigError(f"{where}: the key holds {_kind(base)}, not a number or a list "
                              "of numbers")
        d.typical(base)


def _kind(value) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an empty list" if not value else "a list, not of numbers only"
    if isinstance(value, str):
        return f"the string {value!r}"
    return f"{value!r}"


def _unwrap(values: tuple[float, ...]):
    return values[0] if len(values) == 1 else list(values)


def _broadcast(values: tuple[float, ...], count: int, key: str) -> np.ndarray:
    if len(values) == 1:
        return np.full(count, values[0])
    if len(values) != count:
        raise ConfigError(f"montecarlo.vary.{key}: expected 1 or {count} parameter values "
                          f"(got {len(values)})")
    return np.asarray(values, dtype=float)


def _numbers(value, where: str) -> tuple[float, ...]:
    items = value if isinstance(value, list | tuple) else [value]
    if not items:
        raise ConfigError(f"{where}: expected a number or a list of numbers")
    out = []
    for v in items:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(f"{where}: expected a finite number (got {v!r})")
        out.append(float(v))
    return tuple(out)


def parse_one(key: str, table: Any) -> Distribution:
    where = f"montecarlo.vary.{key}"
    if not isinstance(table, dict) or "dist" not in table:
        raise ConfigError(f"{where}: expected a table with 'dist' ({', '.join(PARAMS)})")
    dist = table["dist"]
    if not isinstance(dist, str) or dist not in PARAMS:
        raise ConfigError(f"{where}.dist: unknown distribution {dist!r} "
                          f"(expected one of: {', '.join(PARAMS)})")
    names = PARAMS[dist]
    for k in table:
        if k != "dist" and k not in names:
            raise ConfigError(f"{where}.{k}: unknown parameter of '{dist}' "
                              f"(expected: {', '.join(names)})")
    for k in names:
        if k not in table:
            raise ConfigError(f"{where}: '{dist}' needs '{k}'")
    a = _numbers(table[names[0]], f"{where}.{names[0]}")
    b = _numbers(table[names[1]], f"{where}.{names[1]}")
    if len(a) != len(b) and 1 not in (len(a), len(b)):
        raise ConfigError(f"{where}: {names[0]} and {names[1]} have different lengths")
    if dist in ("uniform", "scale"):
        aa, bb = np.broadcast_arrays(np.array(a), np.array(b))
        if not np.all(aa < bb):
            raise ConfigError(f"{where}: needs low < high (got low={table['low']!r}, "
                              f"high={table['high']!r})")
        if dist == "scale" and not np.all(aa >= 0):
            raise ConfigError(f"{where}.low: a scale factor must be >= 0 "
                              f"(got {table['low']!r})")
    elif not all(s > 0 for s in b):
        raise ConfigError(f"{where}.std: must be > 0 (got {table['std']!r})")
    return Distribution(key=key, dist=dist, a=a, b=b)


def parse(section: Any) -> tuple[Distribution, ...]:
    """Validate a ``[montecarlo]`` table into distributions (in declaration order)."""
    if not isinstance(section, dict):
        raise ConfigError("montecarlo: expected a table")
    for k in section:
        if k != "vary":
            raise ConfigError(f"montecarlo.{k}: unknown key; expected: vary")
    vary = section.get("vary", {})
    if isinstance(vary, tuple) and all(isinstance(d, Distribution) for d in vary):
        return vary
    if not isinstance(vary, dict):
        raise ConfigError("montecarlo.vary: expected a table of key = {dist = ...}")
    return tuple(parse_one(key, table) for key, table in vary.items())
