"""Branch-free exp, log, sin, cos and arctan that LLVM's loop vectorizer turns into SIMD code.

glibc's math routines are calls (table-driven, branchy), so a loop over the lanes of a batch
that calls them stays scalar; numba on this machine has no SVML to vectorize them. These
kernels are straight-line polynomials with selects instead of branches: inlined into a loop
over lanes (``kernels.batch_loop``) they vectorize (8 doubles per zmm instruction where the
batch entry is compiled for it), and on a single value they are plain scalar code.

Accuracy (tests/test_vmath.py measures it against ``math.*``, that is glibc): exp, log, sin,
cos and atan are within 1 ulp of glibc's result on the documented ranges, and agree with it
bit for bit most of the time. ``power(x, p) = exp(p log x)`` is the formula of
``kernels.blocks.power``: its error is that of its two parts (an ulp of log x times |p| is
amplified by exp: within about 2^-46 relative of glibc's exp(p log x) for x >= 1e-12).

Ranges: exp any x (0 below -708.39, inf above 709.78); log any x (-inf at 0, NaN below, inf
at inf, subnormals scaled); sin/cos |x| <= 1e5 (the arm's angles and the signals' phases;
beyond 2^20 pi/2 the reduction's products are no longer exact); atan any x.

Algorithms: exp reduces by ln 2 (Cody-Waite in two parts; the integer from the 1.5 * 2^52
rounding trick, no float-to-int conversion) and sums Taylor to r^13; log is fdlibm's
(s = f / (2 + f), its Lg1..Lg7), the mantissa split by subtracting the bits of sqrt(1/2);
sin/cos are fdlibm's reduction and kernels, the quadrant applied as factors; atan is
fdlibm's (four reduction intervals, chosen by selects, one division). Fast-math: only
FMA contraction (``jit.FASTMATH``): re-association would break the reductions' exactness.

``minimum``, ``maximum`` and ``sqrt`` are the builtins min and max of two numbers and the
square root as instructions (a compare and a select; LLVM's sqrt, correctly rounded like
libm's): numba compiles min and max as called functions and np.sqrt as libm's call, and a
call keeps a loop over lanes scalar. ``clamp`` is min(max(x, low), high) with them.

``NUMPY`` and ``MATH`` stand in for the modules ``numpy`` and ``math`` (every attribute the
module's own, but exp, log, sin, cos, arctan/atan and sqrt these kernels), ``SUBSTITUTES``
maps the functions themselves and ``BUILTINS`` min and max by name:
``manipctl.engine.vectorize`` rebuilds a law and the kernels it calls with them, so a law
written with ``np.exp`` gains without being edited.
"""

import math as _math
import operator
from types import ModuleType

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .jit import vector_kernel


@intrinsic
def as_int(typingctx, x):
    """The bits of a float64 as an int64 (LLVM ``bitcast``: pure IR, cacheable)."""
    if x != types.float64:
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def as_float(typingctx, i):
    """The float64 whose bits are the int64 ``i``."""
    if i != types.int64:
        return None

    def codegen(context, builder, sig, args):
        return builder.bitcast(args[0], ir.DoubleType())
    return types.float64(types.int64), codegen


# ---------------------------------------------------------------------- instructions
# numba compiles the builtins min and max (any arity) as functions of their own, called with
# an exception status that the caller tests, and np.sqrt as a call of libm's sqrt (which
# may set errno): a call, and the branch on its status, keep a loop over lanes scalar.
# These are the same operations as instructions (a compare and a select, LLVM's sqrt) for
# numbers, and numba's own implementation for anything else. They are intrinsics, typed by
# their arguments' types: an overload inlined at numba's IR level (``inline="always"``)
# was miscompiled in the batch stage (a law's writes through a view were lost).
def _numbers(*args) -> bool:
    return all(isinstance(a, types.Number | types.Boolean) for a in args)


def _numba_own(typingctx, fn, args):
    """Typing and code of numba's own ``fn(*args)`` (what the builtin does elsewhere)."""
    sig = typingctx.resolve_function_type(fn, args, {})
    if sig is None:
        return None
    arity = len(args)
    impl = (lambda a: fn(a)) if arity == 1 else (lambda a, b: fn(a, b))

    def codegen(context, builder, sig, args):
        return context.compile_internal(builder, impl, sig, args)
    return sig, codegen


