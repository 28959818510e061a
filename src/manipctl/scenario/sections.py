"""The sections of a scenario file, as validated frozen dataclasses.

Layer: ``manipctl.scenario``; imports ``controllers`` (the law names), ``config``,
``errors``, the plants (the arms of ``plants.kinds.ARMS``: the model names and their tables;
the two-link arm's defaults) and ``scenario.components``. Used by ``scenario.scenario`` and
the paper's layer.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Literal

from .. import controllers
from ..config import as_table, parse, require, unknown_key
from ..errors import ConfigError
from ..plants.twolink import ACTUAL, NOMINAL, TwoLinkParameters
from .components import Component, PerJoint


def require_positive(value: PerJoint, name: str) -> None:
    """A per-joint value (a number or a list): every entry > 0."""
    values = value if isinstance(value, tuple) else (value,)
    require(all(v > 0 for v in values), name, "must be > 0", value)


@dataclass(frozen=True)
class PlantConfig:
    """[plant]: which arm: ``model`` names an arm of ``plants.kinds.ARMS``. "printed" and
    "lagrange" are the letter's two-link arm, its actual and nominal parameters in [plant]
    itself (Table I's when omitted); any other arm ("urdf", "planar", ...) is described by
    its own table [plant.<model>], held parsed in ``arm`` (``actual`` and ``nominal`` stay
    None).

    ``engine`` integrates the actual arm: "manipctl" (the compiled RK4 loop) or "mujoco"
    (``mujoco.mj_step`` on the URDF compiled by MuJoCo, with its own integrator, timestep,
    damping, armature and friction: ``manipctl.simulation.mujoco``; URDF arms only, and the
    controller sampled at control.rate_hz)."""

    model: str = "printed"
    gravity: float = 9.81
    actual: TwoLinkParameters | None = None
    nominal: TwoLinkParameters | None = None
    arm: Any = None
    engine: Literal["manipctl", "mujoco"] = "manipctl"

    def __post_init__(self):
        arms = _arms()
        require(self.model in arms, "model",
                f"must be one of {', '.join(repr(k) for k in arms)}", self.model)
        require(self.gravity >= 0, "gravity", "must be >= 0", self.gravity)
        arm = arms[self.model]
        require(self.engine != "mujoco" or arm.mujoco, "engine",
                f"MuJoCo loads URDF arms only (model = 'urdf'); the {self.model} arm has no "
                "MuJoCo model")
        if arm.table is not None:
            require(isinstance(self.arm, arm.table), self.model,
                    f"model = '{self.model}' needs a [plant.{self.model}] table")
            for name in ("actual", "nominal"):
                require(getattr(self, name) is None, name,
                        "two-link parameters are only for model = 'printed' or 'lagrange' "
                        f"(this arm's are in [plant.{self.model}])")
        else:
            require(self.arm is None, "arm", f"model = '{self.model}' has no arm table")
            if self.actual is None:
                object.__setattr__(self, "actual", ACTUAL)
            if self.nominal is None:
                object.__setattr__(self, "nominal", NOMINAL)

    @classmethod
    def from_table(cls, table: Any, where: str = "plant") -> PlantConfig:
        """Parse [plant]: its own keys, and the table [plant.<name>] of an arm in
        ``plants.kinds.ARMS`` (only the one its ``model`` names)."""
        if not isinstance(table, Mapping):
            raise ConfigError(f"{where}: expected a table (got {table!r})")
        arms = {name: arm for name, arm in _arms().items() if arm.table is not None}
        own = [f.name for f in fields(cls) if f.name != "arm"]
        for key in table:
            if key not in own and key not in arms:
                raise unknown_key(key, [*own, *arms], where)
        model = table.get("model", "printed")
        parsed = None
        for name, arm in arms.items():
            if name in table:
                if model != name:
                    raise ConfigError(f"{where}.{name}: only for model = '{name}'")
                parsed = parse(arm.table, table[name], f"{where}.{name}")
        rest = {k: v for k, v in table.items() if k in own}
        return parse(cls, {**rest, "arm": parsed}, where)

    def to_table(self) -> dict:
        """The [plant] table (``from_table``'s inverse): the arm's under its model's name."""
        out = as_table({f.name: getattr(self, f.name) for f in fields(self)
                        if f.name != "arm"})
        if self.arm is not None:
            out[self.model] = as_table(self.arm)
        return out


def _arms() -> dict:
    """The arms of ``plants.kinds.ARMS`` by model name (a table of None: [plant]'s own keys)."""
    from ..plants.kinds import ARMS

    return {arm.name: arm for arm in ARMS}


@dataclass(frozen=True)
class InitialState:
    """[initial]: q(0) (rad) and q'(0) (rad/s)."""

    q: tuple[float, ...] = (1.0, 0.5)
    dq: tuple[float, ...] = (0.5, 1.0)


@dataclass(frozen=True)
class FaultsConfig:
    """[faults]: L(t) = 1 + sum(effectiveness) and the additive fault tau_bar(t)."""

    effectiveness: tuple[Component, ...] = ()
    additive: tuple[Component, ...] = ()


@dataclass(frozen=True)
class PPFConfig:
    """[ppf]: the funnel rho_i(t). 'finite_time' is eq. (10); 'exponential' is
    (rho0 - rho_T) exp(-kappa t) + rho_T (Bechlioulis-Rovithakis)."""

    kind: Literal["finite_time", "exponential"] = "finite_time"
    rho0: PerJoint = 1.5
    rho_T: PerJoint = 0.001
    kappa: PerJoint = 2.0
    T_s: PerJoint = 1.0

    def __post_init__(self):
        for name in ("rho0", "rho_T", "kappa", "T_s"):
            require_positive(getattr(self, name), name)


@dataclass(frozen=True)
class ControlConfig:
    """[control]: which controller runs, and how it is implemented.

    rate_hz unset: continuous control (the letter). Otherwise sampled-data control at that
    rate with zero-order hold, optional seeded measurement noise, encoder quantization, a
    one-sample computation delay and torque saturation.
    """

    controller: str = controllers.DEFAULT
    rate_hz: float | None = None
    noise_q_std: float = 0.0
    noise_dq_std: float = 0.0
    quantization_q: float = 0.0
    quantization_dq: float = 0.0
    delay_samples: int = 0
    saturate: bool = False
    torque_limit: PerJoint | None = None
    seed: int = 0

    def __post_init__(self):
        if self.rate_hz is not None:
            require(self.rate_hz > 0, "rate_hz", "must be > 0 (omit it for continuous control)",
                    self.rate_hz)
        for name in ("noise_q_std", "noise_dq_std", "quantization_q", "quantization_dq"):
            require(getattr(self, name) >= 0, name, "must be >= 0", getattr(self, name))
        require(self.delay_samples in (0, 1), "delay_samples", "must be 0 or 1",
                self.delay_samples)
        if self.torque_limit is not None:
            require_positive(self.torque_limit, "torque_limit")
        require(self.seed >= 0, "seed", "must be >= 0", self.seed)
        sampled_only = (self.noise_q_std, self.noise_dq_std, self.quantization_q,
                        self.quantization_dq, self.delay_samples)
        require(self.rate_hz is not None or not any(sampled_only), "rate_hz",
                "noise, quantization and delay need sampled-data control (set rate_hz)")


@dataclass(frozen=True)
class SimConfig:
    """[sim]: horizon (s), RK4 step (s), and how often a step is recorded."""

    horizon: float = 10.0
    dt: float = 1e-4
    record_every: int = 1

    def __post_init__(self):
        require(math.isfinite(self.horizon), "horizon", "must be finite", self.horizon)
        require(self.horizon > 0, "horizon", "must be > 0", self.horizon)
        require(self.dt > 0, "dt", "must be > 0", self.dt)
        require(self.dt <= self.horizon, "dt", "must not exceed the horizon", self.dt)
        require(self.record_every >= 1, "record_every", "must be >= 1", self.record_every)


@dataclass(frozen=True)
class MetricsConfig:
    """[metrics]: settling band (rad), the torque total-variation rate (N m/s) above which a
    run is flagged as chattering, and the weights [w1, w2] of the performance vector
    z = [w1 x1; w2 x2] that every law's L2 ratio uses."""

    settling_band: float = 0.01
    chatter_tv_rate: float = 1e4
    performance_weights: tuple[float, ...] = (1.0, 1.0)

    def __post_init__(self):
        require(len(self.performance_weights) == 2 and all(
            w >= 0 for w in self.performance_weights) and any(self.performance_weights),
            "performance_weights", "expected [w1, w2], both >= 0, not both 0",
            self.performance_weights)
        require(self.settling_band > 0, "settling_band", "must be > 0", self.settling_band)
        require(self.chatter_tv_rate > 0, "chatter_tv_rate", "must be > 0",
                self.chatter_tv_rate)
