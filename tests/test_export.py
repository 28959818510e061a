"""``manipctl export``: a compiled law as a C library. A C program compiled here with ``cc``
drives the library along a closed-loop trajectory of the paper scenario (the compiled
sampled loop's, stored to a file) and every command and state equals ``manipctl.policy``'s
to 1e-12; NaN input and leaving the funnel are error codes; bad input is one line, exit 2,
nothing written."""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl import engine
from manipctl.cli import main
from manipctl.errors import ManipctlError
from manipctl.export import Exported, check_first_command, export_law, native
from manipctl.scenario import load
from manipctl.simulation.policy import LeftFunnel

LAWS = Path(__file__).parents[1] / "examples" / "laws"
needs_cc = pytest.mark.skipif(shutil.which("cc") is None,
                              reason="no C compiler 'cc' on PATH: the library is not built")

#: the C host of the tests: reads rows (t, q, dq) from argv[1], writes one row per step to
#: argv[2]: (code, error index, tau, state), then the first row again after a reset
DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "HEADER"
#define N PREFIX_DOF
#define M PREFIX_STATE_SIZE
int main(int argc, char **argv) {
    FILE *in = fopen(argv[1], "rb"), *out = fopen(argv[2], "wb");
    double row[1 + 2 * N], res[2 + N + M + 1], tau[N], first[1 + 2 * N];
    long rows = 0;
    prefix *law = prefix_create();
    if (!in || !out || !law) return 1;
    if (prefix_step(NULL, 0.0, row, row, tau) != PREFIX_NULL_ARGUMENT) return 3;
    if (prefix_step(law, 0.0, NULL, row, tau) != PREFIX_NULL_ARGUMENT) return 3;
    while (fread(row, sizeof(double), 1 + 2 * N, in) == 1 + 2 * N) {
        int k;
        if (rows++ == 0) for (k = 0; k < 1 + 2 * N; k++) first[k] = row[k];
        for (k = 0; k < N; k++) tau[k] = -1.0;     /* untouched on an error */
        res[0] = prefix_step(law, row[0], row + 1, row + 1 + N, tau);
        res[1] = prefix_error_index(law);
        for (k = 0; k < N; k++) res[2 + k] = tau[k];
        prefix_state(law, res + 2 + N);
        fwrite(res, sizeof(double), 2 + N + M, out);
    }
    prefix_reset(law);
    res[0] = prefix_step(law, first[0], first + 1, first + 1 + N, tau);
    res[1] = prefix_error_index(law);
    for (int k = 0; k < N; k++) res[2 + k] = tau[k];
    prefix_state(law, res + 2 + N);
    fwrite(res, sizeof(double), 2 + N + M, out);
    prefix_destroy(law);
    fclose(out);
    return 0;
}
"""


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line(res, match):
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and lines[0].startswith("error: ") and match in lines[0], lines
    return lines[0]


def driver(done, where: Path) -> Path:
    """The C host, compiled with ``cc`` against the library."""
    source = (DRIVER.replace("HEADER", done.header.name).replace("PREFIX", done.prefix.upper())
              .replace("prefix", done.prefix))
    (where / "drive.c").write_text(source)
    exe = where / "drive"
    subprocess.run(done.host_command(where / "drive.c", exe), check=True, capture_output=True)
    return exe


def exported(out: Path, prefix: str) -> Exported:
    """What the command line wrote in ``out``."""
    return Exported(out, out / f"{prefix}.h", out / f"lib{prefix}.so", out / "export.json",
                    prefix)


def drive(done, rows: np.ndarray, where: Path) -> np.ndarray:
    """Every row (t, q, dq) through the library in C: (code, index, tau, state) per row,
    and a last row: the first one again after a reset."""
    exe = driver(done, where)
    (where / "in.bin").write_bytes(np.ascontiguousarray(rows, dtype=np.float64).tobytes())
    subprocess.run([str(exe), str(where / "in.bin"), str(where / "out.bin")], check=True)
    n = done_dims(done)
    return np.fromfile(where / "out.bin").reshape(-1, 2 + n["dof"] + n["state"])


def done_dims(done) -> dict:
    doc = json.loads(done.manifest.read_text())
    return {"dof": doc["dof"], "state": sum(doc["state"].values())}


def trajectory(overrides) -> np.ndarray:
    """The paper scenario's closed loop (the compiled sampled-data loop) at its samples:
    rows (t, q, dq)."""
    s = load("paper", overrides)
    r = manipctl.simulate(s, record_every=1)
    every = round(1.0 / (s.control.rate_hz * s.sim.dt))
    keep = slice(0, r.steps_done + 1, every)
    return np.column_stack([r.t[keep], r.q[keep], r.dq[keep]])


def policy_along(policy, rows):
    """(code, tau, state) of the policy along rows: code 0, or 2 where it left the funnel
    (and stops there, as a host would)."""
    n = policy.dof
    out = []
    for row in rows:
        try:
            tau = policy(row[0], row[1:1 + n], row[1 + n:])
        except LeftFunnel:
            out.append((2, np.full(n, -1.0), policy.state))
            break
        out.append((0, tau, policy.state))
    return out


@pytest.fixture(scope="module")
def paper_1khz(tmp_path_factory):
    s = load("paper", ["control.rate_hz=1000"])
    return export_law(s, out=tmp_path_factory.mktemp("export") / "ftnhc")


@pytest.fixture(scope="module")
def rows_1khz():
    return trajectory(["sim.horizon=3", "control.rate_hz=1000"])


# ---------------------------------------------------------------------- the mathematics
@needs_cc
def test_the_library_gives_the_policys_commands_along_a_closed_loop_run(paper_1khz,
                                                                         rows_1khz, tmp_path):
    """3 s of the paper's closed loop at 1 kHz (through T_s = 1 s and both faults): every
    command and every state of the C library equals the policy's to 1e-12; after a reset
    the first command again."""
    got = drive(paper_1khz, rows_1khz, tmp_path)
    policy = manipctl.policy(load("paper", ["control.rate_hz=1000"]))
    want = policy_along(policy, rows_1khz)
    assert len(want) == len(rows_1khz) == len(got) - 1 >= 3000
    assert np.all(got[:, 0] == 0) and np.all(got[:, 1] == -1)
    tau = np.array([w[1] for w in want])
    state = np.array([w[2] for w in want])
    assert np.abs(got[:-1, 2:4] - tau).max() <= 1e-12
    assert np.abs(got[:-1, 4:] - state).max() <= 1e-12
    assert np.abs(tau).max() > 10 and np.abs(state).max() > 0.1    # a run that does work
    np.testing.assert_array_equal(got[-1], got[0])                 # reset: from the start


@needs_cc
def test_the_comparison_fails_for_a_library_of_another_rate(rows_1khz, tmp_path):
    """The same check against a library baked at 500 Hz: its state advances by 2 ms per
    step, so its commands leave the policy's at 1 kHz."""
    lib = export_law(load("paper", ["control.rate_hz=500"]), out=tmp_path / "lib")
    got = drive(lib, rows_1khz, tmp_path)
    policy = manipctl.policy(load("paper", ["control.rate_hz=1000"]))
    tau = np.array([w[1] for w in policy_along(policy, rows_1khz)])
    assert np.abs(got[:-1, 2:4] - tau).max() > 1e-6


