"""The batch engines' compile-time tools: the law's and plant's kernels rebuilt with
``kernels.vmath`` (``vector_math``), and LLVM's loop vectorizer forced to the widest vector
and an interleave of its iterations while a batch engine compiles (``vector_width``,
``interleave_for``).

Layer: engine (imports ``kernels.vmath``). Used by the generated batch engine modules and
``engine.compiling``.
"""

from __future__ import annotations

import ast
import contextlib
import inspect
import os
import sys
import tempfile
import textwrap
import types
from collections import Counter
from types import ModuleType

import numba
from numba.core.registry import CPUDispatcher

from ..kernels import vmath

#: the vector width a batch engine is compiled for: 8 doubles (zmm) where the CPU has
#: AVX-512 (1.45x LLVM's own choice of 4 on the development machine), 0 leaves it to LLVM
VECTOR_WIDTH = 8
#: the most vector iterations of a lane loop that LLVM interleaves (``interleave_for``)
MAX_INTERLEAVE = 4


def interleave_for(lanes: int) -> int:
    """How many vector iterations of a batch engine's lane loops LLVM interleaves, ``lanes``
    runs wide: the largest count up to ``MAX_INTERLEAVE`` whose iterations of
    ``VECTOR_WIDTH`` lanes each divide ``lanes`` (no lane in an interleaved loop's
    remainder). A stage's lanes are independent chains of dependent operations (log ->
    exp -> ...); one vector iteration at a time leaves the core waiting on its chain, and
    four interleaved ran a whole paper run of 32 lanes 1.06-1.07x faster, with the same
    bits (one process, the two engines in turns: docs/gpu.md)."""
    count = MAX_INTERLEAVE
    while count > 1 and lanes % (VECTOR_WIDTH * count):
        count //= 2
    return count

_REBUILT: dict[int, tuple] = {}
_OPTIONS = ("inline", "error_model", "fastmath", "boundscheck")


def _inlined(fn) -> bool:
    return isinstance(fn, CPUDispatcher) and fn.targetoptions.get("inline") == "always"


