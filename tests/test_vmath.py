"""kernels.vmath against glibc (numba's math.* calls libm), in ulps, on the documented ranges;
a perturbed coefficient fails the same check; the lane loop of a kernel vectorizes."""

import math
import re
import types

import numpy as np
import pytest
from numba import njit

from manipctl.kernels import blocks, jit, vmath

N = 200_000
RNG = np.random.default_rng(14)


def _loguniform(lo, hi, size, signed=False):
    x = np.exp(RNG.uniform(np.log(lo), np.log(hi), size))
    return x * RNG.choice([-1.0, 1.0], size) if signed else x


#: (name, the inputs): the law's and the arm's ranges, and wider ones
RANGES = {
    "exp": [RNG.uniform(-60.0, 2.0, N), RNG.uniform(-708.0, 709.0, N)],
    "log": [_loguniform(1e-12, 2.0, N), RNG.uniform(0.0, 2.0, N), _loguniform(1e-300, 1e300, N),
            RNG.uniform(5e-324, 2.2e-308, 1000)],
    "sin": [RNG.uniform(-8.0, 8.0, N), RNG.uniform(-1e5, 1e5, N),
            np.arange(1, 60_000) * (np.pi / 2)],          # next to multiples of pi/2
    "cos": [RNG.uniform(-8.0, 8.0, N), RNG.uniform(-1e5, 1e5, N),
            np.arange(1, 60_000) * (np.pi / 2)],
    "atan": [RNG.uniform(-4.0, 4.0, N), _loguniform(1e-12, 1e14, N, signed=True)],
}
GLIBC = {"exp": 0, "log": 1, "sin": 2, "cos": 3, "atan": 4}
_EDGES = [0.0, -0.0, np.nan, 5e-324, -5e-324, 1e-310, 1e-20, -1e-20]
#: special inputs, where the result must be glibc's exactly (sign of zero included)
SPECIAL = {"exp": [*_EDGES, np.inf, -np.inf, -800.0, 710.0, 1e308, -1e308],
           "log": [*_EDGES, np.inf, -np.inf, -1.0, 1e308, 2.2250738585072014e-308],
           "sin": _EDGES, "cos": _EDGES,
           "atan": [*_EDGES, np.inf, -np.inf, 1e300, -1e300]}


@njit(error_model="numpy", fastmath=set(jit.FASTMATH))
def apply(f, x, out):
    for i in range(x.size):
        out[i] = f(x[i])


@njit
def glibc(which, x, out):
    for i in range(x.size):
        v = x[i]
        if which == 0:
            out[i] = math.exp(v)
        elif which == 1:
            out[i] = math.log(v) if v > 0.0 else (-np.inf if v == 0.0 else np.nan)
        elif which == 2:
            out[i] = math.sin(v)
        elif which == 3:
            out[i] = math.cos(v)
        else:
            out[i] = math.atan(v)


def ulps(a, b):
    """Distance in ulps between doubles (their ordered integer representations); NaN and
    NaN are 0 apart."""
    ia, ib = a.view(np.int64), b.view(np.int64)
    ia = np.where(ia < 0, np.int64(-0x8000000000000000) - ia, ia)
    ib = np.where(ib < 0, np.int64(-0x8000000000000000) - ib, ib)
    d = np.abs(ia - ib)
    return np.where(np.isnan(a) & np.isnan(b), 0, d)


def max_ulps(f, name, x):
    a, b = np.empty_like(x), np.empty_like(x)
    apply(f, x, a)
    glibc(GLIBC[name], x, b)
    return int(ulps(a, b).max())


@pytest.mark.parametrize("name", sorted(RANGES))
def test_within_one_ulp_of_glibc_on_the_documented_ranges(name):
    for x in RANGES[name]:
        assert max_ulps(getattr(vmath, name), name, x) <= 1, (name, x.min(), x.max())


@pytest.mark.parametrize("name", sorted(RANGES))
def test_special_values_are_glibcs(name):
    x = np.array(SPECIAL[name])
    a, b = np.empty_like(x), np.empty_like(x)
    apply(getattr(vmath, name), x, a)
    glibc(GLIBC[name], x, b)
    assert ulps(a, b).max() == 0 and np.array_equal(np.signbit(a), np.signbit(b)), (x, a, b)


def _perturbed(fn, constant: str, factor: float):
    """``fn`` compiled with one of vmath's constants scaled by ``factor``."""
    py = fn.py_func
    namespace = dict(vars(vmath))
    namespace[constant] = namespace[constant] * factor
    namespace.update({k: _rebuilt(v, namespace) for k, v in namespace.items()
                      if k in ("sincos", "exp", "log")})
    return njit(inline="always", error_model="numpy")(
        types.FunctionType(py.__code__, namespace, py.__name__))


def _rebuilt(fn, namespace):
    return njit(inline="always", error_model="numpy")(
        types.FunctionType(fn.py_func.__code__, namespace, fn.py_func.__name__))


@pytest.mark.parametrize("name, constant", [("exp", "E5"), ("exp", "LN2_LO"), ("log", "LG3"),
                                            ("sin", "S3"), ("cos", "C2"), ("atan", "AT4")])