@needs_cc
def test_leaving_the_funnel_is_an_error_code_naming_the_joint_and_changes_nothing(
        paper_1khz, rows_1khz, tmp_path):
    """Joint 2 put 2 rho_2(t) off its reference at the fourth sample: LEFT_FUNNEL with the
    joint (from 0), where the policy raises LeftFunnel for joint 2; tau untouched, the
    state the last good step's, and the steps after it as if it had not been made."""
    rows = rows_1khz[:6].copy()
    policy = manipctl.policy(load("paper", ["control.rate_hz=1000"]))
    qd, rho = policy.reference(rows[3, 0])[0], policy.funnel(rows[3, 0])[0]
    rows[3, 2] = qd[1] + 2 * rho[1]
    got = drive(paper_1khz, rows, tmp_path)
    assert list(got[:6, 0]) == [0, 0, 0, 2, 0, 0] and got[3, 1] == 1
    assert np.all(got[3, 2:4] == -1.0)
    np.testing.assert_array_equal(got[3, 4:], got[2, 4:])
    want = policy_along(policy, rows)
    assert [w[0] for w in want] == [0, 0, 0, 2]
    clean = policy_along(manipctl.policy(load("paper", ["control.rate_hz=1000"])),
                         rows_1khz[[0, 1, 2, 4, 5]])
    np.testing.assert_allclose(got[[0, 1, 2, 4, 5], 2:4], [c[1] for c in clean], rtol=0,
                               atol=1e-12)


