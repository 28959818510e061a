"""The one controller interface: a ``Controller`` record and its ``Gains``.

A controller is one definition (one module for the built-ins, one file for a user's law):

    @dataclass(frozen=True)
    class CtcGains(Gains):
        kp: PerJoint = 16.0
        kd: PerJoint = 8.0

        def __post_init__(self):
            require(positive(self.kp), "kp", "must be > 0", self.kp)

    G = CtcGains.layout()            # G.kp == 0, G.kd == 1: the rows of the packed gains

    @kernel
    def ctc(g, inp, s, out, work):   # the law protocol (manipctl.kernels.bundles)
        ...  g[G.kp, i] ...

    CTC = Controller(name="ctc", law=ctc, gains=CtcGains, title=..., source=...)

The gains dataclass's fields *are* the kernel's parameter layout: ``Gains.pack(n)`` writes
field i into row i of an (n_fields x n) array (a number on every joint, or one value per
joint), and ``layout()`` gives the law the row of each field by name, so no order is
written twice. Fields are numbers (float, int, bool: packed as 0/1), per-joint numbers
(``PerJoint``), or a ``Literal`` of strings (packed as the index of the choice).

Calling a controller with gains gives a configured one: ``CTC(kp=25.0)`` is what
``manipctl.simulate(scenario, CTC(kp=25.0))`` runs.

Layer: ``manipctl.controllers``, its bottom; imports ``config``, ``errors``,
``kernels.bundles`` and ``controllers.space`` only. Used by every law module, the registry
and plug-ins, and ``lawkit``.
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from collections import namedtuple
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, get_args, get_origin

import numpy as np

from ..config import parse
from ..errors import ConfigError
from ..kernels.bundles import NEEDS
from .space import Space

PerJoint = float | tuple[float, ...]
#: the size of a state block as long as the arm's parameter vector (the regressor's p)
PARAMETERS = "parameters"
#: the initial value of such a block that is the nominal arm's parameters
THETA0 = "theta0"


def positive(value) -> bool:
    """Every entry of a number or a per-joint tuple is > 0."""
    return all(v > 0 for v in (value if isinstance(value, tuple) else (value,)))


def nonnegative(value) -> bool:
    return all(v >= 0 for v in (value if isinstance(value, tuple) else (value,)))


class Gains:
    """Base of a controller's frozen gains dataclass (see the module docstring)."""

    @classmethod
    @functools.cache
    def layout(cls):
        """A namedtuple of the row of each field in ``pack``'s array, for the law."""
        names = [f.name for f in dataclasses.fields(cls)]
        return namedtuple(f"{cls.__name__}Layout", names)(*range(len(names)))

    @classmethod
    @functools.cache
    def hints(cls) -> dict:
        """The fields' type hints, resolved once per class (``pack`` runs once per run)."""
        return typing.get_type_hints(cls)

    def pack(self, n: int, where: str = "controllers") -> np.ndarray:
        """The gains as the kernel reads them: float64 (n_fields x n), row i = field i."""
        hints = type(self).hints()
        fields = dataclasses.fields(self)
        out = np.zeros((len(fields), n))
        for row, f in enumerate(fields):
            value = getattr(self, f.name)
            tp = hints[f.name]
            if get_origin(tp) is Literal:
                out[row] = get_args(tp).index(value)
            elif isinstance(value, tuple):
                if len(value) not in (1, n):
                    raise ConfigError(f"{where}.{f.name}: expected 1 value, or one per joint "
                                      f"({n}) (got {len(value)})")
                out[row] = np.asarray(value, dtype=float)
            else:
                out[row] = float(value)
        return np.ascontiguousarray(out)

    def values(self) -> dict:
        """The fields and their values (the scenario's ``[controllers.NAME]`` table)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True, eq=False)
class Controller:
    """A control law and everything manipctl needs to know about it (compared and hashed
    by identity: two records are two laws).

    law            the compiled law (``@manipctl.lawkit.kernel``), or a plain Python
                   function with the same signature (run by the Python loop)
    gains          its frozen ``Gains`` dataclass; the defaults are the shipped gains
    state          blocks of the law's own state, integrated with the plant: a name (a
                   per-joint block, n values), or (name, size) with size an int >= 1 or
                   "parameters" (p, the length of the nominal arm's theta: the
                   regressor's), e.g. ("eta",) or ("s", ("theta_hat", "parameters"));
                   stored as the names (``state``) and the sizes (``block_sizes``: None
                   per joint, an int, or "parameters")
    initial_state  the state's value at t = 0, one entry per block (default 0): a number
                   on every value of the block, or "theta0" (a "parameters" block only):
                   the nominal arm's parameter vector, from the scenario
    adaptive_gain  the state block that metrics and figures show as "adaptive gain"
    signals        per-joint signals the law records at each step, e.g. ("xi",)
    needs          nominal terms the loop computes for the law beyond H0 and C0 q' + G0:
                   "coriolis" (the matrix C0), "gravity" (G0); "regressor": the law's
                   regressor buffer work.y (n x p), on an arm whose kind has one
    scratch        rows of the (rows x n) scratch vectors the law may use
    uses_funnel    the law is undefined outside the funnel: the run stops at its boundary
    stand_in_for   the letter's comparison law this one stands in for (labels in reports)
    family         the law this one is a variant of (default: none, its own family): one
                   family counts once in the comparison's medians and Pareto layers
    space          its search space (``controllers.space.Space``): the range of every gain
                   its theory leaves free, the others fixed with the reason;
                   ``manipctl tune`` searches it (None: the law is not tuned)
    design_rule    a function(scenario) -> {field: value}: the gains the law's own design
                   rules give for a scenario (see manipctl.paper.tuning)
    gains_origin   where the default gains come from, for reports: "source: ...",
                   "design rule", "tuned", "default: ..."
    metrics        a function(result) -> dict of law-specific metrics (metrics.json "law")
    performance    a function(result) -> dict of the series of the law's own performance
                   vector: z_norm, l2_ratio and, when its theory gives them, gamma and
                   l2_bound; Figs. 9-10 of its runs show these (the comparison's common
                   vector is ``metrics.l2_terms``)
    """

    name: str
    law: Callable
    gains: type
    title: str
    source: str = ""
    equations: str = ""
    state: tuple = ()
    initial_state: tuple = ()
    adaptive_gain: str | None = None
    signals: tuple[str, ...] = ()
    needs: tuple[str, ...] = ()
    scratch: int = 8
    uses_funnel: bool = False
    stand_in_for: str = ""
    family: str = ""
    space: Space | None = None
    design_rule: Callable | None = None
    gains_origin: str = "default"
    metrics: Callable | None = None
    performance: Callable | None = None
    block_sizes: tuple = dataclasses.field(default=(), init=False)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or not all(
                ch.isalnum() or ch in "-_" for ch in self.name):
            raise ConfigError(f"controller name {self.name!r}: letters, digits, '-' and '_' "
                              "only (it is a key of the scenario: controllers.NAME.gain)")
        if not (isinstance(self.gains, type) and dataclasses.is_dataclass(self.gains)
                and issubclass(self.gains, Gains)):
            raise ConfigError(f"controller '{self.name}': gains must be a frozen dataclass "
                              "deriving from manipctl.lawkit.Gains")
        if not callable(self.law):
            raise ConfigError(f"controller '{self.name}': law must be a function")
        for need in self.needs:
            if need not in NEEDS:
                raise ConfigError(f"controller '{self.name}': needs {need!r}: expected "
                                  f"{', '.join(NEEDS)}")
        self._split_state()
        if self.initial_state and len(self.initial_state) != len(self.state):
            raise ConfigError(f"controller '{self.name}': initial_state has "
                              f"{len(self.initial_state)} values, one per state block "
                              f"({len(self.state)}) expected")
        for value, size, name in zip(self.initial_state, self.block_sizes, self.state,
                                     strict=False):
            if isinstance(value, str) and not (value == THETA0 and size == PARAMETERS):
                raise ConfigError(f"controller '{self.name}': initial_state of block "
                                  f"'{name}': {value!r}: a number, or '{THETA0}' for a "
                                  f"block of size '{PARAMETERS}'")
        if self.adaptive_gain is not None and self.adaptive_gain not in self.state:
            raise ConfigError(f"controller '{self.name}': adaptive_gain "
                              f"{self.adaptive_gain!r} is not one of its state blocks")
        if self.space is not None:
            if not isinstance(self.space, Space):
                raise ConfigError(f"controller '{self.name}': space must be a "
                                  "manipctl.lawkit.Space (got "
                                  f"{type(self.space).__name__})")
            self.space.check(self.name, self.gains)

    def _split_state(self) -> None:
        """``state`` as the names, ``block_sizes`` as the sizes; a block of no value is an
        error naming the law and the rule."""
        names, sizes = [], []
        for block in self.state:
            if isinstance(block, str):
                name, size = block, None
            elif isinstance(block, (tuple, list)) and len(block) == 2:
                name, size = block
            else:
                name, size = None, None
            if not isinstance(name, str) or not name:
                raise ConfigError(f"controller '{self.name}': state block {block!r}: a name, "
                                  "or (name, size)")
            if size is not None and size != PARAMETERS and not (
                    isinstance(size, int) and not isinstance(size, bool) and size >= 1):
                raise ConfigError(f"controller '{self.name}': state block '{name}': size "
                                  f"{size!r}: a block holds at least one value (an int >= "
                                  f"1, or '{PARAMETERS}')")
            names.append(name)
            sizes.append(size)
        if len(set(names)) != len(names):
            raise ConfigError(f"controller '{self.name}': state blocks {names}: a name "
                              "appears twice")
        object.__setattr__(self, "state", tuple(names))
        object.__setattr__(self, "block_sizes", tuple(sizes))

    # ------------------------------------------------------------------ derived
    @property
    def compiled(self) -> bool:
        """Whether the law is a numba kernel (else the Python loop runs it)."""
        return hasattr(self.law, "py_func")

    @property
    def needs_bits(self) -> int:
        bits = 0
        for need in self.needs:
            bits |= NEEDS[need]
        return bits

    @property
    def uses_parameters(self) -> bool:
        """Whether a state block has the length of the arm's parameter vector."""
        return PARAMETERS in self.block_sizes

    def sizes(self, n: int, p: int | None = None) -> tuple[int, ...]:
        """The length of each state block with n joints and p arm parameters (p is needed
        only by a "parameters" block)."""
        if self.uses_parameters and p is None:
            raise ConfigError(f"controller '{self.name}': a state block has the length of "
                              "the arm's parameters; the arm's parameter count is needed")
        return tuple(n if size is None else p if size == PARAMETERS else size
                     for size in self.block_sizes)

    def blocks(self, n: int, p: int | None = None) -> dict[str, slice]:
        """Each block's slice of the state vector s (blocks side by side, in order)."""
        out, at = {}, 0
        for name, size in zip(self.state, self.sizes(n, p), strict=True):
            out[name] = slice(at, at + size)
            at += size
        return out

    def parameters_of_width(self, n: int, m: int) -> int | None:
        """p from the width m of a state vector (None when no block needs it)."""
        if not self.uses_parameters:
            return None
        fixed = sum(n if s is None else s for s in self.block_sizes if s != PARAMETERS)
        return (m - fixed) // self.block_sizes.count(PARAMETERS)

    def state_size(self, n: int, p: int | None = None) -> int:
        return sum(self.sizes(n, p))

    def state_at_start(self, n: int, p: int | None = None,
                       theta0: np.ndarray | None = None) -> np.ndarray:
        """s(0): each block's ``initial_state`` value on its every value (0 by default), or
        theta0 (the nominal arm's parameters) for a block that starts there."""
        values = self.initial_state or (0.0,) * len(self.state)
        parts = []
        for value, size in zip(values, self.sizes(n, p), strict=True):
            if isinstance(value, str):               # THETA0, checked at construction
                if theta0 is None or len(theta0) != size:
                    raise ConfigError(f"controller '{self.name}': a state block starts at "
                                      "theta0; the arm's parameter vector is needed")
                parts.append(np.asarray(theta0, dtype=float))
            else:
                parts.append(np.full(size, float(value)))
        return np.concatenate(parts) if parts else np.zeros(0)

    @property
    def stand_in_note(self) -> str:
        """The phrase naming the law this one stands in for (empty when none)."""
        return f"stand-in for the letter's {self.stand_in_for}" if self.stand_in_for else ""

    def make_gains(self, values: dict | None = None, where: str | None = None):
        """Validated gains from a table (defaults for the missing fields)."""
        return parse(self.gains, dict(values or {}), where or f"controllers.{self.name}")

    def __call__(self, **values) -> Configured:
        """This controller with the given gains (validated; the rest default)."""
        return Configured(self, self.make_gains(values))


@dataclass(frozen=True)
class Configured:
    """A controller with its gains: what ``simulate`` runs."""

    controller: Controller
    gains: Any

    @property
    def name(self) -> str:
        return self.controller.name
