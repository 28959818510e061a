"""Where manipctl keeps what it builds once and reuses: the generated engine modules and
their compiled code, the content-addressed copies of ``--law`` files, the measured compile
times.

Layer: foundation (imports nothing of manipctl). Used by ``engine`` (its module cache and
compile times) and ``controllers.plugins`` (the copies of law files).
"""

from __future__ import annotations

import os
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
