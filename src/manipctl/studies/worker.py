"""What a worker process runs: chunks of runs of one study (importable by Dask workers
and by process pools; the spec is installed once per process)."""

from __future__ import annotations

import os
import socket

from .spec import StudySpec, run_one

_SPEC: StudySpec | None = None
_SPEC_JSON: str | None = None


def install(spec_json: str, fault: str | None = None) -> None:
    """Process-pool initializer: parse the spec once per worker process (``fault``: the
    parent's MANIPCTL_KILL_WORKER, which a forkserver started earlier would not see)."""
    global _SPEC, _SPEC_JSON
    if fault:
        os.environ["MANIPCTL_KILL_WORKER"] = fault
    else:
        os.environ.pop("MANIPCTL_KILL_WORKER", None)
    if spec_json != _SPEC_JSON:
        _SPEC, _SPEC_JSON = StudySpec.from_json(spec_json), spec_json


def run_chunk(runs: list[int], spec_json: str | None = None) -> list[dict]:
    """Simulate ``runs`` of the installed spec (or of ``spec_json``)."""
    if spec_json is not None:
        install(spec_json)
    if _SPEC is None:
        raise RuntimeError("no study installed in this worker")
    worker = f"{socket.gethostname()}:{os.getpid()}"
    rows = []
    for run in runs:
        _inject_fault(run)
        row = run_one(_SPEC, run)
        row["worker"] = worker
        rows.append(row)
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


def _inject_fault(run: int) -> None:
    """Fault injection for the tests: MANIPCTL_KILL_WORKER="RUN:MARKER" makes the process
    that starts run RUN die once (the marker file records that it did)."""
    spec = os.environ.get("MANIPCTL_KILL_WORKER")
    if not spec:
        return
    target, marker = spec.split(":", 1)
    if int(target) == run and not os.path.exists(marker):
        with open(marker, "w") as fh:
            fh.write(str(os.getpid()))
        os._exit(17)
