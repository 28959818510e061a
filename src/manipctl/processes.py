"""Worker processes that die with the process that started them.

``die_with_parent`` ties a worker's life to its parent's; ``split`` runs a list of tasks in
this process and a forked twin side by side (the figures of a run on two cores).

Layer: foundation (imports nothing of manipctl). Used by ``engine.parallel`` (the workers
that compile engines side by side), ``io`` (the figures) and ``studies`` (the study
workers).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int | None = None) -> bool:
    """Have the kernel SIGKILL this process when its parent dies, however the parent dies
    (Linux prctl PR_SET_PDEATHSIG); False where the system cannot. ``parent``: the pid of
    the process that started this one, when it may have died before this call (a spawned
    worker starts its interpreter first): then this process ends at once."""
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    tied = libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    if parent is not None and os.getppid() != parent:
        os._exit(1)                  # orphaned before the tie: the signal will never come
    return tied


def split(items: list, work) -> None:
    """``work(item)`` for every item: the second half in a forked copy of this process,
    side by side with the first half here, where that is safe and worth it (a system that
    forks, two cores or more, two items or more, and no other thread running, whose locks
    a fork would copy held). The copy dies with this process; whatever it did not finish
    (it failed, or was killed) is done here after it."""
    if (len(items) < 2 or not hasattr(os, "fork") or (os.cpu_count() or 1) < 2
            or threading.active_count() > 1):
        for item in items:
            work(item)
        return
    half = (len(items) + 1) // 2
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:                                        # the copy: its half, then gone
        code = 1
        try:
            die_with_parent()
            for item in items[half:]:
                work(item)
            code = 0
        finally:
            os._exit(code)                              # no atexit, no flush of buffers
    for item in items[:half]:
        work(item)
    _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        for item in items[half:]:
            work(item)