def test_a_perturbed_coefficient_fails_the_check(name, constant):
    f = _perturbed(getattr(vmath, name), constant, 1.0 + 1e-9)
    assert max(max_ulps(f, name, x) for x in RANGES[name]) > 1


def test_power_and_sig_are_the_blocks_formula_within_its_bound():
    """x^p = exp(p log x): within 2^-46 relative of glibc's exp(p log x) for x >= 1e-12
    (an ulp of log x, times p, amplified by exp), and 0 at 0; sig keeps the sign."""
    @njit(error_model="numpy", fastmath=set(jit.FASTMATH))
    def powers(f, x, p, out):
        for i in range(x.size):
            out[i] = f(x[i], p)

    x = np.concatenate([_loguniform(1e-12, 10.0, N), [0.0]])
    for p in (0.95, 1.9):
        a, b = np.empty_like(x), np.empty_like(x)
        powers(vmath.power, x, p, a)
        powers(blocks.power, x, p, b)
        rel = np.abs(a[:-1] - b[:-1]) / b[:-1]
        assert rel.max() <= 2.0 ** -46 and a[-1] == 0.0
        assert np.mean(a == b) > 0.8
    s = np.empty(4)
    powers(vmath.sig, np.array([-0.25, 0.0, 0.25, -0.0]), 0.5, s)
    assert list(s) == [-0.5, 0.0, 0.5, 0.0]


def test_a_lane_loop_of_the_kernels_is_vector_code_without_calls():
    @njit(error_model="numpy", fastmath=set(jit.FASTMATH))
    def lanes(x, out):
        for b in range(x.size):
            s, c = vmath.sincos(x[b])
            out[b] = vmath.exp(vmath.log(abs(s) + 1.0) * c) + vmath.atan(s)

    x = RNG.uniform(-3.0, 3.0, 64)
    out = np.empty_like(x)
    lanes(x, out)
    ref = np.exp(np.log(np.abs(np.sin(x)) + 1.0) * np.cos(x)) + np.arctan(np.sin(x))
    np.testing.assert_allclose(out, ref, rtol=1e-14)
    asm = lanes.inspect_asm(lanes.signatures[0])
    assert re.search(r"\bv?(mul|fmadd\d*|add)pd\b", asm)            # packed doubles
    assert not re.search(r"call\w*\s+\*?(exp|log|sin|cos|atan)\b", asm)


def test_numpy_and_math_stand_ins_are_typed_by_numba():
    """A function written with np.exp / math.log, rebuilt with the stand-in modules as its
    globals, runs vmath's kernels (and everything else of numpy unchanged)."""
    def f(x):
        return np.exp(x) + math.log(x) + np.sqrt(x) + np.pi * np.arctan(x)

    rebuilt = njit(types.FunctionType(f.__code__, {"np": vmath.NUMPY, "math": vmath.MATH}))
    direct = njit(lambda x: vmath.exp(x) + vmath.log(x) + np.sqrt(x) + np.pi * vmath.atan(x))
    for x in (0.3, 1.7, 25.0):
        assert rebuilt(x) == direct(x)
        assert rebuilt(x) == pytest.approx(f(x), rel=1e-15)
    assert vmath.NUMPY.copysign is np.copysign and vmath.NUMPY.exp is vmath.exp


def _same(a, b) -> bool:
    """The same type and value (NaN equal to NaN, and the sign of zero)."""
    return (type(a) is type(b) and (a == b or (a != a and b != b))
            and (not isinstance(a, float) or math.copysign(1.0, a) == math.copysign(1.0, b)))


@njit
def _vmath_sqrt(x):
    return vmath.sqrt(x)


@njit
def _numba_sqrt(x):
    return np.sqrt(x)


@njit
def _vmath_minmax(x, y):
    return vmath.minimum(x, y), vmath.maximum(x, y)


@njit
def _numba_minmax(x, y):
    return min(x, y), max(x, y)


@pytest.mark.parametrize("value", [2.0, np.float32(2.0), np.int64(7), np.int32(7), np.uint64(7),
                                   np.int8(7), np.uint16(7), True, 2.0 + 1.0j, -1.0, 0.0,
                                   -0.0, np.inf, np.nan])
def test_sqrt_is_numbas_own_in_value_and_type(value):
    """vmath.sqrt against numba's np.sqrt (the batch engine substitutes it into laws: a
    different value or type would be a different law); the instruction is used for floats
    and 32/64-bit integers, numba's own for the others (float32 for int8, complex)."""
    assert _same(_vmath_sqrt(value), _numba_sqrt(value)), value


@pytest.mark.parametrize("x, y", [(1.0, 2.0), (2.0, 1.0), (np.nan, 1.0), (1.0, np.nan),
                                  (-0.0, 0.0), (0.0, -0.0), (3, 2.5), (2, 3), (True, 0.5),
                                  (np.float32(1.5), 2.0), (np.int32(4), np.int64(5))])
def test_minimum_and_maximum_are_numbas_own(x, y):
    for a, b in zip(_vmath_minmax(x, y), _numba_minmax(x, y), strict=True):
        assert _same(a, b), (x, y, a, b)
