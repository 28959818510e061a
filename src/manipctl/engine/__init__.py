"""The engine: generated, compiled and disk-cached closed loops for lists of control laws and
plant kinds, single-run and lock-step batch alike.

``kernels.loop.advance`` is a template that calls its control law and its plant dynamics by
name. An engine is a small Python module that ``engine.generate`` writes from the lists: the
dispatch over the laws, the dispatch over the plant kinds, the template bound to them and
the entry point ``run``; numba inlines everything into ``run`` and caches it on disk like any
module (``engine.modules``, named by a digest of everything its code depends on:
``engine.sources``). ``engine.engines`` holds the engines a run asks for; ``engine.compiling``
their first call (compile announced through the caller's callback, a user law's failure as
one line); ``engine.vectorize`` what a batch engine compiles with.

Layer: engine, above ``scenario`` (imports ``kernels``, the foundation modules, ``plants``
and ``controllers``). Used by ``simulation`` and the layers above it. The submodules import
each other, never this facade.
"""

from .compiling import CompileError, announce, check_law, compile_reason, first_call, where
from .engines import (
    Engine,
    InterpretedLoop,
    batch_engine,
    builtin,
    compile_estimate,
    compile_times,
    for_controller,
    record_compile_time,
)
from .modules import STALE_AFTER_S, load_module, prune
from .sources import fingerprint, import_line, source_file

__all__ = ["STALE_AFTER_S", "CompileError", "Engine", "InterpretedLoop", "announce",
           "batch_engine", "builtin", "check_law", "compile_estimate", "compile_reason",
           "compile_times", "fingerprint", "first_call", "for_controller", "import_line",
           "load_module", "prune", "record_compile_time", "source_file", "where"]
