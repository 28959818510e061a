"""Compiled kernels: the generic numba machinery of manipctl, importing nothing above it.

Nothing here allocates per step or closes over Python objects: a scenario reaches the
kernels as named bundles of arrays (``bundles``: signal tables, packed model and gain
arrays), so the compiled, on-disk-cached loop of a plant kind (``manipctl.engine``) serves
every scenario, arm of that kind, gain set and law (a law reaches it as the address of its
own compiled entry, ``law_abi``). The control laws themselves are units of their own
(``manipctl.controllers``, or a user's file) built from ``blocks``.

Layout
------
jit       the decorators (inlined building block, compiled routine, entry point)
bundles   the named bundles the kernels take, and the law protocol
signals   windowed sinusoids/steps/ramps summed per channel (reference, disturbance, faults)
funnel    prescribed performance functions, eq. (10) of the letter, and their rates
linalg    small dense Cholesky solves
blocks    the building blocks of control laws (sig, powers, switching, computed torque)
step      what a run carries from step to step and the step's formulas (re-synchronisation,
          RK4 update, divergence, events)
loop      the fixed-step RK4 closed loop (continuous or sampled-data control), a template
online    the metrics counted at every step, and the record row they read
law_abi   how the loop calls a law compiled on its own: its bundles as data pointers
policy    one controller sample outside the loop (the engines' ``policy_step``)
vmath     branch-free exp, log, sin, cos, atan that LLVM vectorizes
lanes     lane views: one run of a batch's structure-of-arrays buffers
batch_signals  the time signals of a lock-step batch, lane by lane
batch_loop     the lock-step batch of closed loops, a template
cuda_loop      the per-run loop as one CUDA thread per run (numba-cuda, the ``gpu`` extra)
cuda_math      the scalar numpy functions the kernels use, as device code for numba-cuda

A formula is written once, as a scalar kernel, and called by the single-run loop and the
batch alike (the signal terms in ``signals``, the funnels in ``funnel``, the step in
``step``); where the two differ it is only in the math library (libm's or vmath's), which
the caller applies or passes in.

The plant kinds' compiled dynamics live with the plants (``manipctl.plants.kernels``), which
import the decorators and building blocks here; ``purge_stale_cache`` serves both packages.

Imports: numpy, numba and llvmlite only (``cuda_loop`` and ``cuda_math`` numba-cuda too:
imported only once it is known installed): nothing of manipctl outside this package. Used by
every layer above (plants, controllers, engines, drivers).
"""

import hashlib as _hashlib
from pathlib import Path as _Path


def purge_stale_cache(root: _Path, *inlined: _Path) -> None:
    """Drop numba's cached machine code of the compiled functions in the package folder
    ``root`` when any source in it, or in the folders ``inlined`` whose kernels its
    functions inline, changed (this package's; ``manipctl.plants.kernels``'s, which inlines
    this one's, for the plant kinds).

    Numba keys a cached function on its own file's timestamp, not on the modules it
    inlines; without this guard an edited building block would be ignored. (The engines
    that inline the kernels are keyed by a digest of every source instead.)
    """
    from numba.core import caching, config

    sources = [(folder, path) for folder in (root, *inlined)
               for path in sorted(folder.rglob("*.py"))]
    # numba caches in __pycache__ next to the source, or under $NUMBA_CACHE_DIR in a folder
    # named after the source's folder (its locator's rule)
    folders = [root / "__pycache__"]
    if config.CACHE_DIR:
        sub = caching._CacheLocator.get_suitable_cache_subpath(str(root / "__init__.py"))
        folders.append(_Path(config.CACHE_DIR) / sub)
    # the files' names, sizes and times first (what every process checks, in a few
    # milliseconds); the digest of their content only when those moved
    listing = "\n".join(f"{p.relative_to(f).as_posix()} {p.stat().st_size} "
                         f"{p.stat().st_mtime_ns}" for f, p in sources)
    if all(_read(folder / "kernels.listing") == listing for folder in folders):
        return
    digest = _hashlib.sha256()
    for folder, path in sources:
        digest.update(path.relative_to(folder).as_posix().encode())
        digest.update(path.read_bytes())
    current = digest.hexdigest()
    for folder in folders:
        stamp = folder / "kernels.sha256"
        if _read(stamp) == current:
            _write(folder / "kernels.listing", listing)
            continue
        for cached in [*folder.glob("*.nbi"), *folder.glob("*.nbc")]:
            cached.unlink(missing_ok=True)
        _write(stamp, current)
        _write(folder / "kernels.listing", listing)


def _read(path: _Path) -> str | None:
    try:
        return path.read_text()
    except OSError:
        return None


def _write(path: _Path, text: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    except OSError:
        pass                     # a cache we cannot write: checked by content next time


purge_stale_cache(_Path(__file__).parent)
