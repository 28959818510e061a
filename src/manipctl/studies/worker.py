"""What a worker process runs: chunks of runs of one study (importable by Dask workers
and by process pools; the spec is installed once per process).

A local worker dies with the study process however that process ends (Ctrl-C, SIGTERM,
SIGKILL, a crash): on Linux the kernel kills the pool's forkserver when the study process
dies and each worker when the forkserver dies (``die_with_parent``, PR_SET_PDEATHSIG);
everywhere, a thread of each worker ends it once the study process's end of a pipe is
closed (``install``'s ``lifeline``). The multiprocessing resource tracker exits by itself
once none of them is left.

Layer: ``manipctl.studies``, above ``spec``; imports ``simulation`` and ``scenario``. Used by
``executor`` and ``_preload`` (and, by name, by Dask workers).
"""

from __future__ import annotations

import os
import signal
import socket
import threading

from ..processes import die_with_parent
from .spec import StudySpec, simulate_runs

_SPEC: StudySpec | None = None
_SPEC_JSON: str | None = None

def _watch(lifeline) -> None:
    """End this process when the study process is gone. ``lifeline`` is the read end of a
    pipe whose write end only the study process holds, so reading it ends (EOF) when that
    process has closed it or died, however it died. The thread acts as soon as the
    interpreter is free (not while a compiled run holds it: PR_SET_PDEATHSIG covers that
    on Linux)."""
    def wait():
        try:
            lifeline.recv_bytes()
        except (EOFError, OSError):
            pass
        os._exit(1)

    threading.Thread(target=wait, name="manipctl-lifeline", daemon=True).start()


def install(spec_json: str, lifeline=None) -> None:
    """Process-pool initializer: tie this worker's life to the study process's (``lifeline``,
    see ``_watch``) and parse the spec once per worker process. Ctrl-C, sent to the whole
    process group, is left to the study process, which stops the pool."""
    global _SPEC, _SPEC_JSON
    if lifeline is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        die_with_parent()
        _watch(lifeline)
    if spec_json != _SPEC_JSON:
        _SPEC, _SPEC_JSON = StudySpec.from_json(spec_json), spec_json


def run_chunk(runs: list[int], spec_json: str | None = None) -> list[dict]:
    """Simulate ``runs`` of the installed spec (or of ``spec_json``): one lock-step batch
    where the spec has ``batch``."""
    if spec_json is not None:
        install(spec_json)
    if _SPEC is None:
        raise RuntimeError("no study installed in this worker")
    worker = f"{socket.gethostname()}:{os.getpid()}"
    rows = [row for row, _, _ in simulate_runs(_SPEC, runs)]
    for row in rows:
        row["worker"] = worker
    return rows


def warm_up() -> int:
    """Load the compiled closed loop (numba's on-disk cache) by running a one-step
    simulation; in the forkserver, every worker forked from it starts warm."""
    from ..scenario import load
    from ..simulation import simulate

    try:
        simulate(load("paper", ["sim.horizon=1e-4", "sim.dt=1e-4"]), record_every=1)
    except Exception:  # noqa: BLE001 - a worker without the warm-up still works
        pass
    return os.getpid()
