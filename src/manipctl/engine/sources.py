"""What an engine's machine code depends on, and how a generated module names a function.

``fingerprint(fn)`` digests the source files (else the bytecode) of a function and of
everything it reaches through its globals, with the simple values numba freezes into the
code; ``kernel_sources()`` digests the compiled building blocks (``manipctl.kernels``) and
this package; ``import_line`` is how a generated module imports a law or plant function.
Together they make the cache keys content-based: an edit anywhere names a new module.

Layer: engine (imports ``errors``). Used by ``engine.modules`` and ``engine.generate``.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
from pathlib import Path

from ..errors import ManipctlError

_SIMPLE = (bool, int, float, complex, str, bytes, type(None))


def python_function(fn):
    """The Python function behind a numba dispatcher (or ``fn`` itself)."""
    return getattr(fn, "py_func", fn)


def source_file(fn) -> Path | None:
    """The file that defines ``fn`` (None for a function typed into a session)."""
    try:
        path = inspect.getsourcefile(python_function(fn))
    except TypeError:
        return None
    return Path(path) if path and Path(path).is_file() else None


def _simple(value) -> bool:
    """A value numba freezes into compiled code: a number, a string, or a tuple of them
    (a namedtuple of field rows, for example)."""
    if isinstance(value, tuple):
        return all(_simple(v) for v in value)
    return isinstance(value, _SIMPLE)


def _code_objects(code):
    yield code
    for const in code.co_consts:
        if inspect.iscode(const):
            yield from _code_objects(const)


def _own_file(path: Path | None) -> bool:
    """Source whose edits must recompile: manipctl's and the user's, not the standard
    library's or an installed third-party package's (numba's version is hashed)."""
    if path is None:
        return False
    text = str(path)
    return "site-packages" not in text or "manipctl" in text


def fingerprint(fn) -> bytes:
    """Everything the compiled code of ``fn`` (a function or a module) depends on: the
    source files of the functions and modules it reaches through its globals
    (recursively: a helper in the law's neighbour module counts), else their bytecode, and
    the values of the simple globals numba freezes into the code (a gains layout ``G``, a
    constant)."""
    digest = hashlib.sha256()
    files, extra = reached(fn)
    for path in sorted(files):
        digest.update(path.read_bytes())
    digest.update(extra)
    return digest.digest()


def reached(fn) -> tuple[set[Path], bytes]:
    """(the own source files ``fn`` reaches, the digested bytecode and frozen values): what
    ``fingerprint`` digests."""
    extra = hashlib.sha256()
    files: set[Path] = set()
    seen: set[int] = set()
    stack = [fn]
    while stack:
        item = stack.pop()
        py = python_function(item)
        if id(py) in seen:
            continue
        seen.add(id(py))
        if inspect.ismodule(py):
            path = Path(py.__file__) if getattr(py, "__file__", None) else None
            if _own_file(path):
                files.add(path)
            continue
        if not inspect.isfunction(py):
            continue
        path = source_file(py)
        if path is not None:
            files.add(path)
        for code in _code_objects(py.__code__):
            if path is None:
                extra.update(code.co_code + repr(code.co_consts).encode())
            for name in code.co_names:
                value = py.__globals__.get(name)
                if value is None:
                    continue
                if _simple(value):
                    extra.update(f"{name}={value!r}".encode())
                elif inspect.ismodule(value) or inspect.isfunction(python_function(value)):
                    if inspect.ismodule(value) or _own_file(source_file(value)):
                        stack.append(value)
    return files, extra.digest()


def kernel_source_files() -> list[Path]:
    """The compiled building blocks (``manipctl/kernels``) and the batch engines' math
    rebuilder (``engine/vectorize.py``): what a loop or batch engine's code depends on
    besides its plant kind's own files and its generated source (which is digested itself:
    the rest of this package, the command line around it, never recompiles an engine; nor
    does another kind's file: a new plant kind recompiles no other kind's loop)."""
    root = Path(__file__).parent.parent
    return [Path(__file__).with_name("vectorize.py"), *sorted((root / "kernels").rglob("*.py"))]


@functools.cache
def kernel_sources() -> bytes:
    """A digest of ``kernel_source_files()``."""
    digest = hashlib.sha256()
    for path in kernel_source_files():
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.digest()


def import_line(alias: str, fn) -> str:
    """``from <module> import <fn> as <alias>``, as a generated module imports ``fn``."""
    py = python_function(fn)
    module, name = py.__module__, py.__name__
    if "." in py.__qualname__ or name == "<lambda>":
        raise ManipctlError(f"{module}.{py.__qualname__}: a control law or plant function "
                            "must be a module-level function")
    # a law loaded by --law is in sys.modules under its content-addressed name: every
    # process imports it (a study's workers, from the source the study ships) before it
    # builds this engine
    return f"from {module} import {name} as {alias}"
