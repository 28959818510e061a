"""A scenario: everything that defines one closed-loop experiment, validated on load.

Scenario files are TOML (see ``manipctl/scenarios/paper.toml``). ``load(name_or_path,
overrides)`` reads one, applies ``section.key=value`` overrides, and validates every key,
type and rule, including the cross-section ones (dimensions, the funnel containing the
initial error). ``Scenario.to_table()`` is the fully resolved form written with each run so
that it can be replayed exactly.
"""

from __future__ import annotations

import os
import threading
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .. import controllers, plants
from ..config import as_table, parse, unknown_key
from ..errors import ConfigError
from . import components as comp
from . import montecarlo
from .budget import check_budget
from .keypath import apply as apply_overrides
from .sections import (
    ControlConfig,
    FaultsConfig,
    InitialState,
    MetricsConfig,
    PlantConfig,
    PPFConfig,
    SimConfig,
)

SECTIONS = {
    "plant": PlantConfig,
    "initial": InitialState,
    "ppf": PPFConfig,
    "control": ControlConfig,
    "sim": SimConfig,
    "metrics": MetricsConfig,
}
SIGNALS = ("reference", "disturbance")
#: one derivation at a time (re-entrant: resolving a law may build the plant models)
_DERIVING = threading.RLock()
TOP_LEVEL = ("name", "description", *SECTIONS, *SIGNALS, "faults", "controllers", "montecarlo")


