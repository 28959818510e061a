"""Atomic output: every file is written to a temporary name and renamed into place, and an
output folder appears only once it is complete, whole: it is never merged into an existing
folder, and replacing one (``overwrite``) swaps the two folders in one step.

Temporary names say who made them: ``.NAME.partial-HOST-PID-XXXXXXXX`` for a folder being
written (or, after a swap, the content it replaced, being deleted) and
``.NAME.tmp-HOST-PID-XXXXXXXX[.ext]`` for a file. A process killed while writing leaves them
behind; ``remove_stale`` deletes those whose owner, on this host, is no longer alive
(``staged_directory`` does so in the folder it writes in).

Layer: foundation, above ``errors``, ``style`` (the figure formats) and ``processes``, below
``records``; imports numpy, and matplotlib only inside ``write_figure``. Used by every module
that writes or reads a file.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import re
import shutil
import socket
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import ManipctlError
from .processes import split

_HOST = re.sub(r"[^A-Za-z0-9.-]", "_", socket.gethostname())[:64] or "host"
#: a temporary name made by ``_temp_prefix`` plus tempfile's 8 random characters
_TEMP_NAME = re.compile(r"\..*\.(?:partial|tmp)-(?P<host>[A-Za-z0-9._-]+)-(?P<pid>\d+)-"
                        r"[a-z0-9_]{8}(?:\..*)?")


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


def _temp_prefix(name: str, kind: str) -> str:
    # the name is cut so that the temporary name stays within the file system's limit
    return f".{name[:64]}.{kind}-{_HOST}-{os.getpid()}-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # another user's process
        return True
    return True


def temp_directory(parent: Path, name: str) -> Path:
    """A new folder in ``parent`` with a temporary name that says who made it (this host
    and process): ``remove_stale`` deletes it once this process is gone."""
    return Path(tempfile.mkdtemp(prefix=_temp_prefix(name, "tmp"), dir=parent))


def exists(path: Path) -> bool:
    """``path.exists()``, False too where the path cannot even be looked up (e.g. a name
    too long): the caller's checks then say why."""
    try:
        return Path(path).exists()
    except OSError:
        return False


def remove_stale(folder: Path) -> list[Path]:
    """Delete the temporary files and folders in ``folder`` left by writers that died
    (made on this host by a process that no longer exists); returns what was deleted."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TEMP_NAME.fullmatch(entry.name)
        if not m or m["host"] != _HOST or _alive(int(m["pid"])):
            continue
        path = Path(entry.path)
        if entry.is_dir(follow_symlinks=False):
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
        removed.append(path)
    return removed


@contextmanager
def staged_file(path: Path, suffix: str = "", mode: int | None = None):
    """Yield a temporary path next to ``path`` (ending in ``suffix``) for the block to write;
    on success it is fsynced, given ``mode`` (default 0666 & ~umask) and renamed onto
    ``path`` (atomic), on error removed. For writers that need a file name (e.g. imageio)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=_temp_prefix(path.name, "tmp"), suffix=suffix,
                                dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask() if mode is None else mode)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary name, fsync, rename), mode 0666 & ~umask."""
    path = Path(path)
    with staged_file(path) as tmp:
        tmp.write_bytes(data)
    return path


#: savefig metadata per format: no creation date, so the same figure gives the same bytes
_NO_DATE = {"png": None, "pdf": {"CreationDate": None}, "svg": {"Date": None}}


def write_figure(path: Path, fig, *, formats=("png",), dpi: float = 150,
                 **savefig) -> list[Path]:
    """Save the matplotlib figure ``fig`` once per format in ``formats`` (png, pdf, svg:
    see ``style.formats``) at ``path`` with that suffix, and close it. Every format is
    rendered before any file is written, each atomically, with no creation date (the same
    figure gives the same bytes). ``dpi`` sets the PNG's resolution (and that of rasters
    inside a PDF or SVG); ``savefig``: e.g. bbox_inches. Returns the paths."""
    import io as _io

    import matplotlib
    import matplotlib.pyplot as plt

    from .style import SAVE_RC

    path = Path(path)
    blobs = {}
    try:
        with matplotlib.rc_context(SAVE_RC):
            for fmt in formats:
                buf = _io.BytesIO()
                fig.savefig(buf, format=fmt, dpi=dpi, metadata=_NO_DATE[fmt], **savefig)
                blobs[path.with_name(f"{path.name}.{fmt}")] = buf.getvalue()
    finally:
        plt.close(fig)
    return [write_bytes(p, data) for p, data in blobs.items()]


def write_figures(figures: dict, *, formats=("png",), dpi: float = 150,
                  **savefig) -> list[Path]:
    """``write_figure`` for every ``{path: fig}`` of ``figures``, on two cores where it can
    (``processes.split``: half of them rendered by a forked copy of this process); every
    figure is closed here. Returns each figure's path in the first format."""
    import matplotlib.pyplot as plt

    items = list(figures.items())
    try:
        split(items, lambda item: write_figure(item[0], item[1], formats=formats, dpi=dpi,
                                               **savefig))
    finally:
        for _, fig in items:
            plt.close(fig)
    return [Path(path).with_name(f"{Path(path).name}.{formats[0]}") for path, _ in items]


