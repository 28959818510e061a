"""The CUDA kernel (``--device cuda``): its lanes in numba's CUDA simulator against the CPU's
per-run loop and lock-step batch, its compilation for a real GPU (PTX for an H100's sm_90,
assembled by ptxas), and the one-line errors where the extra, the driver or a GPU is missing.

No GPU is needed: the simulator (``NUMBA_ENABLE_CUDASIM=1``, in a subprocess, as numba reads
it once per process) runs the kernel's body as Python threads, the per-run loop inside each
thread; the PTX test compiles the same kernel for the device with NVVM (the ``gpu`` extra),
which needs no GPU either. What neither shows: the kernel's numbers and speed on a GPU
(docs/gpu.md).
"""

import os
import pickle
import shutil
import subprocess
import sys
import types

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl.cli import main
from manipctl.simulation import batch
from manipctl.simulation import cuda as gpu

pytest.importorskip("numba_cuda", reason="the gpu extra (numba-cuda) is not installed")

METRICS = ("max_abs_error", "max_abs_torque", "rms_torque", "control_energy",
           "min_funnel_margin")

# The runs: Monte Carlo draws of the letter's scenario, 0.05 s (500 steps: the simulator runs
# the loop as Python, about a millisecond a step), continuous control (draw 2 with a fault that
# drives it out of the funnel at step 242) and sampled-data control at 2 kHz.
CASES_SOURCE = '''
from manipctl.studies import builders

CASES = [((), 0), ((), 1), (("faults.additive.0.start=0.0",
                               "faults.additive.0.value=[20000.0, 20000.0]"), 2),
         (("control.rate_hz=2000",), 0), (("control.rate_hz=2000",), 1)]


def scenarios():
    out = []
    for extra, draw in CASES:
        spec = builders.montecarlo("paper", ["sim.horizon=0.05"], runs=draw + 1, seed=11)
        sc = spec.build(draw)[0]
        out.append(sc.with_overrides(list(extra)) if extra else sc)
    return out
'''

RUN_SOURCE = CASES_SOURCE + '''
import pickle, sys
from manipctl.simulation import cuda

results = cuda.simulate_many_cuda(scenarios(), record_every=1)
keep = [{"status": r.status, "steps_done": r.steps_done, "loop": r.loop,
         "event": r.event and (r.event["step"], r.event["joint"]), "q": r.q, "tau": r.tau,
         "state": r.state, "metrics": {k: r.metrics[k] for k in METRICS}} for r in results]
with open(sys.argv[1], "wb") as f:
    pickle.dump(keep, f)
'''.replace("METRICS", repr(METRICS))


def cases():
    namespace = {}
    exec(CASES_SOURCE, namespace)
    return namespace["scenarios"]()


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The runs through the CUDA kernel in numba's simulator (a subprocess)."""
    out = tmp_path_factory.mktemp("cudasim") / "lanes.pkl"
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    done = subprocess.run([sys.executable, "-c", RUN_SOURCE, str(out)], env=env,
                          capture_output=True, text=True, timeout=1200)
    assert done.returncode == 0, done.stderr[-3000:]
    with open(out, "rb") as f:
        return pickle.load(f)


def mismatch(lane, ref) -> float:
    """The largest difference of a lane from a CPU result, each quantity relative to the
    bound it is held to (1 or less: within the bound): q within 1e-11 rad, tau within 1e-9
    of its peak, the law's state within 1e-9 relative, each metric within 1e-9 relative
    (the CPU batch's own bounds against ``simulate``, tests/test_batch.py)."""
    worst = np.max(np.abs(lane["q"] - ref.q)) / 1e-11
    worst = max(worst, np.max(np.abs(lane["tau"] - ref.tau)) / (1e-9 * np.max(np.abs(ref.tau))))
    scale = 1e-9 * np.maximum(np.abs(ref.state), 1e-3)
    worst = max(worst, np.max(np.abs(lane["state"] - ref.state) / scale))
    for key in METRICS:
        a, b = np.asarray(lane["metrics"][key], float), np.asarray(ref.metrics[key], float)
        worst = max(worst, np.max(np.abs(a - b) / (1e-9 * np.maximum(np.abs(b), 1e-300))))
    return float(worst)


