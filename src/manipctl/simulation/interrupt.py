"""Ctrl-C while a compiled loop runs.

Python handles a signal only between bytecodes, and a compiled loop holds the interpreter
for its whole call: Ctrl-C is seen when the call returns, or never, for a law that loops
for ever. ``interruptible()`` puts two signal handlers of machine code (numba ``cfunc``,
cached on disk) in place while its block runs: SIGINT tells Python at once
(``PyErr_SetInterrupt``: KeyboardInterrupt as soon as the call returns, the usual way out:
``Aborted!``, status 1, nothing written) and arms a one-second alarm; if the call has not
returned by then, the alarm's handler writes ``Aborted!`` and ends the process (status 1:
what Ctrl-C gives elsewhere). Nothing is written by a run before its loop is done, so
nothing is left half-written.

Only in the main thread, where SIGINT raises KeyboardInterrupt (a study's workers ignore it)
and nothing else uses SIGALRM; elsewhere the block runs as it is. Imported when a compiled
loop first runs (the handlers are compiled once, then loaded from numba's cache).

Layer: simulation (imports numpy and numba only). Used by ``simulation.loop``.
"""

from __future__ import annotations

import ctypes
import signal
import sys
import threading
from contextlib import contextmanager

import numpy as np
from numba import cfunc, types

#: how long a compiled call may go on after Ctrl-C before the process ends
GRACE_S = 1


def _make():
    """(libc, the SIGINT handler's address, the SIGALRM handler's), or None where they
    cannot be made (then Ctrl-C waits for the call, as before)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.signal.argtypes = [ctypes.c_int, ctypes.c_void_p]
        libc.signal.restype = ctypes.c_void_p
        libc.alarm.argtypes = [ctypes.c_uint]
        libc.alarm.restype = ctypes.c_uint
        return libc, on_interrupt.address, on_alarm.address
    except Exception:  # noqa: BLE001 - no handler: Ctrl-C waits for the compiled call
        return None


_alarm = types.ExternalFunction("alarm", types.uint32(types.uint32))
_exit_now = types.ExternalFunction("_exit", types.void(types.int32))
_write = types.ExternalFunction("write", types.intp(types.int32, types.voidptr, types.uintp))
_interrupt = types.ExternalFunction("PyErr_SetInterrupt", types.void())
_MESSAGE = np.frombuffer(b"\nAborted!\n", dtype=np.uint8).copy()


@cfunc("void(int32)", cache=True)
def on_interrupt(signum):
    """SIGINT: Python raises KeyboardInterrupt when the call returns; the alarm is set."""
    _interrupt()
    _alarm(GRACE_S)


@cfunc("void(int32)", cache=True)
def on_alarm(signum):
    """SIGALRM, the call still running: ``Aborted!``, and the process ends (status 1)."""
    _write(2, _MESSAGE.ctypes.data, _MESSAGE.size)
    _exit_now(1)


_HANDLERS = _make()


def _wanted() -> bool:
    return (sys.platform.startswith("linux")
            and threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler
            and signal.getsignal(signal.SIGALRM) == signal.SIG_DFL)


@contextmanager
def interruptible():
    """The block (a compiled call) stops on Ctrl-C within ``GRACE_S`` (see the module)."""
    handlers = _HANDLERS if _wanted() else None
    if handlers is None:
        yield
        return
    libc, on_interrupt, on_alarm = handlers
    previous_alarm = libc.signal(signal.SIGALRM, on_alarm)
    previous = libc.signal(signal.SIGINT, on_interrupt)
    try:
        yield
    finally:
        _restore(libc, previous, previous_alarm)


def _restore(libc, previous, previous_alarm) -> None:
    """The alarm cancelled and the handlers put back, all of it even when the Ctrl-C that
    the SIGINT handler passed on to Python raises KeyboardInterrupt in between (raised
    again once they are back)."""
    interrupted = None
    for _ in range(3):                 # Python raises a Ctrl-C once: a second pass ends it
        try:
            libc.alarm(0)
            libc.signal(signal.SIGINT, previous)
            libc.signal(signal.SIGALRM, previous_alarm)
            break
        except KeyboardInterrupt as err:
            interrupted = err
    if interrupted is not None:
        raise interrupted
