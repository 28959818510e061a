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
their own validation, reads a nominal term it does not declare (``undeclared_needs``: the
loop computes C0 and G0 only for a law that ``needs`` them), or a name that clashes with a
built-in law.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import inspect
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
    """The law's own default gains validate, and it reads no nominal term it does not
    declare (a one-line error naming the file)."""
    try:
        controller.make_gains()
    except ConfigError as err:
        raise ConfigError(f"{origin}: law '{controller.name}': its default gains fail their "
                          f"own validation: {err}") from None
    check_needs(controller, origin)


@functools.lru_cache(maxsize=256)               # per law (a Controller hashes by identity)
def check_needs(controller, origin: str = "") -> None:
    """A one-line error naming the file, the line and the ``needs`` entry to add, for a law
    that reads a nominal term it does not declare."""
    missing = undeclared_needs(controller)
    if missing:
        line, field = missing[0]
        needs = tuple(dict.fromkeys((*controller.needs, *(NEEDED_BY[f] for _, f in missing))))
        fn = getattr(controller.law, "py_func", controller.law)
        shown = ORIGINS.get(fn.__module__) or inspect.getsourcefile(fn) or origin
        raise ConfigError(f"{shown}:{line}: the law '{controller.name}' "
                          f"{SHOWN.get(field, f'reads inp.{field}')} without declaring it "
                          f"(the loop computes it only for a law that needs it): add "
                          f"needs={needs!r} to its Controller")


#: the law inputs the loop computes (or sizes) only on request (``Controller.needs``):
#: C0, G0, and the regressor buffer ``work.y`` (n x 0 for a law without the need, so that a
#: regressor written there would run past it), which a call of ``regressor`` also needs
NEEDED_BY = {"C0": "coriolis", "G0": "gravity", "y": "regressor", "regressor()": "regressor"}
#: how the message names a read that is not ``inp.<field>``
SHOWN = {"y": "uses work.y (the regressor buffer)", "regressor()": "calls regressor"}
#: their places in ``LawInput`` (``inp[10]`` reads C0)
_FIELD_AT = {10: "C0", 11: "G0"}


def undeclared_needs(controller) -> list[tuple[int, str]]:
    """(line, field) of each read of ``inp.C0`` / ``inp.G0`` the law's ``needs`` does not
    cover, in its function and in the functions of its module it calls (by name,
    transitively), as ``x.C0``, ``getattr(x, "C0")`` or ``inp[10]`` (``x`` any local name or
    expression: a module's own global, e.g. a gains layout with a field G0, is not the law's
    input). A law whose source cannot be read (typed in a console) is not checked."""
    fn = getattr(controller.law, "py_func", controller.law)
    module = sys.modules.get(getattr(fn, "__module__", "") or "")
    try:
        tree = ast.parse(inspect.getsource(module))
    except (OSError, TypeError, SyntaxError):
        return []
    functions = {node.name: node for node in ast.walk(tree)
                 if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)}
    globals_ = _module_names(tree)
    declared = {f for f, need in NEEDED_BY.items() if need in controller.needs}
    found, seen, todo = [], set(), [fn.__name__]
    while todo:
        name = todo.pop()
        if name in seen or name not in functions:
            continue
        seen.add(name)
        node = functions[name]
        params = [a.arg for a in node.args.posonlyargs + node.args.args]
        local = set(params) | {n.id for n in ast.walk(node)
                               if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        inp = params[1] if name == fn.__name__ and len(params) > 1 else None
        for sub in ast.walk(node):
            field = _read_field(sub, inp, globals_ - local)
            if field and field not in declared:
                found.append((sub.lineno, field))
            if isinstance(sub, ast.Call) and isinstance(sub.func, ast.Name):
                todo.append(sub.func.id)
    return sorted(found)


def _module_names(tree: ast.Module) -> set[str]:
    """The names a module binds at its top level (assignments, imports, defs, classes)."""
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Assign | ast.AnnAssign | ast.AugAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names |= {n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)}
        elif isinstance(node, ast.Import | ast.ImportFrom):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(node.name)
    return names


def _read_field(node, inp: str | None, module_globals: set[str]) -> str | None:
    if isinstance(node, ast.Call) and "regressor" in (getattr(node.func, "id", None),
                                                      getattr(node.func, "attr", None)):
        return "regressor()"
    if isinstance(node, ast.Attribute) and node.attr in NEEDED_BY:
        base = node.value
        if isinstance(base, ast.Name) and base.id in module_globals:
            return None                   # e.g. G.G0, a gain named G0 in the layout G
        return node.attr
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == "getattr" and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant) and node.args[1].value in NEEDED_BY):
        return node.args[1].value
    if (isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name)
            and node.value.id == inp and isinstance(node.slice, ast.Constant)
            and node.slice.value in _FIELD_AT):
        return _FIELD_AT[node.slice.value]
    return None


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