def test_simulated_lanes_are_the_cpu_runs(simulated):
    """Each lane of the kernel, in the simulator, is ``simulate``'s run bit for bit (the
    simulator runs the per-run loop's own arithmetic on the CPU: any difference is a lane
    reading another run's data or a buffer laid out wrong), with the same status, stop
    step and joint; the funnel-leaving lane stops alone."""
    scenarios = cases()
    statuses = []
    for sc, lane in zip(scenarios, simulated, strict=True):
        ref = manipctl.simulate(sc, record_every=1)
        assert lane["loop"] == "cuda"
        assert (lane["status"], lane["steps_done"]) == (ref.status, ref.steps_done)
        assert lane["event"] == (ref.event and (ref.event["step"], ref.event["joint"]))
        assert np.array_equal(lane["q"], ref.q) and np.array_equal(lane["tau"], ref.tau)
        assert np.array_equal(lane["state"], ref.state)
        for key in METRICS:
            assert lane["metrics"][key] == ref.metrics[key], key
        statuses.append(lane["status"])
    assert statuses == ["ok", "ok", "left_funnel", "ok", "ok"]
    assert simulated[2]["event"] == (242, 1)         # step 242, joint 1


def test_simulated_lanes_agree_with_the_cpu_batch(simulated):
    """Against the CPU's lock-step batch (vmath's exp, log, sin, cos, atan: within an ulp
    of glibc's), each lane within the batch's own bound of ``simulate`` (``mismatch``);
    and the check tells runs apart: a lane against another run's batch lane is far out."""
    scenarios = cases()
    cpu = batch.simulate_many(scenarios, lanes=8, record_every=1)
    for lane, ref in zip(simulated, cpu, strict=True):
        assert lane["status"] == ref.status
        assert mismatch(lane, ref) <= 1.0
    assert mismatch(simulated[0], cpu[1]) > 1e3           # two draws: far apart
    assert mismatch(simulated[3], cpu[4]) > 1e3


def test_study_montecarlo_runs_its_draws_as_cuda_threads(tmp_path):
    """``study montecarlo --device cuda`` in the simulator: the study's stored metrics are
    those of the CPU study (``--batch 1``, one run at a time) to 1e-12 relative, each run
    marked as the kernel's."""
    import json
    import sqlite3

    def study(out, *extra, env=None):
        args = [sys.executable, "-m", "manipctl", "study", "montecarlo", "paper", "--runs",
                "3", "--set", "sim.horizon=0.02", "--out", str(out), "--no-figures", *extra]
        done = subprocess.run(args, env={**os.environ, **(env or {})}, capture_output=True,
                              text=True, timeout=900)
        assert done.returncode == 0, done.stderr[-3000:]
        with sqlite3.connect(out / "results.sqlite") as con:
            return [json.loads(m) for (m,) in con.execute(
                "select metrics from runs order by run")]

    on_gpu = study(tmp_path / "cuda", "--device", "cuda", env={"NUMBA_ENABLE_CUDASIM": "1"})
    on_cpu = study(tmp_path / "cpu", "--batch", "1", "--jobs", "1")
    assert len(on_gpu) == len(on_cpu) == 3
    for a, b in zip(on_gpu, on_cpu, strict=True):
        assert (a["loop"], b["loop"]) == ("cuda", "compiled")
        for key in METRICS:
            x, y = np.asarray(a[key], float), np.asarray(b[key], float)
            assert np.all(np.abs(x - y) <= 1e-12 * np.abs(y)), key


# ---------------------------------------------------------------------- the real target
def _nvvm() -> bool:
    try:
        from numba.cuda.cudadrv import nvvm

        return nvvm.is_available()
    except Exception:  # noqa: BLE001 - any failure to load NVVM: the test skips
        return False


