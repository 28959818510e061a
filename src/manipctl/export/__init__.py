"""A compiled law as a C library: ``manipctl export`` and ``export_law``.

    >>> import manipctl
    >>> from manipctl.export import export_law
    >>> scenario = manipctl.load_scenario("paper", ["control.rate_hz=1000"])
    >>> done = export_law(scenario, out="build/ftnhc")   # libmanipctl_ftnhc_ppc.so, .h

The library is ``manipctl.policy(scenario)`` in C: the same compiled code (the kind loop's
``policy_step`` and the law's entry, linked as numba compiled them for the policy; see
``export.native``), with the scenario's gains, nominal model, reference and funnel baked
in, and a handle per controller instance (``export.csource``: create, reset, step, state,
error_index, destroy). Written into a staging folder and renamed into place: nothing
reaches ``out`` unless the library links and its first command equals the policy's.

Limits (the header says them too): the object code is compiled for numba's target CPU (the
host's, or ``NUMBA_CPU_NAME``: "generic" runs on any CPU of the architecture), so the library
runs on machines of the same architecture with that CPU's features;
it needs libm and libc only (``-Wl,-z,defs`` proves it when linking); a handle is one
thread's at a time; a step allocates nothing. A user's law is bounds-checked on the initial
state only (the policy's first call), as ``manipctl.policy`` does.

Layer: export (imports ``simulation``, ``engine``, ``kernels``, ``io``, ``errors``). Used by
``manipctl.cli``.
"""

from __future__ import annotations

import ctypes
import json
import os
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np

from .. import engine
from ..engine.generate import POLICY_ARGS
from ..errors import ConfigError, ManipctlError
from ..io import staged_directory
from ..kernels import policy as kpolicy
from ..kernels import step as kstep
from ..simulation import Policy, prepare
from . import csource, native

#: the policy's arrays (``Policy.step_arguments`` without the period), by name
ARRAYS = tuple(name for name in POLICY_ARGS[3:] if name != "period")
PERIOD = POLICY_ARGS[3:].index("period")
Y, HELD, FLAGS, DS = (ARRAYS.index(name) for name in ("y", "held", "flags", "ds"))


@dataclass(frozen=True)
class Exported:
    """What ``export_law`` wrote: the folder, the header, the library, and the manifest
    (``export.json``: the law, the scenario, the CPU, what was linked)."""

    directory: Path
    header: Path
    library: Path
    manifest: Path
    prefix: str

    def host_command(self, source, exe, cc: list[str] | None = None) -> list[str]:
        """The command that compiles the C host ``source`` into ``exe`` against the
        library (its folder on the include path and, at run time, the loader's)."""
        d = self.directory
        return [*(cc or compiler()), "-std=c99", "-O2", f"-I{d}", str(source), f"-L{d}",
                f"-l{self.prefix}", f"-Wl,-rpath,{d}", "-lm", "-o", str(exe)]


def compiler() -> list[str]:
    """The C compiler: $CC, else ``cc``; a one-line error when there is none."""
    cc = shlex.split(os.environ.get("CC", "") or "cc")
    if not cc or shutil.which(cc[0]) is None:
        raise ConfigError(f"export: no C compiler '{cc[0] if cc else ''}' on PATH (install "
                          "one, e.g. gcc, or set CC)")
    return cc


def refuse_python_law(law, origin: str = "") -> None:
    """A plain Python law has no compiled code to export: one line naming it."""
    if not law.compiled:
        where = f"{origin}: " if origin else ""
        raise ConfigError(f"{where}the law '{law.name}' is a plain Python function; export "
                          "needs a compiled law (decorate it with @kernel from "
                          "manipctl.lawkit)")


