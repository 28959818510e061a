"""A law's search space: the range of every gain its theory leaves free, declared in the
law's own module and searched by ``manipctl tune`` (``manipctl.paper.tuning``).

    SPACE = Space(
        ranges={"q": Range(3, 15, integer=True, odd=True),
                "p": Range(5, 29, integer=True, odd=True),
                "b": Range(0.5, 50.0, log=True)},
        ratios=(Ratio("p", "q", 1.0, 2.0),),          # 1 < p/q < 2
        fixed={"b0": "the uncertainty bound: set by the scenario, not searched"})

Every field of the gains dataclass is either searched (``ranges``) or ``fixed`` with the
reason (a fixed field keeps the design rule's value, else the scenario's). A ``Ratio`` ties
a numerator to a denominator, low < num/den < high (strictly); the optimizer then searches
the ratio itself, so a sampled pair always meets it (an integer numerator that has no value
inside both its range and the ratio's bounds makes that trial infeasible, never a wrong run).

``check(name, gains)`` (run when the ``Controller`` is built) refuses, in one line naming the
law and the field: a key that is not a gain, a field neither searched nor fixed, a range that
is empty or inverted, a log range that reaches 0, and a range whose end the gains dataclass
itself refuses (each end is tried with the other fields at their defaults, a ratio's partner
moved to meet the ratio).

Layer: ``manipctl.controllers``; imports ``config`` (to build the gains at a range's ends)
and ``errors`` only. Used by ``controllers.base`` and the tuning.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Literal, get_origin

from ..config import parse
from ..errors import ConfigError


@dataclass(frozen=True)
class Range:
    """low <= value <= high; ``log``: searched on a log scale; ``integer`` (and ``odd``)."""

    low: float
    high: float
    log: bool = False
    integer: bool = False
    odd: bool = False

    def values_between(self, low: float, high: float) -> list[int]:
        """The integers (odd if ``odd``) of this range strictly inside (low, high)."""
        first = max(math.ceil(self.low), math.floor(low) + 1)
        last = min(math.floor(self.high), math.ceil(high) - 1)
        return [v for v in range(first, last + 1) if not self.odd or v % 2 == 1]

    def clip(self, value: float) -> float:
        return min(max(value, self.low), self.high)


@dataclass(frozen=True)
class Ratio:
    """low < num / den < high (high None: no upper bound)."""

    num: str
    den: str
    low: float
    high: float | None = None

    def holds(self, num: float, den: float) -> bool:
        r = num / den
        return r > self.low and (self.high is None or r < self.high)

    def text(self) -> str:
        hi = f" < {self.high:g}" if self.high is not None else ""
        return f"{self.low:g} < {self.num}/{self.den}{hi}"


@dataclass(frozen=True)
class Space:
    """The search space of a law (module docstring)."""

    ranges: dict = field(default_factory=dict)
    fixed: dict = field(default_factory=dict)
    ratios: tuple = ()

    def ratio_of(self, name: str) -> Ratio | None:
        """The ratio whose numerator is ``name`` (searched through the ratio)."""
        return next((r for r in self.ratios if r.num == name), None)

    def check(self, law: str, gains: type) -> None:
        """Refuse a malformed space in one line naming ``law`` and the field (docstring)."""
        hints = typing.get_type_hints(gains)
        fields = [f.name for f in dataclasses.fields(gains)]
        where = f"controller '{law}': search space"
        for key in (*self.ranges, *self.fixed):
            if key not in fields:
                raise ConfigError(f"{where}: {key!r} is not a gain (gains: {', '.join(fields)})")
        for key in self.ranges:
            if key in self.fixed:
                raise ConfigError(f"{where}: {key!r} is both searched and fixed")
            if get_origin(hints[key]) is Literal or hints[key] is bool:
                raise ConfigError(f"{where}: {key!r} is a choice, not a number: list it in "
                                  "fixed")
        for key in fields:
            if key not in self.ranges and key not in self.fixed:
                raise ConfigError(f"{where}: gain {key!r} is neither searched (ranges) nor "
                                  "fixed (fixed={'" + key + "': 'why'})")
        for r in self.ratios:
            for key in (r.num, r.den):
                if key not in self.ranges:
                    raise ConfigError(f"{where}: ratio {r.text()}: {key!r} has no range")
            if self.ratio_of(r.den) is not None or sum(x.num == r.num for x in self.ratios) > 1:
                raise ConfigError(f"{where}: ratio {r.text()}: a numerator of one ratio only, "
                                  "and never a denominator")
            if r.high is not None and not r.low < r.high:
                raise ConfigError(f"{where}: ratio {r.text()} is empty")
        for key, rng in self.ranges.items():
            self._check_range(where, key, rng)
            for end in (rng.low, rng.high):
                self._check_end(where, law, gains, key, end)

    @staticmethod
    def _check_range(where: str, key: str, rng: Range) -> None:
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in (rng.low, rng.high)):
            raise ConfigError(f"{where}: {key}: the range's ends must be finite numbers "
                              f"(got {rng.low!r}, {rng.high!r})")
        if rng.low > rng.high:
            raise ConfigError(f"{where}: {key}: inverted range [{rng.low:g}, {rng.high:g}]")
        if rng.low == rng.high:
            raise ConfigError(f"{where}: {key}: empty range [{rng.low:g}, {rng.high:g}] (a "
                              "value that is not searched belongs in fixed)")
        if rng.log and rng.low <= 0:
            raise ConfigError(f"{where}: {key}: a log range must start above 0 (got "
                              f"{rng.low:g})")
        if rng.odd and not rng.integer:
            raise ConfigError(f"{where}: {key}: odd needs integer=True")
        if rng.integer and not rng.values_between(rng.low - 1, rng.high + 1):
            raise ConfigError(f"{where}: {key}: no {'odd ' if rng.odd else ''}integer in "
                              f"[{rng.low:g}, {rng.high:g}]")

    def _check_end(self, where, law, gains, key, end) -> None:
        values = {key: int(end) if self.ranges[key].integer else float(end)}
        ratio = self.ratio_of(key) or next((r for r in self.ratios if r.den == key), None)
        if ratio is not None:
            partner = self._partner(ratio, key, values[key])
            if partner is None:
                raise ConfigError(f"{where}: {key} = {end:g} (an end of its range): no value "
                                  f"of the range of {ratio.den if key == ratio.num else ratio.num}"
                                  f" meets {ratio.text()}")
            values.update(partner)
        try:
            parse(gains, {**_defaults(gains), **values}, f"controllers.{law}")
        except ConfigError as err:
            raise ConfigError(f"{where}: {key} = {end:g}, an end of its range, is refused by "
                              f"the law's gains: {err}") from None

    def _partner(self, ratio: Ratio, key: str, value: float) -> dict | None:
        """A value of the other field of ``ratio`` that meets it with ``key`` = value."""
        other = ratio.den if key == ratio.num else ratio.num
        rng = self.ranges[other]
        hi = ratio.high if ratio.high is not None else ratio.low * 4 + 4
        mid = 0.5 * (ratio.low + hi)
        if rng.integer:
            lo_b, hi_b = ((value / hi, value / ratio.low) if key == ratio.num
                          else (value * ratio.low, value * hi))
            found = rng.values_between(lo_b, hi_b)
            return {other: found[len(found) // 2]} if found else None
        guess = rng.clip(value / mid if key == ratio.num else value * mid)
        pair = (value, guess) if key == ratio.num else (guess, value)
        return {other: guess} if ratio.holds(*pair) else None


def _defaults(gains: type) -> dict:
    return {f.name: f.default for f in dataclasses.fields(gains)
            if f.default is not dataclasses.MISSING}
