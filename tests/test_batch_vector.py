"""The batch engine's stage loop is vector code: its floating-point work is packed (zmm
registers with packed FMA where the CPU has AVX-512, ymm with AVX2), read from the assembly
of the compiled lane loop of the letter's law on the two-link arm.

The stage loop is compiled here without the disk cache (numba inspects no cached code):
about 30 s on the 2-core machine."""

import re

import numba
import numpy as np
import pytest

from manipctl import engine
from manipctl.engine.vectorize import (
    VECTOR_WIDTH,
    register_doubles,
    target_features,
    vector_width,
)
from manipctl.kernels.jit import BATCH_OPTIONS
from manipctl.simulation import batch
from manipctl.simulation.inputs import inputs_for
from manipctl.studies import builders

FEATURES = target_features()
REGISTER = "zmm" if register_doubles()[0] == 8 else "ymm"
DOUBLE_OPS = r"v(?:fn?m(?:add|sub)\d{3}|mul|add|sub|div|max|min)"


#: what a packed stage loop shows (measured with 8 lanes on AVX-512: 165 packed FMAs, 86 %
#: of the function's double arithmetic packed; the scalar build: 0, 0 %)
MIN_FMA, MIN_SHARE = 50, 0.75


def packed_share(asm: str) -> tuple[int, float]:
    """(packed FMAs on the widest registers, share of the double-precision arithmetic that is
    packed) of ``asm``."""
    fma = len(re.findall(rf"vfn?m(?:add|sub)\d{{3}}pd\s+[^\n]*%{REGISTER}", asm))
    packed = len(re.findall(rf"{DOUBLE_OPS}pd\s", asm))
    scalar = len(re.findall(rf"{DOUBLE_OPS}sd\s", asm))
    return fma, packed / max(packed + scalar, 1)


def stage_asm(width: int) -> str:
    """The assembly of the paper batch engine's stage loop compiled with the loop vectorizer
    forced to ``width`` doubles (1: scalar)."""
    spec = builders.montecarlo("paper", ["sim.horizon=0.01"], runs=8, seed=0)
    inputs = [inputs_for(spec.build(k)[0], None) for k in range(8)]
    first = inputs[0]
    eng = engine.batch_engine(first.controller, first.actual.kind, first.actual.dof, False, 8)
    plants, ctrl, _, sched, carry, _, work = batch.Batch(eng, inputs, 20).bundles()
    loop = numba.njit(**BATCH_OPTIONS)(eng.module.stage_lanes.py_func)
    with vector_width(width):
        loop(plants, ctrl, sched, carry, work, np.int64(0), np.int64(0), True)
    return loop.inspect_asm(loop.signatures[0])


needs_simd = pytest.mark.skipif(not {"avx2", "fma"} <= FEATURES,
                                reason="this CPU has no AVX2 with FMA: no packed doubles "
                                       "to look for")


@needs_simd
def test_the_stage_loop_is_packed():
    fma, share = packed_share(stage_asm(VECTOR_WIDTH))
    assert fma >= MIN_FMA, f"{fma} packed FMAs on {REGISTER} in the stage loop"
    assert share >= MIN_SHARE, f"only {share:.0%} of the stage's double arithmetic is packed"


@needs_simd
def test_the_check_fails_on_a_scalar_loop():
    """The same loop with the vectorizer held to one lane: the check above must fail."""
    fma, share = packed_share(stage_asm(1))
    assert not (fma >= MIN_FMA and share >= MIN_SHARE), (fma, share)


def test_the_register_width_follows_the_features_numba_compiles_for(monkeypatch):
    monkeypatch.setattr(numba.core.config, "CPU_FEATURES", "+avx2,+fma,-avx512f")
    assert register_doubles() == (4, "AVX2")
    monkeypatch.setattr(numba.core.config, "CPU_FEATURES", "+avx512f,+avx2")
    assert register_doubles() == (8, "AVX-512")
    monkeypatch.setattr(numba.core.config, "CPU_FEATURES", "+sse2,-avx2")
    assert register_doubles() == (2, "SSE2")