def _select(typingctx, a, b, op, fn):
    """Typing and code of ``b if op(b, a) else a`` for two numbers, in their common type
    (numba's own min and max: ``numba.cpython.builtins.do_minmax``)."""
    if not _numbers(a, b):
        return _numba_own(typingctx, fn, (a, b))
    common = typingctx.unify_types(a, b)

    def codegen(context, builder, sig, args):
        x, y = (context.cast(builder, v, t, common) for v, t in zip(args, sig.args,
                                                                   strict=True))
        pick = context.get_function(op, types.boolean(common, common))(builder, (y, x))
        return builder.select(pick, y, x)
    return common(a, b), codegen


@intrinsic
def minimum(typingctx, a, b):
    """min(a, b): for numbers b if b < a else a (the first of equals, NaN as Python orders
    it), one compare and a select."""
    return _select(typingctx, a, b, operator.lt, min)


@intrinsic
def maximum(typingctx, a, b):
    """max(a, b): for numbers b if b > a else a."""
    return _select(typingctx, a, b, operator.gt, max)


@intrinsic
def sqrt(typingctx, x):
    """The square root: LLVM's ``llvm.sqrt`` of a number (correctly rounded like libm's, so
    bit for bit the same; NaN below 0), numpy's for anything else."""
    # numpy's own result type where it is that of the instruction: a float keeps its width,
    # an integer of 32 or 64 bits gives float64 (smaller ones, bools and complex numbers
    # are numba's own: float32, complex)
    if not (isinstance(x, types.Float) or isinstance(x, types.Integer) and x.bitwidth >= 32):
        return _numba_own(typingctx, np.sqrt, (x,))
    out = x if isinstance(x, types.Float) else types.float64

    def codegen(context, builder, sig, args):
        value = context.cast(builder, args[0], sig.args[0], out)
        fn = builder.module.declare_intrinsic("llvm.sqrt", [value.type])
        return builder.call(fn, [value])
    return out(x), codegen


@vector_kernel
def clamp(x, low, high):
    """min(max(x, low), high) of numbers, as selects."""
    return minimum(maximum(x, low), high)


# ---------------------------------------------------------------------- exp
MAGIC = 6755399441055744.0          # 1.5 * 2^52: x + MAGIC rounds x to an integer (|x| < 2^51)
LOG2E = 1.4426950408889634
LN2_HI = 6.93147180369123816490e-01  # ln 2 with 32 trailing zero bits (fdlibm): k*LN2_HI exact
LN2_LO = 1.90821492927058770002e-10
EXP_LOW, EXP_HIGH = -708.39, 709.78  # outside: 0 and inf (and 2^k stays representable)

# exp(r) - 1 - r = r^2 (1/2 + r/6 + ...) on |r| <= ln2/2: Taylor to r^13 (truncation
# 0.347^14 / 14! = 4e-18, well below half an ulp)
E2, E3, E4, E5, E6, E7, E8, E9, E10, E11, E12, E13 = (1.0 / _math.factorial(k)
                                                      for k in range(2, 14))


@vector_kernel
def exp(x):
    """e^x, branch-free; 0 below -708.39, inf above 709.78, NaN stays NaN."""
    xc = clamp(x, EXP_LOW, EXP_HIGH)
    t = xc * LOG2E + MAGIC
    kf = t - MAGIC                       # round(x / ln 2)
    k = as_int(t) - as_int(MAGIC)        # the same integer, from the mantissa bits
    r = (xc - kf * LN2_HI) - kf * LN2_LO
    p = E13
    p = p * r + E12
    p = p * r + E11
    p = p * r + E10
    p = p * r + E9
    p = p * r + E8
    p = p * r + E7
    p = p * r + E6
    p = p * r + E5
    p = p * r + E4
    p = p * r + E3
    p = p * r + E2
    er = 1.0 + (r + r * r * p)           # adding 1 last keeps the error relative to e^r
    # 2^k as two factors, so that k down to -1022 - 52 and up to 1024 stay representable
    k1 = k >> 1
    y = er * as_float((k1 + 1023) << 52) * as_float((k - k1 + 1023) << 52)
    y = 0.0 if x < EXP_LOW else y
    y = np.inf if x > EXP_HIGH else y
    return x if x != x else y