@needs_cc
@pytest.mark.parametrize("where, index", [(0, -1), (1, 0), (4, 3)],
                         ids=["t", "q1", "dq2"])
def test_nan_input_is_an_error_code_naming_the_entry_and_changes_nothing(paper_1khz,
                                                                          rows_1khz, tmp_path,
                                                                          where, index):
    rows = rows_1khz[:5].copy()
    rows[2, where] = np.nan
    got = drive(paper_1khz, rows, tmp_path)
    assert list(got[:5, 0]) == [0, 0, 1, 0, 0] and got[2, 1] == index
    assert np.all(got[2, 2:4] == -1.0)
    policy = manipctl.policy(load("paper", ["control.rate_hz=1000"]))
    clean = policy_along(policy, rows_1khz[[0, 1, 3, 4]])      # as if never called
    np.testing.assert_allclose(got[[0, 1, 3, 4], 2:4], [c[1] for c in clean], rtol=0,
                               atol=1e-12)


@needs_cc
def test_a_users_compiled_law_from_its_file(rows_1khz, tmp_path):
    """FILE.py:NAME through the command line: the library equals the policy of that law."""
    out = tmp_path / "pd"
    res = invoke("export", f"{LAWS / 'pd_gravity.py'}:pd-gravity", "--scenario", "paper",
                 "--set", "control.rate_hz=1000", "--out", out)
    assert res.exit_code == 0, res.output
    assert "wrote libmanipctl_pd_gravity.so and manipctl_pd_gravity.h" in res.output
    assert sorted(p.name for p in out.iterdir()) == [
        "export.json", "libmanipctl_pd_gravity.so", "manipctl_pd_gravity.h"]
    done = exported(out, "manipctl_pd_gravity")
    got = drive(done, rows_1khz[:500], tmp_path)
    policy = manipctl.policy(load("paper", ["control.rate_hz=1000",
                                            'control.controller="pd-gravity"']))
    tau = np.array([w[1] for w in policy_along(policy, rows_1khz[:500])])
    assert np.abs(got[:-1, 2:4] - tau).max() <= 1e-12


# ---------------------------------------------------------------------- what is linked
@needs_cc
def test_the_library_is_the_policys_compiled_code_and_needs_only_libc_and_libm(paper_1khz):
    """The object holds the very functions the policy runs (the kind loop's policy_step
    and the law's entry, as numba compiled them: no new specialization); the library calls
    nothing outside libc and libm."""
    s = load("paper", ["control.rate_hz=1000"])
    policy = manipctl.policy(s)
    eng = engine.for_controller(policy.controller, manipctl.simulation.prepare(s).actual,
                                "policy_step")
    step = eng.module.policy_step
    assert len(step.overloads) == 1
    names = {o.fndesc.llvm_func_name for o in step.overloads.values()}
    names |= {o.fndesc.llvm_func_name
              for o in engine.law_part(policy.controller).function.overloads.values()}
    linked = set(json.loads(paper_1khz.manifest.read_text())["compiled_functions"])
    assert names <= linked
    undefined = subprocess.run(["nm", "-D", "-u", str(paper_1khz.library)],
                               capture_output=True, text=True, check=True).stdout.split()
    symbols = {u.split("@")[0] for u in undefined if u not in ("U", "w")}
    assert symbols - {"_ITM_deregisterTMCloneTable", "_ITM_registerTMCloneTable",
                      "__cxa_finalize", "__gmon_start__"} <= {"malloc", "free", *native.C_LIBRARY}
    exported = subprocess.run(["nm", "-D", "--defined-only", str(paper_1khz.library)],
                              capture_output=True, text=True, check=True).stdout
    assert sorted(line.split()[-1] for line in exported.splitlines()) == sorted(
        f"manipctl_ftnhc_ppc_{f}" for f in ("create", "reset", "step", "state",
                                            "error_index", "destroy"))


def test_compiled_code_that_needs_numbas_runtime_or_python_is_refused():
    native.check_undefined(["exp", "sincos", "memcpy"], "the law 'x'")
    with pytest.raises(ManipctlError, match=r"the law 'x''s compiled code calls "
                                            r"NRT_MemInfo_call_dtor, outside the C library"):
        native.check_undefined(["exp", "NRT_MemInfo_call_dtor"], "the law 'x'")