def _names(code: types.CodeType) -> set[str]:
    """The global and attribute names a function's code (and its nested code) uses."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def vector_math(fn):
    """``fn``, an inlined numba kernel, with its exp, log, sin, cos, arctan and sqrt
    (``np.*``, ``math.*`` or imported by name) and its builtin min and max of two arguments
    (``_pairwise``), and those of every inlined kernel it calls (directly or
    through a module attribute) computed by ``kernels.vmath``: the same code, rebuilt with
    globals where those names are vmath's. A kernel without such calls is returned as it
    is; so is anything that is not an inlined kernel (a compiled routine, a closure's
    variables, ``x ** p``, other functions of libm): it keeps glibc's scalar math, correct
    but not vectorized."""
    if not _inlined(fn):
        return fn
    key = id(fn)
    if key not in _REBUILT:
        _REBUILT[key] = (fn, fn)                     # while it is being rebuilt
        py = fn.py_func
        names = _names(py.__code__)
        changed = {name: new for name in names if name in py.__globals__
                   for old in (py.__globals__[name],)
                   if (new := _substitute(old, names)) is not old}
        # min and max are builtins: found in no module's globals, named in the code
        changed.update({name: vmath.BUILTINS[name] for name in _pairwise(py, names)})
        if changed:
            namespace = {**py.__globals__, **changed}
            rebuilt = types.FunctionType(py.__code__, namespace, py.__name__, py.__defaults__,
                                         py.__closure__)
            rebuilt.__qualname__, rebuilt.__doc__ = py.__qualname__, py.__doc__
            options = {k: v for k, v in fn.targetoptions.items() if k in _OPTIONS}
            _REBUILT[key] = (fn, numba.njit(**options)(rebuilt))
    return _REBUILT[key][1]


def _pairwise(py, names) -> set[str]:
    """The builtins of ``vmath.BUILTINS`` that ``py`` calls, if its source shows every call
    of them with exactly two positional arguments (vmath's take two; any other call, or a
    source that cannot be read, keeps the builtin)."""

    wanted = {name for name in names & vmath.BUILTINS.keys() if name not in py.__globals__}
    if not wanted:
        return set()
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(py)))
    except (OSError, TypeError, SyntaxError):
        return set()
    nodes = list(ast.walk(tree))
    uses = Counter(n.id for n in nodes if isinstance(n, ast.Name) and n.id in wanted)
    pairs = Counter(n.func.id for n in nodes if isinstance(n, ast.Call)
                    and isinstance(n.func, ast.Name) and n.func.id in wanted
                    and len(n.args) == 2 and not n.keywords
                    and not any(isinstance(a, ast.Starred) for a in n.args))
    # a name used other than as a call of two (passed on, rebound) keeps the builtin
    return {name for name in wanted if uses[name] and pairs[name] == uses[name]}


def _substitute(value, names):
    if isinstance(value, ModuleType):
        if id(value) in vmath.MODULES:
            return vmath.MODULES[id(value)]
        replaced = {name: vector_math(getattr(value, name)) for name in names
                    if _inlined(getattr(value, name, None))}
        replaced = {k: v for k, v in replaced.items() if v is not getattr(value, k)}
        if not replaced:
            return value
        stand_in = ModuleType(value.__name__)
        stand_in.__dict__.update({**vars(value), **replaced})
        return stand_in
    try:
        if value in vmath.SUBSTITUTES:
            return vmath.SUBSTITUTES[value]
    except TypeError:                                # unhashable
        return value
    return vector_math(value)


def target_features() -> set[str]:
    """The CPU features numba compiles for: the host's, or ``NUMBA_CPU_FEATURES`` where it
    is set (for example an AVX2 build on an AVX-512 machine)."""
    import llvmlite.binding as llvm
    from numba.core import config

    text = (config.CPU_FEATURES if config.CPU_FEATURES is not None
            else llvm.get_host_cpu_features().flatten())
    return {f[1:] for f in text.split(",") if f.startswith("+")}


def register_doubles() -> tuple[int, str]:
    """(doubles in one vector register of the CPU numba compiles for, its instruction
    set): 8 with AVX-512, 4 with AVX2, 2 otherwise (``target_features``). The batch
    engine's speed-up over one run at a time is bounded by it
    (benchmarks/bench_montecarlo.py states its target per width)."""
    on = target_features()
    if "avx512f" in on:
        return 8, "AVX-512"
    if "avx2" in on:
        return 4, "AVX2"
    return 2, "SSE2"


@contextlib.contextmanager
def vector_width(doubles: int, interleave: int = 1):
    """Compile inside this block with LLVM's loop vectorizer forced to ``doubles`` lanes
    and, above 1, to ``interleave`` vector iterations at a time (``interleave_for``;
    process-wide while it lasts; numba compiles under a lock). LLVM's own choice on a CPU
    with AVX-512 is 4 (prefer-vector-width=256); 8 runs 1.45x faster there. On a CPU
    without 512-bit vectors LLVM splits the wider vectors in two: still correct."""
    import llvmlite.binding as llvm

    if not doubles:
        yield
        return
    llvm.set_option("", f"-force-vector-width={doubles}")
    if interleave > 1:
        llvm.set_option("", f"-force-vector-interleave={interleave}")
    try:
        with _without_llvm_remarks():
            yield
    finally:
        llvm.set_option("", "-force-vector-width=0")
        llvm.set_option("", "-force-vector-interleave=0")


@contextlib.contextmanager
def _without_llvm_remarks():
    """With a forced width LLVM prints a line 'remark: ... loop not vectorized' on the
    process's stderr (file descriptor 2) for every loop that stays scalar (the scans of the
    rare events, the remainder loops): noise to a user. File descriptor 2 goes to a file
    meanwhile, Python's ``sys.stderr`` (the announcement, a progress display) keeps the
    terminal, and whatever else was written there is passed on afterwards."""
    sys.stderr.flush()
    saved = os.dup(2)
    python_stderr = sys.stderr
    on_fd2 = _fileno(python_stderr) == 2
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        if on_fd2:
            sys.stderr = open(os.dup(saved), "w", encoding=python_stderr.encoding,  # noqa: SIM115
                              errors="backslashreplace", buffering=1)
        try:
            yield
        finally:
            if on_fd2:
                sys.stderr.close()
                sys.stderr = python_stderr
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            rest = [line for line in sink.read().decode(errors="replace").splitlines(True)
                    if not line.startswith("remark: ")]
            if rest:
                sys.stderr.write("".join(rest))
                sys.stderr.flush()


def _fileno(stream) -> int:
    try:
        return stream.fileno()
    except (AttributeError, OSError, ValueError):
        return -1