def write_png(path: Path, fig, *, dpi: float = 150, **kwargs) -> Path:
    """``write_figure`` for one PNG at ``path`` (which ends in .png)."""
    path = Path(path)
    return write_figure(path.with_suffix(""), fig, formats=("png",), dpi=dpi, **kwargs)[0]


def write_text(path: Path, text: str) -> Path:
    return write_bytes(path, text.encode())


def check_editable(path: Path) -> Path:
    """The file that ``edit_text(path, ...)`` would write (the target of a link), checked
    as an edit in place would be: an existing regular file this process may write. Call
    it before computing what to write; one-line ManipctlError otherwise."""
    target = Path(os.path.realpath(path))
    try:
        st = target.stat()
    except OSError as err:
        raise ManipctlError(f"{path}: cannot edit ({err.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ManipctlError(f"{path}: cannot edit (not a regular file)")
    if not os.access(target, os.W_OK):
        raise ManipctlError(f"{path}: cannot edit (the file is not writable)")
    return target


def edit_text(path: Path, text: str) -> Path:
    """Replace the text of the existing file ``path`` as an edit in place would, but
    atomically: through a symbolic link to its target (the link stays a link), keeping the
    file's mode (and owner where permitted); refused, like an edit, where the file is not
    writable (``check_editable``). (A hard link to the file keeps the old text: the file
    is replaced by rename.) Returns the file written."""
    target = check_editable(path)
    st = target.stat()
    with staged_file(target, mode=stat.S_IMODE(st.st_mode)) as tmp:
        tmp.write_bytes(text.encode())
        with contextlib.suppress(OSError):          # only the owner or root may chown
            os.chown(tmp, st.st_uid, st.st_gid)
    return target


def write_json(path: Path, obj) -> Path:
    text = json.dumps(clean_json(json.loads(json.dumps(obj, default=_json_default))),
                      indent=2, allow_nan=False)
    return write_text(path, text + "\n")


#: zlib level of write_npz: float64 series barely compress past level 1 (0.2 % smaller at
#: level 6 on the paper run's series, for twice the time)
NPZ_LEVEL = 1


def write_npz(path: Path, arrays: dict) -> Path:
    """An ``.npz`` archive (readable by ``np.load``), each array deflated: the values exact
    (as stored), the size what deflate makes of them (float64 series of a simulation keep
    about three quarters of their size; slowly varying or constant ones next to nothing)."""
    import io as _io
    import zipfile

    buf = _io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=NPZ_LEVEL) as zf:
        for name, value in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.save(member, np.asarray(value), allow_pickle=False)
    return write_bytes(path, buf.getvalue())


