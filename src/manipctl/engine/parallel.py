"""Compile several engine parts at once, one worker process per core.

``compile_parts(parts, on_compile)`` compiles the parts (``engines.Part``: a loop, laws'
entries) that a command will need (``compare``, a study) side by side in fresh worker
processes, announced once (one ``Compilation`` through ``on_compile``) and each part's
time recorded. A worker imports the part's generated module from the cache by its path
(the user's law files it imports first, from their source) and compiles the one function
for its signature into the shared on-disk cache; the caller's process then loads every
part from there. A part a worker could not compile (a user's law with an error) is left
for the caller's first call, which reports it as one line. Workers die with their parent;
an interrupted compilation (Ctrl-C, SIGTERM) terminates them at once.

Layer: engine, above ``compiling`` and ``engines`` (imports ``controllers.plugins`` and
``processes``). Used by ``simulation``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import multiprocessing
import os
import sys
import time

from ..controllers import plugins
from ..processes import die_with_parent
from .compiling import FIRST_CALLS, Compilation, announce
from .vectorize import VECTOR_WIDTH, vector_width


def _import(name: str, path: str):
    """The generated module ``name`` from its file (as ``modules.load_module`` imports it)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def _compile(name: str, path: str, function: str, signature, laws: tuple,
             vectorized: bool, interleave: int) -> float:
    """In a worker: compile ``function`` of the generated module for ``signature`` (a batch
    engine's with the vector width and its interleave forced, as ``compiling.first_call``
    does); the seconds it took."""
    for source, origin in laws:
        plugins.module_from_source(source, origin)
    start = time.perf_counter()
    with vector_width(VECTOR_WIDTH if vectorized else 0, interleave):
        getattr(_import(name, path), function).compile(signature)
    return time.perf_counter() - start


def _laws_imported(part) -> tuple:
    """(source, origin) of every user's law file the part's module imports."""
    found = (plugins.shipped_with(v) for v in vars(part.module).values() if callable(v))
    return tuple(dict.fromkeys(f for f in found if f is not None))


def compile_parts(parts, on_compile=None, workers: int | None = None) -> None:
    """Compile the ``parts`` that need it, ``(Part, signature)`` pairs (``signature``:
    the argument types of the function's first call, None for a part that has its own),
    on up to ``workers`` processes (default: the cores); each function once (two batch
    engines of one family and two widths are two functions)."""
    with FIRST_CALLS:
        todo = {}
        for part, signature in parts:
            key = (part.module.__name__, part.name)
            if key not in todo and part.needs_compiling():
                todo[key] = (part, part.signature or signature)
        if not todo:
            return
        jobs = sorted(todo.values(), key=lambda ps: -ps[0].compile_estimate()[0])
        workers = max(1, min(len(jobs), workers or os.cpu_count() or 1))
        job = Compilation(tuple(p for p, _ in jobs), workers=workers)
        pool = multiprocessing.get_context("spawn").Pool(
            workers, initializer=die_with_parent, initargs=(os.getpid(),))
        try:
            with (on_compile or announce)(job):
                pending = [(p, pool.apply_async(
                    _compile, (p.module.__name__, p.module.__file__, p.name, sig,
                               _laws_imported(p), getattr(p, "vectorized", False),
                               getattr(p, "interleave", 1))))
                    for p, sig in jobs]
                for p, result in pending:
                    while not result.ready():     # in short waits: Ctrl-C is seen at once
                        result.wait(0.2)
                    with contextlib.suppress(Exception):  # left to the first call, one line
                        job.times[p.family] = result.get()
            pool.close()
        finally:
            pool.terminate()        # an interrupted compilation leaves no worker behind
            pool.join()
        for part, _ in jobs:
            if part.family in job.times:
                part.record_compile_time(job.times[part.family])