@dataclass(frozen=True)
class Scenario:
    name: str = "scenario"
    description: str = ""
    plant: PlantConfig = field(default_factory=PlantConfig)
    initial: InitialState = field(default_factory=InitialState)
    reference: tuple[comp.Component, ...] = ()
    disturbance: tuple[comp.Component, ...] = ()
    faults: FaultsConfig = field(default_factory=FaultsConfig)
    ppf: PPFConfig = field(default_factory=PPFConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    controllers: dict[str, Any] = field(default_factory=dict)
    sim: SimConfig = field(default_factory=SimConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    montecarlo: tuple = ()           # montecarlo.Distribution, in declared order
    #: what is derived from the (immutable) scenario, made once: its plant models and
    #: kernel tables (``models``, ``signal_tables``, ``funnel_table``); shared by every
    #: caller, read-only by contract (``signal_tables``)
    _derived: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __getstate__(self):
        """Pickled without what was derived (a worker derives its own)."""
        return {**self.__dict__, "_derived": {}}

    # ------------------------------------------------------------------ derived data
    def _once(self, key, make):
        with _DERIVING:                  # the comparison's threads share a scenario
            if key not in self._derived:
                self._derived[key] = make()
            return self._derived[key]

    def models(self):
        """(actual, nominal) ``PlantModel``s of the scenario's plant, built once."""
        return self._once("models", lambda: plants.build(self.plant))

    @property
    def dof(self) -> int:
        return self.models()[0].dof

    def configured(self, name: str):
        """Controller ``name`` with its validated gains (the scenario's
        ``[controllers.NAME]`` table, else its defaults), resolved once."""
        return self._once(("configured", name), lambda: controllers.resolve(name, self))

    def gains(self, name: str):
        """The validated gains of controller ``name`` (``configured``)."""
        return self.configured(name).gains

    def funnel_table(self, n: int) -> np.ndarray:
        """The kernel table of the funnel, n joints: made once, each caller given its own
        copy (a table is a few rows: a caller that writes into it changes nothing else)."""
        return self._once(("funnel", n), lambda: self._funnel_table(n)).copy()

    def _funnel_table(self, n: int) -> np.ndarray:
        from ..kernels import funnel as kf

        out = np.zeros((n, 5))
        out[:, kf.KIND] = kf.FINITE_TIME if self.ppf.kind == "finite_time" else kf.EXPONENTIAL
        for col, name in ((kf.RHO0, "rho0"), (kf.RHO_T, "rho_T"), (kf.KAPPA, "kappa"),
                          (kf.T_S, "T_s")):
            out[:, col] = comp.per_joint(getattr(self.ppf, name), n, f"ppf.{name}")
        return out

    def rho(self, t: float) -> np.ndarray:
        from ..kernels import funnel as kf

        table = self.funnel_table(len(self.initial.q))
        out = np.zeros(table.shape[0])
        kf.rho_and_rate(table, float(t), out, np.zeros_like(out))
        return out

    def settle_time(self) -> float:
        """T_s: the time after which the funnel is at its final width (max over joints)."""
        return float(np.max(comp.per_joint(self.ppf.T_s, len(self.initial.q), "ppf.T_s")))

    def signal_tables(self, n: int) -> dict[str, np.ndarray]:
        """Kernel tables of the reference, disturbance, L(t) and tau_bar(t), made once and
        not copied: every caller (every run, the kernels) reads the same arrays, and a
        trajectory table's is shared by every scenario of the process that has it
        (``components.table``). Read them, never write them: they are not flagged
        read-only because numba types a read-only array apart (a second compilation of
        the loop); the loop, the batch engine and the policy are tested not to write them
        (tests/test_table_sharing.py). ``signal_table`` gives one read-only."""
        return dict(self._tables(n))

    def signal_table(self, key: str, n: int) -> np.ndarray:
        """One of ``signal_tables``, as a read-only view (for Python that only reads it: a
        trajectory table's may hold millions of rows)."""
        view = self._tables(n)[key].view()
        view.flags.writeable = False
        return view

    def with_controllers(self, tables: dict) -> Scenario:
        """This scenario with other ``[controllers]`` tables (validated gains by name): the
        plant and the signals are the same, so what was derived from them (the plant models,
        the kernel tables) is shared, not made again."""
        other = replace(self, controllers=tables)
        other._derived.update({k: v for k, v in self._derived.items()
                               if not (isinstance(k, tuple) and k[0] == "configured")})
        return other

    def _tables(self, n: int) -> dict[str, np.ndarray]:
        return self._once(("signals", n), lambda: self._signal_tables(n))

    def _signal_tables(self, n: int) -> dict[str, np.ndarray]:
        one = comp.Constant(value=1.0).rows(n, "faults.effectiveness")     # L = 1 + ...
        faults = comp.table(self.faults.effectiveness, n, "faults.effectiveness")
        return {
            "reference": comp.table(self.reference, n, "reference"),
            "disturbance": comp.table(self.disturbance, n, "disturbance"),
            "effectiveness": np.ascontiguousarray(np.vstack([one, faults])),
            "additive": comp.table(self.faults.additive, n, "faults.additive"),
        }

    def breakpoints(self) -> list[float]:
        """Times where a signal switches or a finite-time funnel reaches rho_T (every
        joint's own T_s): the step grid is aligned to them (found once: the budget check
        and the grid both ask)."""
        return list(self._once("breakpoints", self._breakpoints))

    def _breakpoints(self) -> tuple[float, ...]:
        times: set[float] = set()
        if self.ppf.kind == "finite_time":
            times.update(comp.per_joint(self.ppf.T_s, len(self.initial.q), "ppf.T_s").tolist())
        for group in (self.reference, self.disturbance, self.faults.effectiveness,
                      self.faults.additive):
            for c in group:
                times.update(c.breakpoints())
        return tuple(sorted(t for t in times if 0.0 < t < self.sim.horizon))

    def with_overrides(self, overrides) -> Scenario:
        table = self.to_table()
        apply_overrides(table, override_list(overrides, "Scenario.with_overrides"))
        return from_table(table)

    # ------------------------------------------------------------------ serialisation
    def to_table(self) -> dict:
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for key in SECTIONS:
            out[key] = (self.plant.to_table() if key == "plant"
                        else as_table(getattr(self, key)))
        out["reference"] = [c.to_table() for c in self.reference]
        out["disturbance"] = [c.to_table() for c in self.disturbance]
        out["faults"] = {
            "effectiveness": [c.to_table() for c in self.faults.effectiveness],
            "additive": [c.to_table() for c in self.faults.additive],
        }
        out["controllers"] = {name: as_table(self.gains(name)) for name in controllers.names()}
        if self.montecarlo:
            out["montecarlo"] = {"vary": {d.key: d.to_table() for d in self.montecarlo}}
        return out

    def to_toml(self, table_file=None) -> str:
        """The resolved scenario as TOML: each trajectory table written by
        ``table_file(samples)`` (e.g. ``samples.save(folder)``) and named by that file and its
        digest, or inline without it (``components.textual``)."""
        import tomli_w

        return tomli_w.dumps(as_table(comp.textual(self.to_table(), table_file)))




# ---------------------------------------------------------------------- building
def from_table(table: dict, base: Path | None = None) -> Scenario:
    """Validate a scenario table (as read from TOML) into a ``Scenario``; relative files
    (a table component's ``file``) are looked for in ``base`` (default: the working
    folder)."""
    scenario = sections_of(table, base)
    validate(scenario)
    return scenario


def sections_of(table: dict, base: Path | None = None) -> Scenario:
    """The scenario of ``table`` with each section parsed and validated on its own, the
    rules that span sections not checked (``from_table`` checks them)."""
    if not isinstance(table, dict):
        raise ConfigError("scenario: expected a table")
    for key in table:
        if key not in TOP_LEVEL:
            raise unknown_key(key, TOP_LEVEL, "")
    return Scenario(**{key: _section(key, table[key], base) for key in TOP_LEVEL
                       if key in table})


def redrawn(scenario: Scenario, table: dict, keys, base: Path | None = None) -> Scenario:
    """``from_table(table)`` where ``table`` differs from the table of ``scenario`` (made by
    ``sections_of``) only in its top-level sections ``keys`` (a Monte Carlo draw's): those
    parsed, every other one kept from ``scenario`` as it is (parsed once for all the
    draws), and the whole validated. The same scenario as ``from_table`` gives, at a
    fraction of its cost."""
    keys = set(keys)
    for key in keys:
        if key not in TOP_LEVEL:
            raise unknown_key(key, TOP_LEVEL, "")
    fresh = {key: _section(key, table[key], base) for key in TOP_LEVEL
             if key in keys and key in table}
    out = replace(scenario, **fresh)
    validate(out)
    return out


def _section(key: str, value, base: Path | None):
    """The parsed top-level section ``key`` of a scenario table (``Scenario``'s field)."""
    if key in ("name", "description"):
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string (got {value!r})")
        return value
    if key in SECTIONS:
        cls = SECTIONS[key]
        return cls.from_table(value, key) if cls is PlantConfig else parse(cls, value, key)
    if key in SIGNALS:
        return comp.parse_components(value, key, base)
    if key == "faults":
        if not isinstance(value, dict):
            raise ConfigError("faults: expected a table")
        for k in value:
            if k not in ("effectiveness", "additive"):
                raise unknown_key(k, ("effectiveness", "additive"), "faults")
        return FaultsConfig(**{k: comp.parse_components(v, f"faults.{k}", base)
                               for k, v in value.items()})
    if key == "controllers":
        if not isinstance(value, dict):
            raise ConfigError("controllers: expected a table of controller sections")
        gains = {}
        for name, values in value.items():
            known = controllers.registry()
            if name not in known:
                raise unknown_key(name, known, "controllers")
            if not isinstance(values, dict):
                raise ConfigError(f"controllers.{name}: expected a table of gains (got "
                                  f"{values!r})")
            gains[name] = known[name].make_gains(values, f"controllers.{name}")
        return gains
    return montecarlo.parse(value)


def validate(s: Scenario) -> None:
    """The rules that span sections."""
    controllers.get(s.control.controller, "control.controller")
    actual = s.models()[0]
    n = actual.dof
    for key in ("q", "dq"):
        value = getattr(s.initial, key)
        if len(value) != n:
            raise ConfigError(f"initial.{key}: expected {n} values, one per joint "
                              f"(got {len(value)})")
    if not s.reference:
        raise ConfigError("reference: a scenario needs a reference trajectory")
    reference = s.signal_table("reference", n)      # checks joints and per-joint lengths
    for key, group in (("reference", s.reference), ("disturbance", s.disturbance),
                       ("faults.effectiveness", s.faults.effectiveness),
                       ("faults.additive", s.faults.additive)):
        comp.horizon_errors(group, s.sim.horizon, key)
    funnel = s.funnel_table(n)
    from ..kernels import funnel as kf

    bad = np.nonzero(funnel[:, kf.RHO_T] >= funnel[:, kf.RHO0])[0]
    if bad.size:
        raise ConfigError(f"ppf.rho_T: must be smaller than ppf.rho0 on every joint "
                          f"(joint {bad[0] + 1})")
    if s.control.torque_limit is not None:
        comp.per_joint(s.control.torque_limit, n, "control.torque_limit")
    elif s.control.saturate and actual.effort_limits is None:
        raise ConfigError("control.saturate: this plant has no effort limits; "
                          "set control.torque_limit")
    from ..kernels import signals as ks

    qd0 = np.zeros(n)
    ks.value(reference, 0.0, 0.0, qd0)
    err = np.abs(np.asarray(s.initial.q) - qd0)
    rho0 = funnel[:, kf.RHO0]
    for i in range(n):
        if not err[i] < rho0[i]:
            raise ConfigError(
                f"ppf.rho0: the funnel must contain the initial error on every joint: "
                f"|x1_{i + 1}(0)| = {err[i]:.6g} >= rho_{i + 1}(0) = {rho0[i]:.6g}")
    rate = s.control.rate_hz
    if s.plant.engine == "mujoco" and rate is None:
        raise ConfigError("control.rate_hz: plant.engine = 'mujoco' runs the controller "
                          "sampled between MuJoCo's steps: set control.rate_hz")
    if rate is not None and 1.0 / rate > s.sim.horizon:
        raise ConfigError("control.rate_hz: the sample period exceeds the horizon")
    if rate is not None and rate * s.sim.dt > 1 + 1e-9:
        # the loop samples at step boundaries: a faster rate would only add steps
        raise ConfigError(f"control.rate_hz: {rate:g} Hz samples faster than the step "
                          f"sim.dt = {s.sim.dt:g} s can follow (at most {1 / s.sim.dt:g} Hz); "
                          "lower the rate or shorten sim.dt")
    check_budget(s, record=False, memory=False)         # the steps, on any machine


# ---------------------------------------------------------------------- loading
def shipped() -> list[str]:
    """Names of the scenarios shipped inside the package."""
    root = resources.files("manipctl") / "scenarios"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _exists(path: Path) -> bool:
    """Whether ``path`` names something, False too where it cannot even be looked up (a
    name too long, a NUL character): read_table then says why."""
    try:
        return path.exists()
    except (OSError, ValueError):
        return False


def _read(path: Path) -> bytes:
    """The bytes of the scenario file ``path``, or a one-line ConfigError naming it."""
    from ..io import read_input

    return read_input(path, f"scenario file '{path}'", "a TOML file", ConfigError)


def read_table(name_or_path: str | Path) -> tuple[dict, str]:
    """The raw TOML table of a shipped scenario name or a file path, and its label."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or _exists(path):
        label, where = str(path), f"scenario file '{path}'"
        data = _read(path)
    else:
        label, where = str(name_or_path), f"scenario '{name_or_path}'"
        if label not in shipped():
            raise ConfigError(f"{where}: no such file or shipped scenario "
                              f"(shipped: {', '.join(shipped())})")
        data = (resources.files("manipctl") / "scenarios" / f"{label}.toml").read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{where}: not UTF-8 text (byte 0x{data[err.start]:02x} at offset "
                          f"{err.start}); TOML files are UTF-8") from None
    try:
        return tomllib.loads(text), label
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"scenario '{label}': invalid TOML: {err}") from None


def override_list(overrides, function: str = "load_scenario") -> list[str]:
    """``overrides`` as a list of strings: a TypeError naming ``function`` for anything
    else (one string, a number), since that is a mistake in the calling code."""
    if overrides is None:
        return []
    if isinstance(overrides, str | bytes) or not isinstance(overrides, Iterable):
        raise TypeError(f"{function}: overrides must be a list of 'key=value' strings, not "
                        f"{type(overrides).__name__}")
    items = list(overrides)
    for item in items:
        if not isinstance(item, str):
            raise TypeError(f"{function}: overrides must be 'key=value' strings (got "
                            f"{item!r})")
    return items


def load(name_or_path: str | Path = "paper", overrides=()) -> Scenario:
    """Load, override and validate a scenario (a shipped name or a TOML path)."""
    if not isinstance(name_or_path, str | os.PathLike):
        raise TypeError("load_scenario: name_or_path must be a shipped scenario's name or a "
                        f"path, not {type(name_or_path).__name__}")
    overrides = override_list(overrides)
    table, label = read_table(name_or_path)
    table.setdefault("name", Path(label).stem)
    apply_overrides(table, overrides)
    path = Path(label)
    base = path.parent if path.is_file() else Path(str(resources.files("manipctl")
                                                       / "scenarios"))
    return from_table(table, base)
