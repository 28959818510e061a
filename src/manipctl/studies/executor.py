"""Running a study's missing runs: serially, on local processes, or on a Dask cluster.

Every finished run is stored the moment its chunk comes back (``Store.add``: one
transaction per run, unique (study, run)), so an interrupted study resumes with only the
runs the store lacks. A worker process that dies is replaced and its chunk retried (up to
``retries`` times; then its runs are stored with status 'failed'). Dask retries tasks
itself (``Client.submit(..., retries=)``) and reschedules the tasks of a lost worker. A
'failed' run is not done: a resumed study runs it again.

Local workers die with the study process however it ends (see ``worker``); an exception in
this process (Ctrl-C, an error storing a run) kills them at once instead of letting them
finish chunks nobody would store. The runs to do are enumerated lazily, so the memory of
the bookkeeping grows with the stored runs, not with the size of the study.

Layer: ``manipctl.studies``, above ``spec``, ``store`` and ``worker``; imports ``extras`` (the
cluster extra), ``io`` and ``errors``. Used by ``study`` and the ``study`` commands.
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import os
import shutil
import signal
import tempfile
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from .. import io
from ..errors import ManipctlError
from . import worker
from .spec import StudySpec
from .store import Store

Progress = Callable[[int, int], None]


def default_jobs() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def chunks(runs: Iterable[int], size: int) -> Iterator[list[int]]:
    it = iter(runs)
    while chunk := list(itertools.islice(it, size)):
        yield chunk


def auto_chunk(n_todo: int, workers: int) -> int:
    """Runs per task: at most 4 (an interruption loses at most 4 runs' work per worker,
    recomputed on resume), fewer when there are few runs to spread over the workers; the
    overhead of a task (about a millisecond) is small against a run either way."""
    return max(1, min(4, n_todo // (16 * max(workers, 1))))


def failed_row(spec: StudySpec, run: int, error: str) -> dict:
    """The row of a run that could not be computed (its worker died, the cluster lost it):
    stored, but not done (``Store.done``), so ``--resume`` runs it again."""
    point, draw, controller = spec.locate(run)
    return {"run": run, "point": point, "draw": draw, "controller": controller,
            "seed": spec.run_seed(draw),
            "params": {}, "status": "failed", "funnel_kept": None, "time_to_failure": None,
            "metrics": None, "error": error, "trajectory": None, "wall_s": None}


def execute(spec: StudySpec, store: Store, *, jobs: int | None = None,
            client=None, chunk: int | None = None, retries: int = 2,
            progress: Progress | None = None) -> dict:
    """Run every run of ``spec`` that ``store`` lacks. ``client``: a dask Client (else
    local: serial for ``jobs == 1``, processes otherwise). Returns counts."""
    total = spec.n_runs
    done = store.done()
    already = len(done)
    n_todo = total - already
    todo = (run for run in range(total) if run not in done)
    jobs = jobs or default_jobs()
    counter = {"done": already, "stored": 0}

    def keep(row, attempts=1):
        if store.add(row, attempts=attempts):
            counter["stored"] += 1
        counter["done"] += 1
        if progress:
            progress(counter["done"], total)

    if progress:
        progress(already, total)
    if n_todo:
        if client is not None:
            _dask(spec, todo, client,
                  chunk or spec.batch or auto_chunk(n_todo, _n_workers(client)),
                  retries, keep)
        elif jobs == 1:
            worker.install(spec.to_json())
            for c in chunks(todo, chunk or spec.batch or 1):
                for row in worker.run_chunk(c):
                    keep(row)
        else:
            _processes(spec, todo, jobs, chunk or spec.batch or auto_chunk(n_todo, jobs),
                       retries, keep)
    return {"total": total, "already": already, "computed": counter["stored"]}


def own_temp_dir() -> None:
    """Make multiprocessing's temporary folder (``/tmp/pymp-*``: the forkserver's socket;
    removed at exit, but left by a SIGKILL) inside one named for this process, which a
    later study removes once this process is gone (``io.remove_stale``), as it removes
    those that killed studies left. A no-op where this process made that folder already."""
    from multiprocessing import util

    root = Path(tempfile.gettempdir())
    io.remove_stale(root)
    try:
        parent = io.temp_directory(root, "mp")
    except OSError:                       # no temporary folder to write: multiprocessing's
        return
    # the socket's path (PARENT/pymp-*/listener-*) must fit AF_UNIX's 108 bytes
    if len(os.fsencode(parent)) + len("/pymp-12345678/listener-12345678") >= 100:
        parent.rmdir()
        return
    saved, tempfile.tempdir = tempfile.tempdir, str(parent)
    try:
        used = Path(util.get_temp_dir())
    finally:
        tempfile.tempdir = saved
    if used.parent == parent:        # after multiprocessing's own removal of its folder
        util.Finalize(None, shutil.rmtree, args=(parent,), kwargs={"ignore_errors": True},
                      exitpriority=-101)
    else:
        parent.rmdir()


def _processes(spec, todo, jobs, size, retries, keep):
    own_temp_dir()
    ctx = mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods()
                         else "spawn")
    if ctx.get_start_method() == "forkserver":
        # the forkserver's PR_SET_PDEATHSIG ties it to the thread that starts it: this
        # one (ProcessPoolExecutor.submit starts the processes), which outlives its pools
        ctx.set_forkserver_preload(["manipctl.studies._preload"])
    fresh = chunks(todo, size)
    retry: deque[list[int]] = deque()
    attempts: dict[int, int] = {}
    spec_json = spec.to_json()
    # the workers read ``lifeline``; only this process holds ``keepalive``, its write end
    lifeline, keepalive = ctx.Pipe(duplex=False)

    def next_chunk():
        return retry.popleft() if retry else next(fresh, None)

    try:
        while True:
            pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx,
                                       initializer=worker.install,
                                       initargs=(spec_json, lifeline))
            inflight: dict = {}
            workers: dict = {}           # every process of this pool (its exit code)
            try:
                while True:
                    while len(inflight) < 2 * jobs and (c := next_chunk()) is not None:
                        inflight[pool.submit(worker.run_chunk, c)] = c
                        workers.update(pool._processes or {})
                    if not inflight:
                        return
                    finished, _ = wait(inflight, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        rows = fut.result()          # BrokenProcessPool when a worker died
                        c = inflight.pop(fut)
                        for row in rows:
                            keep(row, attempts.get(c[0], 0) + 1)
            except BrokenProcessPool:
                pool.shutdown(wait=True, cancel_futures=True)
                killed = killed_by(workers.values())
                for fut, c in inflight.items():
                    if fut.done() and not fut.cancelled() and fut.exception() is None:
                        for row in fut.result():
                            keep(row, attempts.get(c[0], 0) + 1)
                        continue
                    attempts[c[0]] = attempts.get(c[0], 0) + 1
                    if attempts[c[0]] > retries:
                        for run in c:
                            law = spec.locate(run)[2]
                            keep(failed_row(spec, run, f"worker process died "
                                                       f"{attempts[c[0]]} times{killed}, "
                                                       f"running the law '{law}'"),
                                 attempts[c[0]])
                    else:
                        retry.appendleft(c)
            except BaseException:
                _kill_workers(pool)
                raise
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
    finally:
        keepalive.close()
        lifeline.close()


def killed_by(processes) -> str:
    """' (killed by SIGSEGV, ...)': the signals that ended the processes of a broken pool
    (the pool itself ends the others with SIGTERM: named only when no other is seen)."""
    codes = {-p.exitcode for p in processes if p.exitcode is not None and p.exitcode < 0}
    named = sorted(codes - {signal.SIGTERM}) or sorted(codes)
    if not named:
        return ""
    return f" (killed by {', '.join(_signal_name(s) for s in named)})"


def _signal_name(number: int) -> str:
    try:
        sig = signal.Signals(number)
    except ValueError:
        return f"signal {number}"
    description = signal.strsignal(sig) or ""
    return f"{sig.name}: {description.lower()}" if description else sig.name


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's workers now (their chunks are lost: a resumed study computes them).
    ``ProcessPoolExecutor.kill_workers`` exists from Python 3.14; before it, the workers
    are the pool's ``_processes``."""
    if hasattr(pool, "kill_workers"):
        pool.kill_workers()
        return
    for process in list((pool._processes or {}).values()):
        process.kill()


