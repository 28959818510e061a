"""Atomic output: every file is written to a temporary name and renamed into place, and a
run directory appears only once it is complete."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np


def _json_default(obj):
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def clean_json(obj):
    """NaN and infinities become null, so the JSON is valid and has no NaN."""
    if isinstance(obj, dict):
        return {k: clean_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [clean_json(v) for v in obj]
    if isinstance(obj, float | np.floating) and not np.isfinite(obj):
        return None
    return obj


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary name, fsync, rename), mode 0666 & ~umask."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text(path: Path, text: str) -> Path:
    return write_bytes(path, text.encode())


def write_json(path: Path, obj) -> Path:
    text = json.dumps(clean_json(json.loads(json.dumps(obj, default=_json_default))),
                      indent=2, allow_nan=False)
    return write_text(path, text + "\n")


def write_npz(path: Path, arrays: dict) -> Path:
    """An ``.npz`` archive (readable by ``np.load``), stored uncompressed: float64 time series
    barely compress, and deflating them cost more time than the whole simulation."""
    import io as _io
    import zipfile

    buf = _io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as zf:
        for name, value in arrays.items():
            member = _io.BytesIO()
            np.save(member, np.asarray(value), allow_pickle=False)
            zf.writestr(f"{name}.npy", member.getvalue())
    return write_bytes(path, buf.getvalue())


@contextmanager
def staged_directory(final: Path):
    """Yield a staging directory; on success its files land in ``final`` atomically
    (the directory is renamed when ``final`` does not exist, else file by file)."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-", dir=final.parent))
    try:
        yield stage
        if not final.exists():
            os.replace(stage, final)
            return
        for src in sorted(stage.rglob("*")):
            if src.is_file():
                dst = final / src.relative_to(stage)
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(src, dst)
    finally:
        if stage.exists():
            shutil.rmtree(stage, ignore_errors=True)
