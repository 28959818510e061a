"""The engines: loaded engine modules with the lists they were generated from.

- ``builtin()``: the single-run engine of every law that ships with manipctl
  (``controllers.BUILTIN``) over every plant kind (``plants.kinds.KINDS``): one disk-cached
  kernel that a new scenario, plant or gain set reuses without compiling;
- ``for_controller(c)``: the engine that runs ``c``: the built-in one, or, for a law from
  elsewhere (``--law FILE``, an entry point, a Python session), one of its own, generated for
  the laws of its module, so that the built-in engine never recompiles because a user law
  appeared;
- ``batch_engine(c, kind, n, sampled)``: the lock-step batch engine of one law on one plant
  kind with n joints;
- ``InterpretedLoop``: what a plain Python law's interpreted loop compiles on first use.

Each knows whether its first call compiles, what that is expected to take (measured on this
machine: ``compile_estimate``) and records what it took.

Layer: engine (imports ``cache``, ``controllers``, ``plants``, ``kernels`` and the engine
modules below it). Used by ``simulation`` and the layers above.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from .. import controllers
from ..cache import cache_dir
from ..controllers import plugins
from ..errors import ManipctlError
from ..io import write_bytes
from ..plants.kinds import KINDS
from . import generate
from .modules import load_module
from .sources import kernel_sources, python_function

#: what a first compilation costs on the 2-core development machine (s), until measured here
COMPILE_ESTIMATE_S = {"builtin": 130.0, "law": 40.0, "interpreted": 30.0, "batch": 40.0}


@dataclass(frozen=True)
class Engine:
    """A loaded engine module and the lists it was generated from."""

    family: str                   # "builtin", "law-<name>" or "batch-<...>"
    title: str                    # what it runs, e.g. "the built-in controllers"
    module: ModuleType
    controllers: tuple            # Controller records, in kind order
    kinds: tuple                  # PlantKind records, in plant-kind order

    @property
    def run(self):
        return self.module.run

    def kind_of(self, controller) -> int:
        """The kind number of ``controller`` in this engine (by identity of its law)."""
        for i, c in enumerate(self.controllers):
            if c.name == controller.name and c.law is controller.law:
                return i
        raise ManipctlError(f"controller '{controller.name}' is not in the {self.family} "
                            "engine")

    @property
    def vectorized(self) -> bool:
        """Whether this is a batch engine (compiled with the loop vectorizer forced)."""
        return self.family.startswith("batch")

    def needs_compiling(self) -> bool:
        """Whether ``run`` has no compiled code on disk yet (its first call compiles)."""
        run = self.module.run
        if run.signatures:
            return False
        index = getattr(getattr(run._cache, "_cache_file", None), "_index_path", None)
        return not (index and os.path.exists(index))

    def compile_estimate(self) -> float:
        return compile_estimate(self.family)

    def record_compile_time(self, seconds: float) -> None:
        record_compile_time(self.family, seconds)


@dataclass(frozen=True)
class InterpretedLoop:
    """What the interpreted loop of a Python law compiles on its first use (the plant
    kinds' routines and the kernels it calls from Python)."""

    family: str = "interpreted"
    title: str = "the kernels of the interpreted loop"
    vectorized: bool = False
    controllers: tuple = ()          # no law of its own: a Python law is not compiled

    @property
    def marker(self) -> Path:
        return cache_dir() / f"interpreted-{hashlib.sha256(kernel_sources()).hexdigest()[:16]}"

    def needs_compiling(self) -> bool:
        return not self.marker.exists()

    def compile_estimate(self) -> float:
        return compile_estimate(self.family)

    def record_compile_time(self, seconds: float) -> None:
        record_compile_time(self.family, seconds)
        try:
            self.marker.touch()
        except OSError:
            pass


# ---------------------------------------------------------------------- compile times
def _family_key(family: str) -> str:
    return family.split("-")[0]


def compile_times() -> dict:
    """The compile times measured on this machine, by family key ("builtin", "law", ...)."""
    try:
        return json.loads((cache_dir() / "compile-times.json").read_text())
    except (OSError, ValueError):
        return {}


def compile_estimate(family: str) -> float:
    """Seconds the first compilation of ``family`` is expected to take: as measured here
    the last time, else the development machine's figure."""
    key = _family_key(family)
    return float(compile_times().get(key) or COMPILE_ESTIMATE_S.get(key, 60.0))


def record_compile_time(family: str, seconds: float) -> None:
    times = compile_times()
    times[_family_key(family)] = round(seconds, 1)
    try:
        write_bytes(cache_dir() / "compile-times.json", json.dumps(times).encode())
    except OSError:
        pass


# ---------------------------------------------------------------------- single-run
def _load(family: str, laws, kinds, title: str) -> ModuleType:
    depends = [*laws, *(f for k in kinds for f in generate.plant_functions(k))]
    return load_module("manipctl_engine", family, generate.single(laws, kinds, title),
                       depends)


@functools.cache
def builtin() -> Engine:
    """The engine of the built-in controllers (``controllers.BUILTIN``)."""
    laws = [c.law for c in controllers.BUILTIN]
    module = _load("builtin", laws, KINDS, "the built-in controllers")
    return Engine("builtin", "the built-in controllers", module, tuple(controllers.BUILTIN),
                  KINDS)


_ENGINES: dict = {}


def _module_laws(controller) -> tuple:
    """The registered compiled laws of the module of ``controller``'s law, in definition
    order, with ``controller`` itself: they share an engine, so a file of several laws
    compiles once (a law of the file that was not picked, ``FILE.py:NAME``, is not
    compiled: a broken neighbour does not block it)."""
    module = sys.modules.get(python_function(controller.law).__module__)
    known = set(controllers.registry().values())
    found = [c for c in plugins.laws_in(module).values() if c.compiled and c in known
             ] if module else []
    found = list(dict.fromkeys(found))
    return tuple(found) if controller in found else (controller,)


def for_controller(controller) -> Engine:
    """The engine that runs ``controller``: the built-in one for a built-in law, else one
    generated for the laws of its module (compiled once, cached on disk by content)."""
    if any(c is controller for c in controllers.BUILTIN):
        return builtin()
    group = _module_laws(controller)
    key = tuple(id(c.law) for c in group)
    if key not in _ENGINES:
        names = ", ".join(f"'{c.name}'" for c in group)
        title = f"the law{'s' if len(group) > 1 else ''} {names}"
        family = f"law-{group[0].name}"
        module = _load(family, [c.law for c in group], KINDS, title)
        _ENGINES[key] = Engine(family, title, module, group, KINDS)
    return _ENGINES[key]


# ---------------------------------------------------------------------- batch
_BATCH_ENGINES: dict = {}


def batch_engine(controller, kind_index: int, n: int, sampled: bool = False) -> Engine:
    """The batch engine of ``controller`` (a compiled law) on plants of kind ``kind_index``
    (``plants.kinds.KINDS``) with ``n`` joints, for continuous or ``sampled``-data control:
    generated and imported once per process, compiled on its first call (cached on disk
    by content, in the same cache as every engine)."""
    kind = KINDS[kind_index]
    key = (id(controller.law), kind_index, n, sampled)
    if key not in _BATCH_ENGINES:
        mode = "sampled-data" if sampled else "continuous"
        title = (f"the lock-step batch of '{controller.name}' ({kind.name}, {n} joints, "
                 f"{mode})")
        family = f"batch-{controller.name}-{kind.name}-{n}-{mode}"
        source = generate.batch(controller, kind, n, sampled, title)
        depends = [controller.law, *generate.plant_functions(kind)]
        module = load_module("manipctl_batch", family, source, depends)
        _BATCH_ENGINES[key] = Engine(family, title, module, (controller,), (kind,))
    return _BATCH_ENGINES[key]
