"""Building study specs from command-line style inputs, with every check done up front.

Layer: ``manipctl.studies``, above ``spec``; imports ``scenario``, ``controllers`` and
``errors``. Used by the ``study`` commands and the paper (robustness, tuning).
"""

from __future__ import annotations

import itertools
import math

from .. import controllers as _controllers
from ..errors import ConfigError
from ..scenario import keypath, load
from .spec import StudySpec, check_size


def base_table(scenario: str, overrides=()) -> dict:
    """The resolved (validated) table of a scenario with its overrides."""
    return load(scenario, overrides).to_table()


def check_controllers(names, default) -> tuple[str, ...]:
    names = tuple(n.strip() for v in names for n in str(v).split(",")) or tuple(default)
    for name in names:
        _controllers.get(name, "--controller")
    if len(set(names)) != len(names):
        raise ConfigError("--controller: listed twice")
    return names


def law_sources(names) -> tuple[str, ...]:
    """The source of every law of ``names`` that a worker process must import: those loaded
    by --law (built-in and entry-point laws import by themselves). A law defined in a
    Python session has no file to ship, and is refused."""
    from ..controllers import plugins

    out = []
    for name in names:
        law = _controllers.get(name)
        if law in _controllers.BUILTIN or plugins.is_installed(law):
            continue
        text = plugins.source_of(law)
        if text is None:
            raise ConfigError(f"--controller {name}: a law defined in this Python session "
                              "cannot run in a study's worker processes; save it in a file "
                              "and load it with --law FILE")
        out.append(text.decode())
    return tuple(dict.fromkeys(out))


def split_values(text: str) -> list[str]:
    """'a,b,[1, 2]' -> ['a', 'b', '[1, 2]'] (commas inside brackets or quotes kept)."""
    out, depth, quote, cur = [], 0, None, ""
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return out


def parse_grid(items) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """--grid KEY=V1,V2,... (repeatable) -> ((key, (v1, v2, ...)), ...)."""
    if not items:
        raise ConfigError("--grid: a sweep needs at least one --grid KEY=V1,V2,...")
    grid = []
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--grid {item}: expected KEY=V1,V2,...")
        key, text = (s.strip() for s in item.split("=", 1))
        if not key:
            raise ConfigError(f"--grid {item}: empty key")
        values = split_values(text) if text.strip() else []
        if not values or any(not v for v in values):
            raise ConfigError(f"--grid {key}: empty grid (expected KEY=V1,V2,...)")
        if key in (k for k, _ in grid):
            raise ConfigError(f"--grid {key}: given twice")
        grid.append((key, tuple(values)))
    return tuple(grid)


def check_runs(runs: int | None) -> int:
    if runs is not None and runs < 1:
        raise ConfigError(f"--runs: must be >= 1 (got {runs})")
    return runs or 0


def montecarlo(scenario: str, overrides=(), *, runs: int, seed: int = 0, controllers=(),
               record_every: int = 20) -> StudySpec:
    draws = check_runs(runs)
    if draws < 1:
        raise ConfigError("--runs: a Monte Carlo study needs --runs N >= 1")
    table = base_table(scenario, overrides)
    names = check_controllers(controllers, [table["control"]["controller"]])
    spec = StudySpec(kind="montecarlo", scenario=table, controllers=names,
                     draws=draws, seed=_seed(seed), record_every=_every(record_every),
                     laws=law_sources(names))
    spec.validate()
    return spec


def sweep(scenario: str, overrides=(), *, grid_items, runs: int | None = None, seed: int = 0,
          controllers=(), record_every: int = 20) -> StudySpec:
    grid = parse_grid(grid_items)
    draws = check_runs(runs)
    _distinct(overrides, [(f"--grid {key}", key) for key, _ in grid])
    table = base_table(scenario, overrides)
    names = check_controllers(controllers, [table["control"]["controller"]])
    check_size(math.prod(len(values) for _, values in grid), draws, len(names))
    points = tuple(tuple(f"{k}={v}" for (k, _), v in zip(grid, combo, strict=True))
                   for combo in itertools.product(*(values for _, values in grid)))
    spec = StudySpec(kind="sweep", scenario=table, controllers=names,
                     points=points, grid=grid, draws=draws, seed=_seed(seed),
                     record_every=_every(record_every), laws=law_sources(names))
    spec.validate()
    return spec


def parse_rates(text: str) -> tuple[str, ...]:
    values = [v for v in split_values(text or "")]
    if not values or any(not v for v in values):
        raise ConfigError("--rates: expected a list such as 500,1000,2000 (Hz)")
    out = []
    for v in values:
        if v == "continuous":
            out.append(v)
            continue
        try:
            rate = float(v)
        except ValueError:
            raise ConfigError(f"--rates: {v!r} is not a rate in Hz (or 'continuous')") from None
        if not rate > 0 or rate == float("inf"):
            raise ConfigError(f"--rates: must be > 0 (got {v})")
        out.append(str(int(rate)) if rate.is_integer() else repr(rate))
    return tuple(out)


def sampling(scenario: str, overrides=(), *, rates: str, controllers=(), runs=None, seed=0,
             record_every: int = 20) -> StudySpec:
    values = parse_rates(rates)
    draws = check_runs(runs)
    _distinct(overrides, [("--rates", "control.rate_hz")])
    table = base_table(scenario, overrides)
    points = tuple(() if v == "continuous" else (f"control.rate_hz={v}",) for v in values)
    names = check_controllers(controllers, [c.name for c in _controllers.BUILTIN])
    spec = StudySpec(kind="sampling", scenario=table, controllers=names,
                     points=points, grid=(("control.rate_hz", values),), draws=draws,
                     seed=_seed(seed), record_every=_every(record_every),
                     laws=law_sources(names))
    spec.validate()
    return spec


def _distinct(overrides, keys) -> None:
    """The study's own keys (its grid, its rates) are not also given with --set."""
    keypath.distinct([(f"--set {o}", o.split("=", 1)[0]) for o in overrides or () if "=" in o]
                     + keys)


def _seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed: must be an integer >= 0 (got {seed!r})")
    return seed


def _every(n) -> int:
    if n < 1:
        raise ConfigError(f"--record-every: must be >= 1 (got {n})")
    return n
