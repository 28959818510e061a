"""The engines: loaded engine modules, the compiled parts a run needs, and their compile times.

A single run needs two compiled parts (``Part``):

- the **loop of its plant kind** (``kind_loop(kind)``: ``run`` and ``policy_step`` of one
  kind of ``plants.kinds.KINDS``), compiled once for every law;
- its **law's entry** (``law_part(controller)``), the law's kernel compiled on its own in
  about a second: a new law, or an edit of one, compiles that and nothing else.

``for_controller(c, kind)`` is the ``Engine`` of the pair; ``batch_engine(c, kind, n,
sampled)`` the lock-step batch engine of one law on one plant kind with n joints (one part,
the law inlined and vectorized with the loop); ``InterpretedLoop`` what a plain Python law's
interpreted loop compiles on first use. Each part knows whether its first call compiles,
what that is expected to take (``compile_estimate``: measured on this machine for a part of
the same shape, else a first guess, and it says which) and records what it took.

Layer: engine (imports ``cache``, ``controllers``, ``plants``, ``kernels`` and the engine
modules below it). Used by ``simulation`` and the layers above.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

from ..cache import cache_dir
from ..errors import ManipctlError
from ..io import write_bytes
from ..kernels import bundles, jit, law_abi
from ..plants.kinds import KINDS, kind_of
from . import generate
from .modules import load_module
from .sources import fingerprint, kernel_sources
from .vectorize import interleave_for

#: what a first compilation costs on the 2-core development machine (s), by the first word
#: of a part's family, until a part of that shape is measured here
FIRST_GUESS_S = {"loop": 25.0, "policy": 8.0, "law": 1.5, "interpreted": 30.0,
                 "batch": 40.0}


# ---------------------------------------------------------------------- compile times
def compile_times() -> dict:
    """The compile times measured on this machine, by family ("loop-twolink", ...)."""
    try:
        times = json.loads((cache_dir() / "compile-times.json").read_text())
    except (OSError, ValueError):
        return {}
    return times if isinstance(times, dict) else {}


def compile_estimate(family: str) -> tuple[float, bool]:
    """(seconds, measured): what the first compilation of the part ``family`` is expected
    to take, as measured here for that part, else a first guess (the last part of its kind
    measured here, else the development machine's figure)."""
    times = compile_times()
    if isinstance(times.get(family), (int, float)):
        return float(times[family]), True
    key = family.split("-")[0]
    same_kind = [v for k, v in times.items()
                 if k.startswith(key + "-") and isinstance(v, (int, float))]
    return (float(same_kind[-1]) if same_kind else FIRST_GUESS_S.get(key, 60.0)), False


def record_compile_time(family: str, seconds: float) -> None:
    times = compile_times()
    times.pop(family, None)                  # last in order: the newest of its kind
    times[family] = round(seconds, 2)
    try:
        write_bytes(cache_dir() / "compile-times.json", json.dumps(times).encode())
    except OSError:
        pass


# ---------------------------------------------------------------------- parts
@dataclass(frozen=True)
class Part:
    """One compiled function of a generated module: ``module.<name>``, compiled for
    ``signature`` when it has one (a law's entry), else at its first call."""

    family: str                      # "loop-twolink", "law-ftnhc-ppc", "batch-...", ...
    title: str                       # what it is, e.g. "the two-link arm's closed loop"
    module: ModuleType
    name: str = "run"
    signature: object = None
    vectorized: bool = False         # a batch engine's: compiled with the vector width forced
    interleave: int = 1              # ... and its lane loops' interleave (vectorize)

    @property
    def function(self):
        return getattr(self.module, self.name)

    def needs_compiling(self) -> bool:
        """Whether the function has no compiled code here or on disk yet."""
        fn = self.function
        if fn.signatures:
            return False
        index = getattr(getattr(fn._cache, "_cache_file", None), "_index_path", None)
        return not (index and os.path.exists(index))

    def compile(self, signature=None) -> None:
        """Compile (or load) the function for its signature, or for ``signature`` (the
        argument types of a first call)."""
        self.function.compile(self.signature or signature)

    def compile_estimate(self) -> tuple[float, bool]:
        return compile_estimate(self.family)

    def record_compile_time(self, seconds: float) -> None:
        record_compile_time(self.family, seconds)


@dataclass(frozen=True)
class Engine:
    """What a run calls: ``run`` (or another function of ``module``), with the parts that
    must be compiled first."""

    family: str
    title: str
    module: ModuleType
    parts: tuple                 # Part records: the law's entry first, then the loop
    controllers: tuple = ()      # the Controller records it runs
    vectorized: bool = False     # a batch engine (compiled with the loop vectorizer forced)
    lanes: int = 1               # a batch engine's width (its buffers' last axis)
    interleave: int = 1          # a batch engine's lane loops' interleave (vectorize)

    @property
    def run(self):
        return self.module.run

    def needs_compiling(self) -> bool:
        return any(p.needs_compiling() for p in self.parts)

    def kind_of(self, controller) -> int:
        """``Law.kind`` for ``controller`` in this engine: its entry's address (the batch
        engine, which inlines its one law, ignores it)."""
        if not any(c is controller for c in self.controllers):
            raise ManipctlError(f"controller '{controller.name}' is not in {self.title}")
        law = next((p for p in self.parts if p.signature is not None), None)
        return law_abi.address(law.function) if law is not None else 0


@dataclass(frozen=True)
class InterpretedLoop:
    """What the interpreted loop of a Python law compiles on its first use (the plant
    kinds' routines and the kernels it calls from Python)."""

    family: str = "interpreted"
    title: str = "the kernels of the interpreted loop"
    vectorized: bool = False
    controllers: tuple = ()          # no law of its own: a Python law is not compiled
    signature: object = None         # compiled by its first call

    @property
    def parts(self) -> tuple:
        return (self,)

    @property
    def marker(self) -> Path:
        """Stands for what it compiles: the kernels and every plant kind's routines (it
        calls the arm's kind from Python), so an edit of either announces it again."""
        digest = hashlib.sha256(kernel_sources())
        for kind in KINDS:
            for fn in generate.plant_functions(kind):
                digest.update(fingerprint(fn))
        return cache_dir() / f"interpreted-{digest.hexdigest()[:16]}"

    def needs_compiling(self) -> bool:
        return not self.marker.exists()

    def compile_estimate(self) -> tuple[float, bool]:
        return compile_estimate(self.family)

    def record_compile_time(self, seconds: float) -> None:
        record_compile_time(self.family, seconds)
        try:
            self.marker.touch()
        except OSError:
            pass


# ---------------------------------------------------------------------- single-run
def _kind_index(kind) -> int:
    """The number of a plant kind: an index into ``KINDS``, a ``PlantModel`` or a header."""
    if isinstance(kind, int) and not isinstance(kind, bool):
        if not 0 <= kind < len(KINDS):
            raise ManipctlError(f"plant kind {kind}: not one of the {len(KINDS)} kinds")
        return kind
    return KINDS.index(kind_of(kind))


@functools.cache
def kind_loop(kind: int) -> ModuleType:
    """The loop module of plant kind number ``kind`` (generated and imported once per
    process; compiled on its first call and cached on disk by content)."""
    pk = KINDS[kind]
    title = f"the {pk.name} arm"
    return load_module("manipctl", f"loop-{pk.name}", generate.kind_loop(pk, title),
                       generate.plant_functions(pk))


_LAW_PARTS: dict = {}


def law_part(controller) -> Part:
    """The entry of the compiled law of ``controller`` (generated once per process and law
    function; compiled for ``kernels.law_abi.SIGNATURE``, cached on disk by the content of
    everything the law reaches: an edited law is a new entry, never a stale one)."""
    key = id(controller.law)
    if key not in _LAW_PARTS:
        # the record keeps the law function alive: its id stays its key
        _LAW_PARTS[key] = (Part(f"law-{controller.name}", f"the law '{controller.name}'",
                                law_module(controller), "entry", law_abi.SIGNATURE),
                           controller.law)
    return _LAW_PARTS[key][0]


def law_module(controller) -> ModuleType:
    """The entry module of ``controller``'s law, named by what its code depends on: the law
    and what it reaches, and the protocol (``kernels.law_abi``, ``bundles``, ``jit``), not
    the loop's template."""
    source = generate.law_entry(controller.law, f"the law '{controller.name}'")
    return load_module("manipctl", f"law-{controller.name}", source,
                       [controller.law, law_abi, bundles, jit], shared=False)


def for_controller(controller, kind, function: str = "run") -> Engine:
    """The engine that runs the compiled law ``controller`` on plants of ``kind`` (a
    ``PlantModel``, a header or a kind number): its entry and the kind's loop, whose
    ``function`` (``run``, or ``policy_step``) the caller calls."""
    k = _kind_index(kind)
    module = kind_loop(k)
    # the policy's entry is a part of another shape than the loop: its own family
    shape, what = (("loop", "the closed loop") if function == "run" else
                   ("policy", "the policy sample"))
    loop = Part(f"{shape}-{KINDS[k].name}", f"{what} of the {KINDS[k].name} arm", module,
                function)
    law = law_part(controller)
    return Engine(f"{law.family}+{loop.family}", f"{loop.title} with {law.title}", module,
                  (law, loop), (controller,))


@functools.cache
def _no_law() -> Part:
    return Part("law-none", "the loop's stand-in law", law_abi, "no_law", law_abi.SIGNATURE)


def plant_loop(kind) -> Engine:
    """The loop of ``kind`` with a law that commands nothing: a plant stepped between the
    samples of a policy that runs outside the loop (``simulation.sampled``)."""
    k = _kind_index(kind)
    module = kind_loop(k)
    loop = Part(f"loop-{KINDS[k].name}", f"the closed loop of the {KINDS[k].name} arm",
                module)
    return Engine(f"plant+{loop.family}", loop.title, module, (_no_law(), loop), ())


def stand_in_address() -> int:
    """``Law.kind`` for ``plant_loop``'s engine (its law commands nothing)."""
    return law_abi.address(law_abi.no_law)


# ---------------------------------------------------------------------- batch
_BATCH_ENGINES: dict = {}


def batch_engine(controller, kind_index: int, n: int, sampled: bool = False,
                 lanes: int = 32) -> Engine:
    """The batch engine of ``controller`` (a compiled law) on plants of kind ``kind_index``
    (``plants.kinds.KINDS``) with ``n`` joints, for continuous or ``sampled``-data control,
    ``lanes`` runs wide (a multiple of 8): generated and imported once per process, compiled
    on its first call (cached on disk by content, in the same cache as every engine). Its
    time signals are a module of their own per width, shared by every law's engine
    (``generate.batch_signals``): compiled with the first, loaded by the others."""
    kind = KINDS[kind_index]
    key = (id(controller.law), kind_index, n, sampled, lanes)
    if key not in _BATCH_ENGINES:
        mode = "sampled-data" if sampled else "continuous"
        title = (f"the lock-step batch of '{controller.name}' ({kind.name}, {n} joints, "
                 f"{mode}, {lanes} lanes)")
        family = f"batch-{controller.name}-{kind.name}-{n}-{mode}"
        count = interleave_for(lanes)         # compiled with it: written in the sources
        signals = load_module("manipctl", f"batch-signals-{lanes}",
                              generate.batch_signals(lanes, f"{lanes} lanes", count))
        source = generate.batch(controller, kind, n, sampled, lanes, title, signals.__name__,
                                count)
        depends = [controller.law, *generate.plant_functions(kind)]
        module = load_module("manipctl", f"{family}-{lanes}", source, depends)
        _BATCH_ENGINES[key] = (Engine(family, title, module,
                                      (Part(family, title, module, vectorized=True,
                                            interleave=count),),
                                      (controller,), vectorized=True, lanes=lanes,
                                      interleave=count),
                               controller.law)
    return _BATCH_ENGINES[key][0]
