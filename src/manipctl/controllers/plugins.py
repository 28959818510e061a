"""Laws from outside the package: Python files (``--law FILE.py[:Name]``) and entry points.

A law file is a plain Python module that defines one or more ``manipctl.lawkit.Controller``
records at module level. It is imported under a name derived from its content
(``manipctl_law_<sha256 prefix>``), from a copy of it named by that content, so the same
file imports once per process, an edited file is a new module (and a new engine, compiled
once: ``manipctl.engine``), and a study's workers import exactly what the study started
with. A law file must stand alone: it may import installed packages, not its neighbours.

The catalog (``controllers.catalog``) registers what this module loads; this module
registers nothing itself.

Layer: controllers (imports ``cache``, ``errors``, ``io`` and ``controllers.base``). Used by
``controllers.catalog``, ``engine`` (the laws of a file share an engine) and the studies
(a law file's source shipped to the workers).

Every failure is one ``ConfigError`` line naming the file and the rule: no such file, not a
Python file, does not import (with the file's line), defines no law, defines gains that fail
their own validation, or a name that clashes with a built-in law.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
import traceback
from pathlib import Path

from ..cache import cache_dir, writable_dir
from ..errors import ConfigError, ManipctlError
from ..io import write_bytes
from .base import Controller

#: the file each imported law module was read from (its content-addressed copy aside)
ORIGINS: dict[str, Path] = {}


def _copy_directory() -> Path:
    return writable_dir(cache_dir() / "laws")


def module_from_file(path: str | Path):
    """Import the Python file ``path`` and return the module (once per content)."""
    path = Path(path).expanduser()
    if not path.exists():
        raise ConfigError(f"--law {path}: no such file")
    if not path.is_file():
        raise ConfigError(f"--law {path}: not a file")
    if path.suffix != ".py":
        raise ConfigError(f"--law {path}: expected a Python file (.py)")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(f"--law {path}: cannot be read ({err.strerror})") from None
    return module_from_source(data, path.resolve())


def module_from_source(data: bytes, origin: Path | str):
    """Import a law module from its source text. The text is copied to a file named by its
    content (``cache_dir()/laws``) and imported from there, so that this process, a study's
    workers and a later replay import the same file and share one compiled engine; messages
    name ``origin``, the user's file."""
    origin = Path(origin)
    digest = hashlib.sha256(data).hexdigest()[:16]
    name = f"manipctl_law_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    copy = _copy_directory() / f"{name}.py"
    try:
        if not copy.is_file() or copy.read_bytes() != data:
            write_bytes(copy, data)
    except OSError as err:
        raise ConfigError(f"--law {origin}: cannot copy it into the cache {copy.parent} "
                          f"({err.strerror}); set MANIPCTL_CACHE_DIR") from None
    spec = importlib.util.spec_from_file_location(name, copy)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    ORIGINS[name] = origin
    try:
        spec.loader.exec_module(module)
    except ManipctlError as err:
        sys.modules.pop(name, None)
        raise ConfigError(f"--law {origin}: {err}") from None
    except BaseException as err:
        sys.modules.pop(name, None)
        if isinstance(err, KeyboardInterrupt | SystemExit):
            raise
        sibling = _sibling(err, origin)
        if sibling is not None:
            raise ConfigError(
                f"--law {origin}: imports '{sibling}', a file beside it: a law file must "
                "stand alone (manipctl imports a copy of the file, not its folder); put that "
                "code into the law's file or install it as a package "
                "(docs/own-controller.md)") from None
        raise ConfigError(f"--law {origin}: does not import: {_where(err, copy)}") from None
    return module


def _sibling(err: BaseException, origin: Path) -> str | None:
    """The module a law file failed to import that is a file or package beside it (the
    stand-alone rule broken), else None."""
    if not isinstance(err, ModuleNotFoundError) or not err.name:
        return None
    top = err.name.partition(".")[0]
    folder = origin.resolve().parent
    found = (folder / f"{top}.py").is_file() or (folder / top / "__init__.py").is_file()
    return top if found else None


