"""Compiled kernels: every numba function of manipctl lives in this package.

Nothing here allocates per step or closes over Python objects: a scenario reaches the
kernels as plain arrays (signal tables, packed model and gain vectors), so one compiled
and on-disk-cached kernel serves every scenario, plant and controller.

Layout
------
signals   windowed sinusoids/steps/ramps summed per channel (reference, disturbance, faults)
funnel    prescribed performance functions, eq. (10) of the letter
linalg    small dense Cholesky solves
twolink   the two-link arm of Section IV, printed (eq. 26) and Euler-Lagrange forms
chain     serial revolute chains (recursive Newton-Euler / composite rigid body)
plant     dispatch on the plant kind
laws/     one module per control law
control   dispatch on the controller kind
loop      the fixed-step RK4 closed loop (continuous or sampled-data control)
"""

import hashlib as _hashlib
from pathlib import Path as _Path


def _purge_stale_cache() -> None:
    """Drop numba's cached machine code when any kernel source changed.

    Numba keys a cached entry point on its own file's timestamp, not on the modules it
    inlines; without this guard an edited dynamics or law module would be ignored.
    """
    root = _Path(__file__).parent
    digest = _hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    stamp_dir = root / "__pycache__"
    stamp = stamp_dir / "kernels.sha256"
    current = digest.hexdigest()
    try:
        if stamp.read_text() == current:
            return
    except OSError:
        pass
    for cached in list(root.rglob("*.nbi")) + list(root.rglob("*.nbc")):
        cached.unlink(missing_ok=True)
    try:
        stamp_dir.mkdir(exist_ok=True)
        stamp.write_text(current)
    except OSError:
        pass


_purge_stale_cache()
