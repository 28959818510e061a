"""Where manipctl keeps what it builds once and reuses: the generated engine modules and
their compiled code, the content-addressed copies of ``--law`` files, the measured compile
times.

A cache that cannot be written (read-only, full, a file in its place) is one warning line
and a temporary folder for this process (``writable_dir``), never an error.

Layer: foundation (imports nothing of manipctl). Used by ``engine`` (its module cache and
compile times) and ``controllers.plugins`` (the copies of law files).
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
import threading
from pathlib import Path


def cache_dir() -> Path:
    """$MANIPCTL_CACHE_DIR, else $NUMBA_CACHE_DIR/manipctl, else $XDG_CACHE_HOME/manipctl
    (~/.cache/manipctl). Unless NUMBA_CACHE_DIR says otherwise, numba's compiled code of
    the engine modules lives beside them."""
    if os.environ.get("MANIPCTL_CACHE_DIR"):
        return Path(os.environ["MANIPCTL_CACHE_DIR"])
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "manipctl"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "manipctl"


_WRITABLE: dict = {}
_LOCK = threading.Lock()


def writable_dir(directory: Path | None = None) -> Path:
    """``directory`` (default ``cache_dir()``), created if need be, when this process can
    write into it; else, with one warning line on stderr (once per folder and process), a
    temporary folder of this process's own, removed when it exits: what it compiles is
    then kept in memory and lost at exit, never an error."""
    directory = Path(directory or cache_dir())
    with _LOCK:
        if directory not in _WRITABLE:
            _WRITABLE[directory] = _checked(directory)
        return _WRITABLE[directory]


def _checked(directory: Path) -> Path:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".probe-"):
            pass
        return directory
    except OSError as err:
        fallback = Path(tempfile.mkdtemp(prefix="manipctl-cache-"))
        atexit.register(shutil.rmtree, fallback, ignore_errors=True)
        print(f"manipctl: warning: cannot write the cache {directory} "
              f"({err.strerror or err}); compiling in memory for this process only (set "
              "MANIPCTL_CACHE_DIR to a writable folder to keep it)", file=sys.stderr,
              flush=True)
        return fallback
