"""Worker processes that die with the process that started them.

Layer: foundation (imports nothing of manipctl). Used by ``engine.parallel`` (the workers
that compile engines side by side) and ``studies`` (the study workers).
"""

from __future__ import annotations

import ctypes
import signal
import sys

_PR_SET_PDEATHSIG = 1


def die_with_parent() -> bool:
    """Have the kernel SIGKILL this process when its parent dies, however the parent dies
    (Linux prctl PR_SET_PDEATHSIG); False where the system cannot."""
    if not sys.platform.startswith("linux"):
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