@needs_cc
def test_a_library_that_computes_something_else_is_never_written(paper_1khz):
    """The check at export: the library's first command against the policy's; a policy of
    other gains disagrees."""
    s = load("paper", ["control.rate_hz=1000", "controllers.ftnhc-ppc.k0=4.0"])
    other = manipctl.policy(s)
    y0 = manipctl.simulation.prepare(s).y0
    lib = native_library(paper_1khz)
    with pytest.raises(ManipctlError, match="is not the policy's"):
        check_first_command(paper_1khz.library, lib, other, y0[:4])
    check_first_command(paper_1khz.library, lib, manipctl.policy(
        load("paper", ["control.rate_hz=1000"])), y0[:4])


def native_library(done):
    from manipctl.export import csource

    doc = json.loads(done.manifest.read_text())
    return csource.Library(prefix=doc["prefix"], law=doc["law"], scenario=doc["scenario"],
                           dof=doc["dof"], state=tuple(doc["state"].items()),
                           rate_hz=doc["rate_hz"], cpu=doc["cpu"], triple=doc["triple"],
                           version=doc["manipctl"], f_size=0, i_size=0, state_at=0,
                           rate_at=0, tau_at=0)


def test_arrays_that_share_memory_are_refused_and_the_layout_is_packed():
    a, b, flags = np.zeros((2, 3)), np.zeros(4), np.zeros(2, dtype=np.int64)
    layout = native.Layout.of([a, flags, b])
    assert layout.slots == (("F", 0, (2, 3)), ("I", 0, (2,)), ("F", 6, (4,)))
    assert (layout.f_size, layout.i_size) == (10, 2)
    with pytest.raises(ManipctlError, match="two of the policy's arrays share memory"):
        native.Layout.of([a, b, a[1]])


def test_numbers_are_written_exactly():
    from manipctl.export.csource import literal

    for x in (0.1, -1.5e-300, 5e-324, 1e308, -0.0):
        assert float.fromhex(literal(x)) == x and np.signbit(float.fromhex(literal(x))) == \
            np.signbit(x)
    assert (literal(float("inf")), literal(-float("inf")), literal(float("nan"))) == (
        "INFINITY", "-INFINITY", "NAN")


# ---------------------------------------------------------------------- bad input
def nothing_written(parent: Path, out: Path):
    assert not out.exists()
    assert not [p for p in parent.iterdir() if p.name.startswith(".")]


def test_a_python_law_is_refused_in_one_line(tmp_path):
    out = tmp_path / "x"
    line = one_line(invoke("export", LAWS / "pd_gravity_python.py", "--out", out),
                    "the law 'pd-gravity-python' is a plain Python function; export needs "
                    "a compiled law")
    assert "pd_gravity_python.py" in line
    nothing_written(tmp_path, out)


def test_a_missing_scenario_is_one_line(tmp_path):
    out = tmp_path / "x"
    one_line(invoke("export", "ftnhc-ppc", "--scenario", tmp_path / "nope.toml", "--out",
                    out), "nope.toml")
    nothing_written(tmp_path, out)