@pytest.mark.skipif(gpu.simulated(), reason="NUMBA_ENABLE_CUDASIM is set: no device compiler")
@pytest.mark.skipif(not _nvvm(), reason="no NVVM (the gpu extra's nvidia-cuda-nvcc-cu12)")
def test_the_kernel_compiles_for_an_h100(monkeypatch):
    """The kernel of the letter's law on the two-link arm, compiled by numba-cuda and NVVM
    to PTX for compute capability 9.0 (H100) and, where ptxas is installed, assembled to
    its machine code: one kernel entry, no unresolved external function (libm's calls are
    libdevice's, linked in), the law's square roots as the device's instruction, and no
    register spills. numba-cuda asks the current device for the compute capability of
    each device function it compiles; with no GPU a stand-in answers 9.0."""
    import numba
    from numba import cuda
    from numba.cuda import dispatcher

    from manipctl.plants.kinds import kind_of
    from manipctl.scenario import load
    from manipctl.simulation import inputs_for
    from manipctl.simulation.loop import loop_arguments

    monkeypatch.setattr(dispatcher, "get_current_device",
                        lambda: types.SimpleNamespace(compute_capability=(9, 0)))
    inputs = inputs_for(load("paper", ["sim.horizon=0.01"]), record_every=20)
    stacked = gpu.stack_runs([loop_arguments(inputs, 0)] * 2)
    kern = gpu.kernel_for(inputs.controller, kind_of(inputs.actual))
    sig = (*(numba.typeof(a) for a in stacked), numba.typeof(np.zeros(2, np.int64)),
           numba.int64, numba.int64)
    ptx, _ = cuda.compile_ptx(kern.py_func, sig, cc=(9, 0))
    assert ".target sm_90" in ptx
    assert ptx.count(".entry ") == 1 and "run_lanes" in ptx
    assert ".extern" not in ptx
    assert "sqrt.rn.f64" in ptx
    assert "cvt.rni.f64.f64" in ptx              # the quantizer's np.round: libdevice's rint
    ptxas = shutil.which("ptxas") or _nvcc_ptxas()
    if ptxas is None:
        return
    path = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"manipctl-cuda-{os.getpid()}.ptx")
    with open(path, "w") as f:
        f.write(ptx)
    done = subprocess.run([ptxas, "-arch=sm_90", "-v", "-o", os.devnull, path],
                          capture_output=True, text=True, timeout=600)
    os.unlink(path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "0 bytes spill stores" in done.stderr


GAPS_SOURCE = """
import sys
import types as pytypes
import numpy as np
from numba import cuda, types
from numba.cuda import dispatcher

# np.round is an overload, compiled as a device function: a stand-in device answers cc 9.0
dispatcher.get_current_device = lambda: pytypes.SimpleNamespace(compute_capability=(9, 0))

def k(a):
    i = cuda.grid(1)
    x = a[i]
    a[i] = (np.sqrt(x) + np.exp(x) + np.abs(x) + np.sign(x) + np.copysign(x, -1.0)
            + np.round(x) + (1.0 if np.isfinite(x) else 0.0))

def compile_it():
    return cuda.compile_ptx(k, (types.float64[::1],), cc=(9, 0))[0]

if sys.argv[1] == "install":
    from manipctl.kernels import cuda_math
    cuda_math.install()
try:
    ptx = compile_it()
except Exception as err:
    print("failed:", type(err).__name__)
else:
    print("compiled:", "sqrt.rn.f64" in ptx, "cvt.rni.f64.f64" in ptx)
"""


@pytest.mark.skipif(gpu.simulated(), reason="NUMBA_ENABLE_CUDASIM is set: no device compiler")
@pytest.mark.skipif(not _nvvm(), reason="no NVVM (the gpu extra's nvidia-cuda-nvcc-cu12)")
def test_cuda_math_fills_numba_cudas_gaps():
    """A kernel with the loop's scalar NumPy functions does not compile with numba-cuda
    alone (no device loop for np.sqrt, ...; np.round as an intrinsic NVVM rejects) and does
    after ``cuda_math.install`` (each in a fresh process: the install is process-wide, and
    numba-cuda keeps what it compiled of np.round before it)."""
    def compiled(mode):
        done = subprocess.run([sys.executable, "-c", GAPS_SOURCE, mode], capture_output=True,
                              text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-3000:]
        return done.stdout.strip().splitlines()[-1]

    assert compiled("alone").startswith("failed:")              # the gap this module fills
    assert compiled("install") == "compiled: True True"


def test_cuda_math_keeps_numpys_semantics():
    """Each device implementation, run on the host, is NumPy's function on floats: NaN,
    infinities and signed zeros included, where Python's math does not raise (``np.round``'s
    replacement, libdevice's rint, runs on a device only)."""
    from manipctl.kernels import cuda_math

    xs = [0.0, -0.0, 1.5, -2.5, 3.0, 1e-300, -1e300, np.inf, -np.inf, np.nan]
    for ufunc, (fn, nin) in cuda_math.SCALAR.items():
        for x in xs:
            args = (x,) if nin == 1 else (x, -1.0)
            with np.errstate(invalid="ignore"):
                want = ufunc(*args)
            try:
                got = fn(*args)
            except (ValueError, OverflowError):   # Python's math raises where libdevice
                continue                          # (and NumPy) give NaN or inf

            assert (np.isnan(want) and np.isnan(got)) or (
                want == got and np.signbit(want) == np.signbit(got)), (ufunc, x, got)


def _nvcc_ptxas():
    try:
        import nvidia.cuda_nvcc as nvcc
    except ImportError:
        return None
    path = os.path.join(next(iter(nvcc.__path__)), "bin", "ptxas")
    return path if os.access(path, os.X_OK) else None


# ---------------------------------------------------------------------- bad input
def _study(tmp_path, *extra):
    out = tmp_path / "mc"
    res = CliRunner().invoke(main, ["study", "montecarlo", "paper", "-n", "4", "--device",
                                    "cuda", "--out", str(out), *extra])
    return res, out


def _one_line(res) -> str:
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    return lines[0]


def test_without_the_extra_the_line_names_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "numba_cuda", None)       # as if not installed
    res, out = _study(tmp_path)
    line = _one_line(res)
    assert "numba-cuda is not installed; --device cuda needs it: pip install" in line
    assert line.endswith("[gpu]'")
    assert not out.exists()


