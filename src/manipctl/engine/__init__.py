"""The engine: generated, compiled and disk-cached closed loops for lists of control laws and
plant kinds, single-run and lock-step batch alike.

``kernels.loop.advance`` is a template that calls its control law and its plant dynamics by
name. An engine is made of small Python modules that ``engine.generate`` writes: the loop
of one plant kind (the template bound to the kind's dynamics and to a law called through
its address, entry point ``run``), compiled once for every law, and each law's entry (the
law's kernel alone, compiled in about a second); numba caches both on disk like any
module (``engine.modules``, named by a digest of everything its code depends on:
``engine.sources``). ``engine.engines`` holds the engines a run asks for; ``engine.compiling``
their first call (compile announced through the caller's callback, a user law's failure as
one line); ``engine.vectorize`` what a batch engine compiles with.

Layer: engine, above ``scenario`` (imports ``kernels``, the foundation modules, ``plants``
and ``controllers``). Used by ``simulation`` and the layers above it. The submodules import
each other, never this facade.
"""

from .compiling import (
    Compilation,
    CompileError,
    announce,
    check_law,
    compile_reason,
    first_call,
    where,
)
from .engines import (
    Engine,
    InterpretedLoop,
    Part,
    batch_engine,
    compile_estimate,
    compile_times,
    for_controller,
    kind_loop,
    law_part,
    plant_loop,
    record_compile_time,
    stand_in_address,
)
from .modules import STALE_AFTER_S, load_module, prune
from .parallel import compile_parts
from .sources import fingerprint, import_line, source_file

__all__ = ["STALE_AFTER_S", "CompileError", "Compilation", "Engine", "InterpretedLoop",
           "Part", "announce", "batch_engine", "check_law", "compile_estimate", "compile_parts",
           "compile_reason", "compile_times", "fingerprint", "first_call", "for_controller",
           "import_line", "kind_loop", "law_part", "load_module", "plant_loop", "prune",
           "record_compile_time", "source_file", "stand_in_address", "where"]
