"""The scalar NumPy functions the kernels use, on a CUDA device: numba-cuda's gaps filled.

numba-cuda (0.30) types ``np.sqrt``, ``np.exp``, ``np.abs``, ``np.isfinite``, ``np.sign``
and ``np.copysign`` of a float inside a kernel but has no device code for them (its table
of ufunc loops lacks them: the compile fails with ``KeyError: <ufunc 'sqrt'>``), and it
lowers ``np.round`` to LLVM's ``llvm.rint``, which NVVM rejects (``ERROR_INVALID_IR``). The
closed loop's kernels use all of them (a law's ``np.sqrt``, the quantizer's ``np.round``),
so ``install`` adds the missing loops, each the ``math`` function numba-cuda already maps to
libdevice (``math.sqrt`` to ``__nv_sqrt``, ``math.exp`` to ``__nv_exp``, ...), and points
``np.round`` at libdevice's ``__nv_rint`` (round half to even, as NumPy's). The functions
keep NumPy's semantics on floats (``np.sign`` of NaN is NaN, of -0.0 is +0.0); nothing of the
kernels' source changes.

Imports: numba-cuda only. Used by ``manipctl.simulation.cuda`` before it compiles a kernel
for a device (not in the simulator, where the kernels run on the CPU).
"""

import math

import numpy as np


def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x if x != x else 0.0    # NaN stays NaN; NumPy's sign of -0.0 is +0.0


#: the ufunc -> (its scalar implementation on floats, number of inputs)
SCALAR = {np.sqrt: (lambda x: math.sqrt(x), 1), np.exp: (lambda x: math.exp(x), 1),
          np.absolute: (lambda x: math.fabs(x), 1),
          np.isfinite: (lambda x: math.isfinite(x), 1), np.sign: (_sign, 1),
          np.copysign: (lambda x, y: math.copysign(x, y), 2)}


def _loop(fn):
    def lower(context, builder, sig, args):
        return context.compile_internal(builder, fn, sig, args)
    return lower


def _rint(tp):
    return "__nv_rint" if tp.bitwidth == 64 else "__nv_rintf"


def install() -> None:
    """Add the missing device loops (float32 and float64; idempotent: loops numba-cuda
    has are kept) and libdevice's rint for ``np.round``."""
    from numba.cuda.np import arraymath
    from numba.cuda.ufuncs import ufunc_db

    db = ufunc_db()
    for ufunc, (fn, nin) in SCALAR.items():
        loops = db.setdefault(ufunc, {})
        for t in ("f", "d"):
            loops.setdefault(t * nin + "->" + ("?" if ufunc is np.isfinite else t), _loop(fn))
    arraymath._np_round_intrinsic = _rint