# fdlibm's log: log(1 + f) = f - hfsq + s (hfsq + R(s^2)), s = f / (2 + f)
LG1 = 6.666666666666735130e-01
LG2 = 3.999999999940941908e-01
LG3 = 2.857142874366239149e-01
LG4 = 2.222219843214978396e-01
LG5 = 1.818357216161805012e-01
LG6 = 1.531383769920937332e-01
LG7 = 1.479819860511658591e-01
SQRT_HALF_BITS = 0x3FE6A09E667F3BCD   # sqrt(1/2)
TINY = 2.2250738585072014e-308        # the smallest normal double
TWO54 = 18014398509481984.0


@vector_kernel
def log(x):
    """ln x; -inf at 0, NaN below 0, inf at inf; subnormal x are scaled by 2^54 first."""
    sub = x < TINY
    xs = x * TWO54 if sub else x
    ix = as_int(xs)
    # m in [sqrt(1/2), sqrt(2)): subtract the bits of sqrt(1/2) so that the exponent field
    # counts how many times the mantissa exceeds sqrt(1/2)
    d = ix - SQRT_HALF_BITS
    k = (d >> 52) - (54 if sub else 0)
    m = as_float(ix - ((d >> 52) << 52))
    f = m - 1.0
    s = f / (2.0 + f)
    dk = float(k)
    z = s * s
    w = z * z
    t1 = w * (LG2 + w * (LG4 + w * LG6))
    t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)))
    rr = t2 + t1
    hfsq = 0.5 * f * f
    y = dk * LN2_HI - ((hfsq - (s * (hfsq + rr) + dk * LN2_LO)) - f)
    y = -np.inf if x == 0.0 else y
    y = np.nan if x < 0.0 else y
    y = x if x == np.inf else y
    return x if x != x else y


@vector_kernel
def power(x, p):
    """x^p = exp(p log x) for x >= 0 and p > 0; 0 at x = 0 (``kernels.blocks.power``)."""
    return exp(p * log(x)) if x > 0.0 else 0.0


@vector_kernel
def sig(x, p):
    """|x|^p sgn(x) (``kernels.blocks.sig``)."""
    return np.copysign(power(abs(x), p), x) if x != 0.0 else 0.0


# sin/cos: fdlibm's reduction by pi/2 (__ieee754_rem_pio2: pi/2 in 33-bit parts, so that
# n * part is exact for |n| < 2^20; its second and third refinements always taken) to
# y0 + y1, and fdlibm's kernel polynomials on |y0| <= pi/4 with the tail y1
INV_PIO2 = 6.36619772367581382433e-01
PIO2_1 = 1.57079632673412561417e+00
PIO2_2, PIO2_2T = 6.07710050630396597660e-11, 2.02226624879595063154e-21
PIO2_3, PIO2_3T = 2.02226624871116645580e-21, 8.47842766036889956997e-32
S1, S2, S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, \
    -1.98412698298579493134e-04
S4, S5, S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, \
    1.58969099521155010221e-10
C1, C2, C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, \
    2.48015872894767294178e-05
C4, C5, C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, \
    -1.13596475577881948265e-11
SIN_TINY = 2.0 ** -27                 # below: sin x = x (and the sign of -0 is kept)


@vector_kernel
def sincos(x):
    """(sin x, cos x), branch-free, for |x| <= 1e5."""
    t = x * INV_PIO2 + MAGIC
    nf = t - MAGIC
    n = as_int(t) - as_int(MAGIC)
    t = x - nf * PIO2_1                  # exact
    w = nf * PIO2_2
    r = t - w
    w = nf * PIO2_2T - ((t - r) - w)
    t = r
    w = nf * PIO2_3
    r = t - w
    w = nf * PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    z = y0 * y0
    v = z * y0
    ps = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))
    sr = y0 - ((z * (0.5 * y1 - v * ps) - y1) - v * S1)
    pc = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cr = w + (((1.0 - w) - hz) + (z * pc - y0 * y1))
    # quadrant n mod 4: odd n swaps sin and cos; the signs as factors (a chain of
    # if-expressions on the quadrant keeps LLVM from vectorizing)
    odd = (n & 1) != 0
    sign_s = 1.0 - float(n & 2)
    sign_c = 1.0 - float((n + 1) & 2)
    s = sign_s * (cr if odd else sr)
    return (x if abs(x) < SIN_TINY else s), sign_c * (sr if odd else cr)