def read_input(path: Path, where: str, expected: str, error: type[ManipctlError]) -> bytes:
    """The bytes of the input file ``path``, or one line (``error``) that begins with
    ``where`` (how messages name the file) and says why: a folder (not ``expected``, e.g.
    "a URDF file"), missing, unreadable, or a name that cannot be a path."""
    try:
        if path.is_dir():
            raise error(f"{where}: is a folder, not {expected}")
        return path.read_bytes()
    except FileNotFoundError:
        raise error(f"{where}: no such file") from None
    except OSError as err:
        raise error(f"{where}: cannot read it ({err.strerror or err})") from None
    except ValueError:
        raise error(f"{where}: not a usable path (it holds a NUL character)") from None


@contextmanager
def _reading_npz(path: Path):
    """``np.load(path)``, its errors (missing, truncated, damaged, not a zip) one line."""
    import zipfile
    import zlib

    try:
        with np.load(path, allow_pickle=False) as npz:
            yield npz
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise ManipctlError(f"{path}: not a readable time series archive ({err})") from None


def read_npz(path: Path, prefix: str = "") -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` archive ``path`` whose names start with ``prefix`` (the
    prefix taken off), in the archive's order; a one-line ManipctlError for a file that is
    not a readable archive."""
    with _reading_npz(path) as npz:
        return {name[len(prefix):]: npz[name] for name in npz.files if name.startswith(prefix)}


def npz_names(path: Path) -> list[str]:
    """The names of the arrays in the ``.npz`` archive ``path`` (errors as ``read_npz``)."""
    with _reading_npz(path) as npz:
        return list(npz.files)


@contextmanager
def staged_directory(final: Path, *, overwrite: bool = False):
    """Yield a staging folder next to ``final``; on success it becomes ``final`` in one
    rename, with mode 0777 & ~umask. ``final`` may be absent or an empty folder; a folder
    with content is an error (nothing written), or with ``overwrite`` is replaced whole by
    an atomic swap. On error, or if killed, nothing reaches ``final``."""
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(final.parent)
    stage = Path(tempfile.mkdtemp(prefix=_temp_prefix(final.name, "partial"),
                                  dir=final.parent))
    try:
        yield stage
        os.chmod(stage, 0o777 & ~_umask())
        _move_into_place(stage, final, overwrite)
    finally:
        if stage.exists():          # the unfinished folder, or the content it replaced
            shutil.rmtree(stage, ignore_errors=True)


def _move_into_place(stage: Path, final: Path, overwrite: bool) -> None:
    """Rename the complete folder ``stage`` to ``final``; with ``overwrite``, a non-empty
    ``final`` is swapped with it (``stage`` then holds the old content)."""
    while True:
        try:
            os.rename(stage, final)          # final absent, or an empty folder: replaced
            return
        except OSError as err:
            if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise ManipctlError(f"{final}: cannot write ({err.strerror})") from None
        if not overwrite:
            raise ManipctlError(f"{final}: the folder is not empty (another run may have "
                                f"written there meanwhile); nothing written")
        try:
            if _exchange(stage, final):
                return
        except FileNotFoundError:            # final removed meanwhile: rename again
            continue
        except OSError as err:
            raise ManipctlError(f"{final}: cannot replace ({err.strerror})") from None
        # no atomic swap here (not Linux): the old content moves aside, then the new in
        old = Path(tempfile.mkdtemp(prefix=_temp_prefix(final.name, "partial"),
                                    dir=final.parent))
        try:
            os.rename(final, old)
        except FileNotFoundError:
            old.rmdir()
            continue
        try:
            _move_into_place(stage, final, overwrite)
        finally:
            shutil.rmtree(old, ignore_errors=True)
        return


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap the paths ``a`` and ``b`` atomically (Linux renameat2 RENAME_EXCHANGE); False
    where the system or the file system cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError, TypeError):     # no renameat2 in this C library
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))
