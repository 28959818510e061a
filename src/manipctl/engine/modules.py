"""The one cache of generated engine modules, single-run and batch alike.

``load_module(prefix, family, source, depends, salt)`` writes a generated module into
``cache.cache_dir()`` under a name that digests everything its machine code depends on (the
source, every kernel source, the files of the functions in ``depends``, numba's version),
imports it, and numba caches its compiled code beside it: an edit anywhere is a new module,
compiled once. Modules no process has loaded for a month are pruned.

Layer: engine (imports ``cache``, ``errors``, ``io`` and ``engine.sources``). Used by
``engine.engines``.
"""

from __future__ import annotations

import hashlib
import importlib.util
import re
import sys
import time
from pathlib import Path
from types import ModuleType

import numba

from ..cache import writable_dir
from ..errors import ManipctlError
from ..io import write_bytes
from .sources import fingerprint, kernel_sources

#: bump when the generated sources change shape
GENERATOR_VERSION = 3
#: the file-name prefixes of the generated modules (what ``prune`` looks at)
PREFIXES = ("manipctl_loop", "manipctl_law", "manipctl_batch", "manipctl_engine")
#: an engine module not loaded for this long is removed (with its compiled code)
STALE_AFTER_S = 30 * 24 * 3600


def module_name(prefix: str, family: str, source: str, depends=(), salt: bytes = b"",
                shared: bool = True) -> str:
    """``<prefix>_<family>_<digest>``: the digest of the source, of every kernel source
    (``shared``; a law's entry names what it reaches in ``depends`` instead, so that an
    edit of the loop's template recompiles no law), of the files of the functions and
    modules ``depends`` and of ``salt``."""
    digest = hashlib.sha256()
    digest.update(f"{GENERATOR_VERSION} {numba.__version__}".encode() + salt)
    if shared:
        digest.update(kernel_sources())
    for fn in depends:
        digest.update(fingerprint(fn))
    digest.update(source.encode())          # where it imports each function from, too
    slug = re.sub(r"[^0-9a-zA-Z]+", "_", family).strip("_").lower()
    return f"{prefix}_{slug}_{digest.hexdigest()[:16]}"


def load_module(prefix: str, family: str, source: str, depends=(),
                salt: bytes = b"", shared: bool = True) -> ModuleType:
    """Import the generated module ``source`` from ``cache_dir()`` (``module_name``),
    writing it there first if it is not."""
    name = module_name(prefix, family, source, depends, salt, shared)
    if name in sys.modules:
        return sys.modules[name]
    directory = writable_dir()
    path = directory / f"{name}.py"
    try:
        if not path.is_file() or path.read_text() != source:
            write_bytes(path, source.encode())
        # the module is in use: not stale (see prune). Its own file is never touched:
        # numba keys its cached code on the source file's time stamp
        path.with_suffix(".used").touch()
    except OSError as err:               # the cache filled up since it was checked
        raise ManipctlError(f"{directory}: cannot write the compiled-code cache ({err}); "
                            "set MANIPCTL_CACHE_DIR to a writable folder") from None
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    prune(directory, module)
    return module


def prune(directory: Path, loaded) -> None:
    """Remove the engine modules no process has loaded for ``STALE_AFTER_S`` (each load
    touches its ``.used`` marker), and their compiled code: at most once a day, and never
    one in use, so that two checkouts or versions sharing a cache never recompile each
    other's."""
    stamp = directory / ".pruned"
    now = time.time()
    try:
        if now - stamp.stat().st_mtime < 24 * 3600:
            return
    except OSError:
        pass
    try:
        stamp.touch()
        compiled = getattr(loaded, "run", None) or getattr(loaded, "entry", None)
        cached = {Path(d) for d in (directory / "__pycache__",
                                    getattr(getattr(compiled, "_cache", None), "_cache_path",
                                            None)) if d}
        for old in [p for prefix in PREFIXES for p in directory.glob(f"{prefix}_*.py")]:
            marker = old.with_suffix(".used")
            used = (marker if marker.exists() else old).stat().st_mtime
            if now - used > STALE_AFTER_S:
                old.unlink(missing_ok=True)
                marker.unlink(missing_ok=True)
                for folder in cached:
                    for f in Path(folder).glob(f"{old.stem}.*"):
                        f.unlink(missing_ok=True)
    except OSError:
        pass                # a cache we cannot tidy is still a cache