def origin_of(controller) -> Path | None:
    """The user's file a law was loaded from (None for a law not loaded by ``--law``)."""
    module = getattr(getattr(controller.law, "py_func", controller.law), "__module__", "")
    return ORIGINS.get(module)


def is_installed(controller) -> bool:
    """Whether the law's module is importable by name (an installed package, e.g. an entry
    point), so that a worker process imports it by itself."""
    module = getattr(getattr(controller.law, "py_func", controller.law), "__module__", "")
    if module in ORIGINS or module == "__main__":
        return False
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def source_of(controller) -> bytes | None:
    """The source text of a law loaded by ``--law`` (what a study ships to its workers)."""
    shipped = shipped_with(controller.law)
    return shipped[0] if shipped else None


def shipped_with(fn) -> tuple[bytes, Path] | None:
    """(source text, the user's file) of the ``--law`` module that defines the function
    ``fn`` (what another process imports with ``module_from_source``), else None."""
    module = sys.modules.get(getattr(getattr(fn, "py_func", fn), "__module__", "") or "")
    path = getattr(module, "__file__", None)
    if module is None or module.__name__ not in ORIGINS or not path:
        return None
    return Path(path).read_bytes(), ORIGINS[module.__name__]


def _where(err: BaseException, path: Path) -> str:
    """``Type: message (line N)``, the line being the deepest frame in the user's file."""
    line = getattr(err, "lineno", None) if isinstance(err, SyntaxError) else None
    if line is None:
        for frame in traceback.extract_tb(err.__traceback__):
            if Path(frame.filename) == path:
                line = frame.lineno
    # a SyntaxError's str() names the (content-addressed) copy: its msg alone
    text = err.msg if isinstance(err, SyntaxError) and err.msg else str(err)
    message = text.splitlines()[0] if text else ""
    text = f"{type(err).__name__}: {message}" if message else type(err).__name__
    return text + (f" (line {line})" if line else "")


def laws_in(module) -> dict:
    """The ``Controller`` records a module defines at its top level (whose law is one of its
    own functions: a built-in imported for comparison is not the file's), by attribute."""
    def own(c):
        return getattr(getattr(c.law, "py_func", c.law), "__module__", None) == module.__name__

    return {attr: value for attr, value in vars(module).items()
            if isinstance(value, Controller) and own(value)}


def split_spec(spec: str) -> tuple[str, str | None]:
    """'FILE.py:Name' -> ('FILE.py', 'Name'); 'FILE.py' -> ('FILE.py', None)."""
    head, sep, tail = str(spec).rpartition(":")
    if sep and head.endswith(".py") and tail:
        return head, tail
    return str(spec), None


def check(controller, origin: str) -> None:
    """The law's own default gains validate (a one-line error naming the file)."""
    try:
        controller.make_gains()
    except ConfigError as err:
        raise ConfigError(f"{origin}: law '{controller.name}': its default gains fail their "
                          f"own validation: {err}") from None


def entry_point_laws() -> list:
    """(controller, origin) of every law that installed packages declare in the entry-point
    group ``manipctl.controllers`` (a Controller, or a list or tuple of them)."""
    from importlib.metadata import entry_points

    out = []
    for ep in entry_points(group="manipctl.controllers"):
        origin = f"entry point '{ep.name}' ({ep.value})"
        try:
            value = ep.load()
        except Exception as err:  # noqa: BLE001 - a broken plug-in is one line, not a crash
            raise ConfigError(f"{origin}: does not import: {type(err).__name__}: {err}") from None
        items = value if isinstance(value, list | tuple) else [value]
        for item in items:
            if not isinstance(item, Controller):
                raise ConfigError(f"{origin}: expected a manipctl Controller (got "
                                  f"{type(item).__name__})")
            check(item, origin)
            out.append((item, origin))
    return out
