"""An engine's first call: its compiled code loaded from disk, or compiled (announced, timed,
recorded), and a user law's failures there as one line.

``first_call(eng, call, *, law_args, on_compile)`` is the one way every driver (the
single-run loop, the policy, the batch) calls an engine the first time in a process.
``on_compile`` is the caller's: a function of the engine returning a context manager around
the compilation (the command line's progress display); without one, ``announce`` prints one
line on stderr. Nothing here is patched from above.

Layer: engine (imports ``controllers.plugins``, ``errors``, ``cache`` and the engine modules
below it). Used by ``simulation``.
"""

from __future__ import annotations

import contextlib
import re
import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..cache import cache_dir
from ..controllers.plugins import origin_of
from ..errors import ConfigError, ManipctlError
from .sources import source_file
from .vectorize import VECTOR_WIDTH, vector_width

#: what ``first_call`` calls around a compilation when the caller gives nothing
OnCompile = Callable[[object], contextlib.AbstractContextManager]


class CompileError(ManipctlError):
    """A law's kernel does not compile: names the user's file and line."""


def announce(eng) -> contextlib.AbstractContextManager:
    """Say, once, that the engine is being compiled (stderr), with the expected time."""
    print(f"manipctl: compiling the closed loop for {eng.title} (once, about "
          f"{eng.compile_estimate():.0f} s; cached in {cache_dir()})",
          file=sys.stderr, flush=True)
    return contextlib.nullcontext()


#: one first call at a time in a process: a second thread that needs the same engine (the
#: comparison runs its own runs beside its studies) waits, then finds it compiled, so the
#: compilation is announced, timed and recorded once (numba would compile it once anyway)
_FIRST_CALLS = threading.RLock()


def first_call(eng, call, *, law=None, law_args=None,
               on_compile: OnCompile | None = None) -> None:
    """Call ``call`` (the engine's first call in this process: zero steps). When that
    compiles, it is announced through ``on_compile`` (default ``announce``), timed and
    recorded; a batch engine compiles with the vector width forced. A user's law ``law``
    (the one the caller runs) is tried on its own first (seconds: ``check_law`` on
    ``law_args()``, a function: the trial's arguments are made only then), so that a law
    that does not compile or writes out of bounds is one line, before any announcement."""
    from numba.core.errors import NumbaError

    if not eng.needs_compiling():          # compiled here or on disk: no lock, no trial
        call()
        return
    with _FIRST_CALLS:
        fresh = eng.needs_compiling()      # another thread may have compiled it meanwhile
        start = time.perf_counter()
        try:
            if fresh and eng.family != "builtin" and law is not None and law_args is not None:
                check_law(law, law_args())
            shown = (on_compile or announce)(eng) if fresh else contextlib.nullcontext()
            width = VECTOR_WIDTH if fresh and getattr(eng, "vectorized", False) else 0
            with shown, vector_width(width):
                call()
        except NumbaError as err:
            law = law or next(iter(eng.controllers), None)
            if eng.family == "builtin" or law is None:     # manipctl's own code: a bug
                raise
            raise CompileError(compile_reason(err, law)) from err
        if fresh:
            eng.record_compile_time(time.perf_counter() - start)


def where(err: BaseException, law) -> str:
    """'FILE:LINE' of the deepest frame of ``err`` in the law's own file (or its name)."""
    path = source_file(law.law)
    line = None
    for frame in traceback.extract_tb(err.__traceback__):
        if path is not None and Path(frame.filename) == path:
            line = frame.lineno
    shown = origin_of(law) or path or law.name
    return f"{shown}:{line}" if line else str(shown)


def check_law(law, args) -> None:
    """Try a user's law once on the initial state, before it runs: in numba without
    reference counting (a law that allocates is one line with its line number) and in
    Python (numba does not check bounds: a law that writes a state or a signal its
    ``Controller`` does not declare, or fails on the first call, is one line)."""
    import numba
    from numba.core.errors import NumbaError

    if law.compiled:
        try:
            numba.njit(_nrt=False, error_model="numpy")(law.law.py_func).compile(
                tuple(numba.typeof(a) for a in args))
        except NumbaError as err:
            raise CompileError(compile_reason(err, law)) from err
    py = law.law.py_func if law.compiled else law.law
    try:
        with np.errstate(all="ignore"):
            py(*args)
    except Exception as err:  # noqa: BLE001 - the user's code: any failure is one line
        hint = (" (does it write a state or a signal its Controller does not declare?)"
                if isinstance(err, IndexError) else "")
        raise ConfigError(f"{where(err, law)}: the law '{law.name}' fails on the initial "
                          f"state: {type(err).__name__}: {err}{hint}") from err


def compile_reason(err: BaseException, controller) -> str:
    """One line for a law whose kernel failed to compile: the user's file and line, and
    the first line of numba's reason."""
    text = str(err)
    place = ""
    path = source_file(controller.law)
    if path is not None:
        # numba prints the file relative to the working folder: match on its name, in its
        # two forms ('File "x.py", line 17' and 'at /path/x.py (17)')
        name = re.escape(path.name)
        lines = (re.findall(rf'File "[^"]*{name}", line (\d+)', text)
                 or re.findall(rf"at \S*{name} \((\d+)\)", text))
        shown = origin_of(controller) or path
        place = f"{shown}:{lines[0]}" if lines else str(shown)
    reason = next((ln.strip() for ln in text.splitlines()
                   if ln.strip() and not ln.startswith(("-", "File", "During:"))
                   and "Failed in nopython mode" not in ln), type(err).__name__)
    if "NRT required but not enabled" in text:
        reason = ("it allocates an array (a numpy expression such as inp.q - inp.qd, or "
                  "np.zeros): the loop runs without reference counting; write element by "
                  "element into out and work")
    # numba spells whole types out: "of type LawInput(float64, array(float64, ...), ...)"
    reason = re.sub(r"\b(LawInput|LawOutput|Scratch|NamedTuple)\([^\n]*\)", r"\1", reason)
    reason = re.sub(r"\x1b\[[0-9;]*m", "", reason)          # numba's terminal colours
    if len(reason) > 160:
        reason = reason[:157] + "..."
    return (f"{place or controller.name}: the law '{controller.name}' does not compile: "
            f"{reason} (--debug shows numba's full message)")