@pytest.mark.parametrize("make, match", [
    (lambda tmp: (tmp / "file").write_text("") or tmp / "file" / "out", "is a file"),
    (lambda tmp: (tmp / "full").mkdir() or (tmp / "full" / "a").write_text("")
     or tmp / "full", "the folder is not empty"),
    (lambda tmp: Path("/proc/manipctl-export-test/out"), "cannot write"),
], ids=["under-a-file", "not-empty", "proc"])
def test_an_unwritable_out_is_one_line_before_any_work(tmp_path, make, match):
    out = make(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    one_line(invoke("export", "ftnhc-ppc", "--out", out), match)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_no_c_compiler_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    out = tmp_path / "x"
    one_line(invoke("export", "ftnhc-ppc", "--out", out), "no C compiler")
    nothing_written(tmp_path, out)


@needs_cc
def test_a_compiler_that_fails_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", shutil.which("false"))
    out = tmp_path / "x"
    one_line(invoke("export", "ftnhc-ppc", "--set", "control.rate_hz=1000", "--out", out),
             "could not link the library")
    nothing_written(tmp_path, out)


def test_an_unknown_law_is_one_line(tmp_path):
    one_line(invoke("export", "no-such-law", "--out", tmp_path / "x"), "no-such-law")


def test_a_law_with_state_and_no_rate_is_one_line(tmp_path):
    out = tmp_path / "x"
    one_line(invoke("export", "ftnhc-ppc", "--out", out),
             "rate_hz: the law 'ftnhc-ppc' has state (eta)")
    nothing_written(tmp_path, out)


def test_export_law_refuses_a_python_law_by_name(tmp_path):
    """The Python API's own check (the command line checks before loading the scenario)."""
    from manipctl import controllers
    from manipctl.errors import ConfigError

    controllers.load_laws(str(LAWS / "pd_gravity_python.py"))
    with pytest.raises(ConfigError, match="the law 'pd-gravity-python' is a plain Python "
                                          "function; export needs a compiled law"):
        export_law(load("paper"), "pd-gravity-python", out=tmp_path / "x")
    nothing_written(tmp_path, tmp_path / "x")


@pytest.mark.parametrize("args, match", [
    ((LAWS / "nope.py",), "nope.py: no such file"),
    ((f"{LAWS / 'pd_gravity.py'}:nope",), "pd_gravity.py:nope: no such law in the file"),
    (("ftnhc-ppc", "--rate-hz", "-5"), "--rate-hz: must be a positive number"),
], ids=["no-file", "no-law-in-file", "rate"])
def test_a_bad_law_argument_or_rate_is_one_line(tmp_path, args, match):
    out = tmp_path / "x"
    line = one_line(invoke("export", *args, "--out", out), match)
    assert "--law" not in line
    nothing_written(tmp_path, out)


RAISING = """
from dataclasses import dataclass

from manipctl.lawkit import Controller, Gains, kernel


@dataclass(frozen=True)
class NoGains(Gains):
    pass


@kernel
def late(g, inp, s, out, work):
    if inp.t > 0.0025:
        raise ValueError("too late")
    for i in range(inp.q.size):
        out.tau[i] = -inp.q[i]


LATE = Controller(name="late", law=late, gains=NoGains, title="raises after 2.5 ms")
"""


@needs_cc
def test_an_error_in_the_laws_compiled_code_is_an_error_code(rows_1khz, tmp_path):
    """A law that raises (after 2.5 ms): LAW_ERROR from the step, no crash, tau untouched,
    where the policy raises."""
    law = tmp_path / "late.py"
    law.write_text(RAISING)
    out = tmp_path / "lib"
    res = invoke("export", law, "--set", "control.rate_hz=1000", "--out", out)
    assert res.exit_code == 0, res.output
    done = exported(out, "manipctl_late")
    got = drive(done, rows_1khz[:5], tmp_path)
    assert list(got[:5, 0]) == [0, 0, 0, 3, 3] and np.all(got[3:5, 2:4] == -1.0)
    np.testing.assert_array_equal(got[1, 2:4], -rows_1khz[1, 1:3])
    policy = manipctl.policy(load("paper", ["control.rate_hz=1000",
                                            'control.controller="late"']))
    for row in rows_1khz[:3]:
        policy(row[0], row[1:3], row[3:])
    with pytest.raises(Exception, match="too late"):
        policy(rows_1khz[3, 0], rows_1khz[3, 1:3], rows_1khz[3, 3:])


@needs_cc
@pytest.mark.skipif(shutil.which("objdump") is None, reason="no objdump to read the code")
def test_numbas_cpu_setting_gives_a_library_for_any_x86_64(tmp_path):
    """NUMBA_CPU_NAME=generic (numba's own setting, in a process of its own): the object
    is emitted for the CPU numba compiled for, the generic one, without one AVX
    instruction."""
    import os
    import platform
    import sys

    if platform.machine() != "x86_64":
        pytest.skip("the generic CPU's instructions are checked on x86-64")
    env = {**os.environ, "NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp_path / "nb"),
           "MANIPCTL_CACHE_DIR": str(tmp_path / "mc")}
    out = tmp_path / "lib"
    subprocess.run([sys.executable, "-m", "manipctl", "export", "ftnhc-ppc", "--set",
                    "control.rate_hz=1000", "--out", str(out)], env=env, check=True,
                   capture_output=True)
    assert json.loads((out / "export.json").read_text())["cpu"] == "generic"

    def avx(library):
        code = subprocess.run(["objdump", "-d", str(library)], capture_output=True,
                              text=True, check=True).stdout
        return sum(("ymm" in line or "zmm" in line) for line in code.splitlines())

    assert avx(out / "libmanipctl_ftnhc_ppc.so") == 0