@pytest.mark.skipif(gpu.simulated(), reason="NUMBA_ENABLE_CUDASIM is set")
def test_without_a_gpu_the_line_names_what_is_missing(tmp_path):
    if gpu.unavailable() is None:
        pytest.skip("this machine has a CUDA driver and a GPU")
    res, out = _study(tmp_path)
    line = _one_line(res)
    assert "--device cuda: " in line and ("no CUDA driver" in line or "GPU" in line)
    assert not out.exists()


class _Driver:
    """A stand-in for numba-cuda's driver object."""

    def __init__(self, error=None, count=1):
        self.initialization_error, self.count = error, count

    @property
    def is_available(self):
        return self.initialization_error is None

    def get_device_count(self):
        return self.count


@pytest.mark.skipif(gpu.simulated(), reason="NUMBA_ENABLE_CUDASIM is set")
@pytest.mark.parametrize("driver, expected", [
    (_Driver("CUDA driver library cannot be found.\nEnsure that a compatible NVIDIA driver "
             "is installed"), "--device cuda: no CUDA driver on this machine (libcuda, which "
                              "comes with the NVIDIA driver, was not found)"),
    (_Driver("CUDA_ERROR_NO_DEVICE (100)"),
     "--device cuda: the CUDA driver found no usable GPU (CUDA_ERROR_NO_DEVICE (100))"),
    (_Driver(count=0), "--device cuda: the CUDA driver found no GPU"),
    (_Driver(count=1), None),                     # a driver and a GPU: nothing missing
])
def test_each_missing_piece_has_its_line(driver, expected):
    assert gpu.unavailable(driver=driver) == expected


@pytest.mark.parametrize("extra, match", [
    (("--batch", "8"), "--batch: not with --device cuda"),
    (("--jobs", "2"), "--jobs 2: --device cuda runs in one process"),
    (("--scheduler", "tcp://127.0.0.1:1"), "--scheduler: not with --device cuda"),
])
def test_cpu_only_options_are_refused_in_one_line(tmp_path, extra, match):
    res, out = _study(tmp_path, *extra)
    assert match in _one_line(res)
    assert not out.exists()