@vector_kernel
def sin(x):
    return sincos(x)[0]


@vector_kernel
def cos(x):
    """(A sin and a cos of the same x, both inlined, share one reduction after LLVM's CSE.)"""
    return sincos(x)[1]


# fdlibm's atan: |x| reduced to one of five intervals, atan(x) = atan(c) + atan(r) with
# r = (|x| - c) / (1 + c |x|), the interval chosen by selects (one division whatever it is)
ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01,
           9.82793723247329054082e-01, 1.57079632679489655800e+00)
ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17,
           1.39033110312309984516e-17, 6.12323399573676603587e-17)
AT0, AT1, AT2, AT3, AT4, AT5 = (3.33333333333329318027e-01, -1.99999999998764832476e-01,
                                1.42857142725034663711e-01, -1.11111104054623557880e-01,
                                9.09088713343650656196e-02, -7.69187620504482999495e-02)
AT6, AT7, AT8, AT9, AT10 = (6.66107313738753120669e-02, -5.83357013379057348645e-02,
                            4.97687799461593236017e-02, -3.65315727442169155270e-02,
                            1.62858201153657823623e-02)
HI0, HI1, HI2, HI3 = ATAN_HI
LO0, LO1, LO2, LO3 = ATAN_LO


@vector_kernel
def atan(x):
    """arctan x, branch-free (NaN stays NaN, +-pi/2 at +-inf)."""
    a = abs(x)
    # intervals [0, 7/16), [7/16, 11/16), [11/16, 19/16), [19/16, 39/16), [39/16, inf]:
    # r = a, (2a - 1)/(2 + a), (a - 1)/(a + 1), (a - 1.5)/(1 + 1.5 a), -1/a
    i1, i2, i3, i4 = a >= 0.4375, a >= 0.6875, a >= 1.1875, a >= 2.4375
    num = (-1.0 if i4 else a - 1.5) if i3 else ((a - 1.0 if i2 else 2.0 * a - 1.0)
                                                if i1 else a)
    den = (a if i4 else 1.0 + 1.5 * a) if i3 else ((a + 1.0 if i2 else 2.0 + a)
                                                   if i1 else 1.0)
    hi = (HI3 if i4 else HI2) if i3 else ((HI1 if i2 else HI0) if i1 else 0.0)
    lo = (LO3 if i4 else LO2) if i3 else ((LO1 if i2 else LO0) if i1 else 0.0)
    r = num / den
    z = r * r
    w = z * z
    s1 = z * (AT0 + w * (AT2 + w * (AT4 + w * (AT6 + w * (AT8 + w * AT10)))))
    s2 = w * (AT1 + w * (AT3 + w * (AT5 + w * (AT7 + w * AT9))))
    y = hi - ((r * (s1 + s2) - lo) - r)
    return np.copysign(y, x)


def _module_like(module: ModuleType, **replaced) -> ModuleType:
    """A module object with every attribute of ``module`` except ``replaced``'s."""
    out = ModuleType(f"{__name__}.{module.__name__}")
    out.__dict__.update({k: v for k, v in vars(module).items() if not k.startswith("__")})
    out.__dict__.update(replaced)
    return out


#: ``numpy`` with exp, log, sin, cos and arctan from this module
NUMPY = _module_like(np, exp=exp, log=log, sin=sin, cos=cos, arctan=atan, sqrt=sqrt)
#: ``math`` with exp, log, sin, cos and atan from this module
MATH = _module_like(_math, exp=exp, log=log, sin=sin, cos=cos, atan=atan, sqrt=sqrt)
#: the functions themselves (``from numpy import exp``), and the modules
SUBSTITUTES = {np.exp: exp, np.log: log, np.sin: sin, np.cos: cos, np.arctan: atan,
               _math.exp: exp, _math.log: log, _math.sin: sin, _math.cos: cos,
               _math.atan: atan, np.sqrt: sqrt, _math.sqrt: sqrt}
#: the builtins of two arguments, by name (a kernel's code finds them in no module's globals)
BUILTINS = {"min": minimum, "max": maximum}
MODULES = {id(np): NUMPY, id(_math): MATH}
