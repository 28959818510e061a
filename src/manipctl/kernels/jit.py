"""The decorators of the compiled kernels.

``kernel``: a building block (dynamics, signals, a law: the one decorator of the package's
kernels and of a user's law, ``manipctl.lawkit`` re-exports it). Inlined into its caller at
the numba IR level: the closed loop pays no call overhead for the dozens of small calls per
RK4 stage, and each building block is compiled where it is used.
``routine``: a large building block compiled once as its own function and called, not
inlined (the serial-chain dynamics: inlining them at every call site multiplies the
compile time of every entry point that reaches them).
``template``: a function of the loop template rebound to an engine's laws and plants
(``loop.bind``): inlined like ``kernel`` and never compiled on its own, hence not cached on
its own either (its code is that of ``loop.py``, shared by every engine).
``entry_no_refcount``: the entry point (the closed loop), compiled without numba's
reference counting (NRT): it must not allocate (the caller passes every buffer), and in
exchange the arrays and views that its inlined building blocks pass around cost no atomic
increments and decrements, which otherwise took about half the closed loop's time.
``batch_entry``: the entry point of a lock-step batch engine (``manipctl.simulation.batch``),
compiled so that LLVM vectorizes its loops over lanes (see below); ``batch_routine`` the same for a
law-independent part of it, compiled once for every engine.
``kernel`` (the package's own, see ``kernel``), ``routine``, ``entry_no_refcount`` and
``batch_entry`` are cached on disk (``template`` is not);
``manipctl.kernels`` purges the cached code of the functions in this package when any
kernel source changes, because numba keys a cached function on its own file only (the
engines, which inline everything, are named by a digest of every source instead).

Imports: numba only. Used by every module of ``kernels``, the control laws
(``manipctl.controllers``, ``manipctl.lawkit``), the plant kinds and the engines that
``manipctl.engine`` generates.
"""

import types

from numba import njit
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.core.compiler_machinery import FunctionPass, register_pass

# numpy's error model: a division by zero gives inf or NaN (reported as divergence by the
# loop) instead of raising inside compiled code, and saves a branch per division.
OPTIONS = {"cache": True, "error_model": "numpy"}

_PACKAGE = __name__.split(".")[0]


def kernel(fn):
    """``fn`` as an inlined building block (numpy's error model, like every kernel).

    Cached on disk (where it is compiled on its own: a call from Python) only if it is the
    package's own: numba keys a cached function on its own file, so a user's law cached
    would not see an edit of a helper module it calls (the engines that inline it are keyed
    by everything it reaches instead), and a law defined where there is no file (a string,
    the interpreter's prompt) cannot be cached at all."""
    module = getattr(fn, "__module__", None) or ""
    own = module == _PACKAGE or module.startswith(_PACKAGE + ".")
    return njit(inline="always", error_model=OPTIONS["error_model"], cache=own)(fn)


template = njit(inline="always", error_model="numpy")
#: FMA contraction, and nothing else of fast math (re-association would change the math):
#: the vectorizable math of ``kernels.vmath`` and the batch entry are compiled with it
FASTMATH = frozenset({"contract"})
#: ``kernel`` with FMA contraction: the building blocks of ``kernels.vmath``
vector_kernel = njit(inline="always", error_model="numpy", fastmath=set(FASTMATH))
routine = njit(**OPTIONS)
entry_no_refcount = njit(_nrt=False, **OPTIONS)


# ---------------------------------------------------------------------- the batch entry
# The lock-step batch loop (``kernels.batch_loop``) is vectorized across its lanes by LLVM's
# loop vectorizer, which needs three things numba does not give by default:
# - ``noalias`` on the arrays: numba passes them without it, so LLVM must check at run time
#   that the dozens of lane rows a stage loop reads and writes do not overlap, and past its
#   limit of such checks it leaves the loop scalar. The batch driver allocates every buffer
#   itself (no two arguments share memory), which is what the flag asserts;
# - numpy's error model (a division checked for zero is a branch the loop cannot vectorize)
#   and FMA contraction only (``FASTMATH``; re-association would change the math);
# - no reference counting (``_nrt=False``): the lane views' increments are calls.


@register_pass(mutates_CFG=False, analysis_only=False)
class _SetNoAlias(FunctionPass):
    """Set numba's ``noalias`` flag: every array argument's data is ``noalias`` in LLVM."""

    _name = "manipctl_set_noalias"

    def __init__(self):
        FunctionPass.__init__(self)

    def run_pass(self, state):
        state.flags.noalias = True
        return False


class NoAliasCompiler(CompilerBase):
    """numba's nopython pipeline (its documented ``pipeline_class`` hook) with ``noalias``
    set first."""

    def define_pipelines(self):
        pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
        pm.add_pass_after(_SetNoAlias, pm.passes[0][0])
        pm.finalize()
        return [pm]


#: how a batch entry is compiled (``batch_entry`` adds the disk cache; the test that reads
#: the lane loop's assembly compiles it without, as numba inspects no cached code)
BATCH_OPTIONS = {"_nrt": False, "fastmath": set(FASTMATH), "pipeline_class": NoAliasCompiler,
                 "error_model": "numpy"}
batch_entry = njit(cache=True, **BATCH_OPTIONS)
#: a part of the batch loop that is the same for every law (the time signals, the RK4
#: update): compiled once as its own function and cached, for every batch engine
batch_routine = batch_entry


# ---------------------------------------------------------------------- templates
def rebind(template_globals: dict, functions, names, ops: dict, jit=None,
           **derived) -> types.SimpleNamespace:
    """A template module's ``functions`` rebuilt with ``ops`` (exactly the names ``names``)
    and ``derived`` as their globals, each passed through ``jit`` (a numba decorator; None:
    plain Python); the others of the module's globals stay as they are. A template calls
    its operations by global name, so the rebuilt functions call the engine's own."""
    missing = sorted(set(names) - set(ops))
    extra = sorted(set(ops) - set(names))
    if missing or extra:
        raise TypeError(f"bind: missing {missing}, unknown {extra}")
    namespace = {**template_globals, **ops, **derived}
    for name in functions:
        fn = template_globals[name]
        rebuilt = types.FunctionType(fn.__code__, namespace, fn.__name__, fn.__defaults__,
                                     fn.__closure__)
        rebuilt.__doc__ = fn.__doc__
        namespace[name] = jit(rebuilt) if jit is not None else rebuilt
    return types.SimpleNamespace(**{name: namespace[name] for name in functions})