def export_law(scenario, controller=None, *, out, rate_hz: float | None = None,
               origin: str = "", on_compile=None, overwrite: bool = False) -> Exported:
    """Write the C library of the scenario's law (or ``controller``) into the folder
    ``out`` (absent or empty; replaced whole with ``overwrite``): ``<prefix>.h``,
    ``lib<prefix>.so`` and ``export.json``. ``origin``: how errors name the law's file."""
    cc = compiler()
    inputs = prepare(scenario, controller)
    law = inputs.controller
    refuse_python_law(law, origin)
    try:
        policy = Policy(scenario, law, rate_hz, inputs=inputs, on_compile=on_compile)
    except ValueError as err:           # the rate: the policy's own one-line reasons
        raise ConfigError(f"export: {err}") from None
    policy.reset()
    args = policy.step_arguments()
    arrays, period = (*args[:PERIOD], *args[PERIOD + 1:]), args[PERIOD]
    n = policy.dof
    eng = engine.for_controller(law, inputs.actual, "policy_step")
    prefix = csource.prefix_of(law.name)
    step = native.native_step(eng.module.policy_step, engine.law_part(law).function, arrays,
                              n, (PERIOD, period), (FLAGS, kpolicy.F_KIND), f"{prefix}_sample",
                              f"the law '{law.name}'")
    layout = native.Layout.of(arrays)
    f0, i0 = layout.blocks(arrays)
    lib = csource.Library(
        prefix=prefix, law=law.name, scenario=scenario.name, dof=n,
        state=tuple((k, int(v.size)) for k, v in policy.state_blocks.items()),
        rate_hz=policy.rate_hz, cpu=step.cpu, triple=step.triple,
        version=version("manipctl"), f_size=layout.f_size, i_size=layout.i_size,
        state_at=layout.offset(Y) + 2 * n, rate_at=layout.offset(DS),
        tau_at=layout.offset(HELD) + kstep.H_APPLIED * n)
    with staged_directory(Path(out), overwrite=overwrite) as stage:
        library = build(stage, lib, step, f0, i0, cc)
        check_first_command(library, lib, policy, inputs.y0[:2 * n])
        (stage / "export.json").write_text(json.dumps(manifest(lib, step), indent=2) + "\n")
    final = Path(out)
    return Exported(final, final / f"{prefix}.h", final / f"lib{prefix}.so",
                    final / "export.json", prefix)


def build(stage: Path, lib: csource.Library, step: native.NativeStep, f0, i0,
          cc: list[str]) -> Path:
    """Write the header and link the library in ``stage`` (its sources in a folder of
    their own there, removed after): ``cc -shared`` with libm only, every symbol defined
    (``-z defs``), the interface alone exported."""
    (stage / f"{lib.prefix}.h").write_text(csource.header(lib))
    work = stage / ".build"
    work.mkdir()
    (work / "sample.o").write_bytes(step.object_code)
    (work / "glue.c").write_text(csource.glue(lib, step.symbol, f0, i0, native.LAW_RAISED))
    (work / "exports.map").write_text(csource.version_script(lib))
    library = stage / f"lib{lib.prefix}.so"
    command = [*cc, "-std=c99", "-O2", "-fPIC", "-shared", f"-I{stage}", "-o", str(library),
               str(work / "glue.c"), str(work / "sample.o"), "-lm", "-Wl,-z,defs",
               f"-Wl,--version-script={work / 'exports.map'}"]
    done = subprocess.run(command, capture_output=True, text=True)
    shutil.rmtree(work)
    if done.returncode != 0:
        first = next((ln for ln in done.stderr.splitlines() if "error" in ln.lower()),
                     done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "")
        raise ManipctlError(f"export: {cc[0]} could not link the library: {first.strip()}")
    return library


def check_first_command(library: Path, lib: csource.Library, policy, y0) -> None:
    """Load the library and compare its command at the initial state with the policy's
    (both at their start): a library that computes something else is never written."""
    n = lib.dof
    so = ctypes.CDLL(str(library))
    p = lib.prefix
    getattr(so, f"{p}_create").restype = ctypes.c_void_p
    getattr(so, f"{p}_step").argtypes = (ctypes.c_void_p, ctypes.c_double,
                                         *[ctypes.POINTER(ctypes.c_double)] * 3)
    getattr(so, f"{p}_destroy").argtypes = (ctypes.c_void_p,)
    handle = getattr(so, f"{p}_create")()
    q, dq, tau = (np.ascontiguousarray(y0[:n]), np.ascontiguousarray(y0[n:]), np.zeros(n))
    ptr = ctypes.POINTER(ctypes.c_double)
    try:
        code = getattr(so, f"{p}_step")(handle, 0.0, q.ctypes.data_as(ptr),
                                        dq.ctypes.data_as(ptr), tau.ctypes.data_as(ptr))
    finally:
        getattr(so, f"{p}_destroy")(handle)
    expected = policy(0.0, q, dq)
    policy.reset()
    if code != 0 or not np.array_equal(tau, expected):
        raise ManipctlError(f"export: the library's first command {tau} (code {code}) is not "
                            f"the policy's {expected}; nothing written")


def manifest(lib: csource.Library, step: native.NativeStep) -> dict:
    """``export.json``: what the library is and what it was built from."""
    return {"law": lib.law, "scenario": lib.scenario, "prefix": lib.prefix,
            "dof": lib.dof, "state": dict(lib.state), "rate_hz": lib.rate_hz,
            "cpu": lib.cpu, "triple": lib.triple, "manipctl": lib.version,
            "needs": list(step.undefined), "compiled_functions": list(step.linked)}


__all__ = ["Exported", "check_first_command", "compiler", "export_law", "refuse_python_law"]
