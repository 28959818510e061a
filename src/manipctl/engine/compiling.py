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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cache import cache_dir
from ..controllers import BUILTIN
from ..controllers.plugins import origin_of
from ..errors import ConfigError, ManipctlError
from .sources import source_file
from .vectorize import VECTOR_WIDTH, vector_width

#: what ``first_call`` calls around a compilation when the caller gives nothing
OnCompile = Callable[[object], contextlib.AbstractContextManager]


class CompileError(ManipctlError):
    """A law's kernel does not compile: names the user's file and line."""


@dataclass
class Compilation:
    """What a first call compiles: the parts (``engines.Part``) that have no compiled code
    yet, what they are expected to take together (``seconds``; ``measured``: every part's
    figure was measured on this machine for a part of that shape, else it is a first
    guess) and, once done, what each took (``times``: family -> seconds)."""

    parts: tuple
    times: dict = field(default_factory=dict)
    workers: int = 1                 # processes compiling side by side (engine.parallel)

    @property
    def title(self) -> str:
        titles = [p.title for p in self.parts]
        laws = [t for t in titles if t.startswith("the law ")]
        if len(titles) > 3 and len(laws) > 1:     # a comparison's laws: counted, not listed
            titles = [t for t in titles if not t.startswith("the law ")] + [f"{len(laws)} laws"]
        text = titles[0] if len(titles) == 1 else ", ".join(titles[:-1]) + " and " + titles[-1]
        return text + (f" on {self.workers} cores" if self.workers > 1 else "")

    @property
    def seconds(self) -> float:
        """The expected wall time: the parts' sum, shared by the workers (never less than
        the longest part)."""
        each = [p.compile_estimate()[0] for p in self.parts]
        return max(max(each, default=0.0), sum(each) / self.workers)

    @property
    def measured(self) -> bool:
        return all(p.compile_estimate()[1] for p in self.parts)

    def estimate_text(self) -> str:
        """"about 25 s, as measured here" or "under a second: a first guess"."""
        how = "as measured here" if self.measured else "a first guess"
        about = "under a second" if self.seconds < 0.95 else f"about {self.seconds:.0f} s"
        return f"{about}{', ' if self.measured else ': '}{how}"

    def times_text(self) -> str:
        """Each part's compile time: "the law 'x' 0.8 s, the closed loop of ... 24.1 s"."""
        return ", ".join(f"{p.title} {self.times[p.family]:.1f} s" for p in self.parts
                         if p.family in self.times)


def announce(job: Compilation) -> contextlib.AbstractContextManager:
    """Say, once, what is being compiled (stderr), with the expected time."""
    print(f"manipctl: compiling {job.title} (once, {job.estimate_text()}; cached in "
          f"{cache_dir()})", file=sys.stderr, flush=True)
    return contextlib.nullcontext()


#: one first call at a time in a process: a second thread that needs the same engine (the
#: comparison runs its own runs beside its studies) waits, then finds it compiled, so the
#: compilation is announced, timed and recorded once (numba would compile it once anyway)
FIRST_CALLS = threading.RLock()


def _builtin(law) -> bool:
    return any(c is law for c in BUILTIN)


def first_call(eng, call, *, law=None, law_args=None,
               on_compile: OnCompile | None = None) -> None:
    """Call ``call`` (the engine's first call in this process: zero steps). When parts of
    ``eng`` have no compiled code yet, that is announced through ``on_compile`` (default
    ``announce``, given the ``Compilation``), each part is timed and recorded: a law's
    entry compiled first (its signature is known), then the rest by ``call``; a batch
    engine compiles with the vector width forced. A user's law ``law`` (the one the caller
    runs) is tried on its own first (``check_law`` on ``law_args()``, a function: the
    trial's arguments are made only then), so that a law that does not compile or writes
    out of bounds is one line, before any announcement."""
    from numba.core.errors import NumbaError

    if not eng.needs_compiling():          # compiled here or on disk: no lock, no trial
        if _loaded(eng, call):
            return
    with FIRST_CALLS:
        job = Compilation(tuple(p for p in eng.parts if p.needs_compiling()))
        try:
            if job.parts and law is not None and law_args is not None and not _builtin(law):
                check_law(law, law_args())
            shown = (on_compile or announce)(job) if job.parts else contextlib.nullcontext()
            width, interleave = ((VECTOR_WIDTH, eng.interleave)
                                 if job.parts and eng.vectorized else (0, 1))
            with shown, vector_width(width, interleave):
                for part in job.parts:
                    if part.signature is not None:
                        job.times[part.family] = _timed(part.compile)
                rest = [p for p in job.parts if p.signature is None]
                seconds = _timed(lambda: _loaded(eng, call) or call())
                for part in rest:
                    job.times[part.family] = seconds
        except NumbaError as err:
            law = law or next(iter(eng.controllers), None)
            if law is None or _builtin(law):          # manipctl's own code: a bug
                raise
            raise CompileError(compile_reason(err, law)) from err
        for part in job.parts:
            if part.family in job.times:
                part.record_compile_time(job.times[part.family])


def _loaded(eng, call) -> bool:
    """Call ``call`` (a first call: it loads what is compiled on disk); True when it
    succeeded. A cache entry that fails to load (a truncated or corrupt file: anything but
    numba's compile errors and manipctl's own, as a zero-step call computes nothing) is
    discarded with one warning line, never loaded again; False: the caller compiles."""
    from numba.core.errors import NumbaError

    try:
        call()
        return True
    except (NumbaError, ManipctlError):
        raise
    except Exception as err:  # noqa: BLE001 - whatever a damaged file makes numba raise
        damaged = [p for p in eng.parts if p.signature is not None and not _loads(p)]
        # an entry loads by itself; when every entry does, what failed is the rest (the loop)
        for part in damaged or [p for p in eng.parts if p.signature is None]:
            cache = getattr(getattr(part, "function", None), "_cache", None)
            if cache is not None:
                cache.flush()         # its index emptied: the next call compiles, saves
        what = " and ".join(p.title for p in damaged) if damaged else eng.title
        print(f"manipctl: warning: discarded a damaged cache entry of {what} "
              f"({type(err).__name__}: {str(err)[:80]}); compiling it again",
              file=sys.stderr, flush=True)
        return False


def _loads(part) -> bool:
    """Whether ``part`` (one with a signature) loads, or compiles, on its own."""
    try:
        part.compile()
        return True
    except Exception:  # noqa: BLE001 - see _loaded
        return False


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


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