def _n_workers(client) -> int:
    try:
        return max(1, len(client.scheduler_info().get("workers", {})))
    except Exception:  # noqa: BLE001
        return 1


def _dask(spec, todo, client, size, retries, keep):
    import hashlib

    from distributed import as_completed

    text = spec.to_json()
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    spec_future = client.scatter(text, broadcast=True)
    futures = {}
    for c in chunks(todo, size):
        fut = client.submit(worker.run_chunk, c, spec_future, retries=retries, pure=False,
                            key=f"manipctl-{digest}-{c[0]}-{c[-1]}")
        futures[fut] = c
    try:
        for fut in as_completed(list(futures), loop=client.loop):
            c = futures[fut]
            try:
                rows = fut.result()
            except Exception as err:  # noqa: BLE001 - KilledWorker etc.: a stored result
                rows = [failed_row(spec, run, f"dask: {type(err).__name__}: {err}")
                        for run in c]
            for row in rows:
                keep(row)
    finally:
        client.cancel(list(futures))


def connect(address: str, timeout: float = 5.0):
    """A dask Client for ``tcp://HOST:PORT``, or a one-line error."""
    if not isinstance(address, str) or "://" not in address:
        raise ManipctlError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    from ..extras import require

    client_class = require("cluster", "distributed").Client
    try:
        return client_class(address, timeout=timeout, set_as_default=False)
    except Exception as err:  # noqa: BLE001
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ManipctlError(f"--scheduler {address}: cannot reach the scheduler "
                            f"({reason})") from None
