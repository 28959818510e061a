"""The engine: the compiled closed loop for a list of control laws and the plant kinds.

``kernels.loop.advance`` is a template that calls its control law and its plant dynamics by
name (``loop.OPS``). An engine is a small Python module that this file writes from the
lists: the dispatch over the laws (kind i calls law i), the dispatch over the plant kinds
(``plants.kinds.KINDS``), the template bound to them (``loop.bind``), and the entry point
``run``. Numba inlines everything into ``run`` and caches it on disk like any module.

So the kind numbers and the dispatch are generated from one list, and a law written in a
user's file runs in the same loop as the built-in ones, inlined into the RK4 stage:

- ``builtin()`` is the engine of every law that ships with manipctl: one disk-cached kernel
  that a new scenario, plant or gain set reuses without compiling;
- ``for_controller(c)`` gives a law from elsewhere (``--law FILE``, an entry point, a
  Python session) an engine of its own, so the built-in engine never recompiles because a
  user law appeared.

The generated module's name carries a digest of everything its machine code depends on (the
kernels' sources, each law's and plant kind's source file, this generator, numba's
version): an edit anywhere makes a new module, compiled once; the old one is removed.
The modules live in ``cache_dir()``.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import inspect
import json
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numba

from .errors import ManipctlError

#: bump when the generated source changes shape
GENERATOR_VERSION = 1
#: what a first compilation costs on the 2-core development machine (s), until measured here
COMPILE_ESTIMATE_S = {"builtin": 130.0, "law": 40.0, "interpreted": 30.0}


class CompileError(ManipctlError):
    """A law's kernel does not compile: names the user's file and line."""


def cache_dir() -> Path:
    """Where the generated engine modules (and, unless NUMBA_CACHE_DIR says otherwise,
    their compiled code) live: $MANIPCTL_CACHE_DIR, else $NUMBA_CACHE_DIR/manipctl, else
    $XDG_CACHE_HOME/manipctl (~/.cache/manipctl)."""
    if os.environ.get("MANIPCTL_CACHE_DIR"):
        return Path(os.environ["MANIPCTL_CACHE_DIR"])
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / "manipctl"
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "manipctl"


# ---------------------------------------------------------------------- sources
def _py_function(fn):
    """The Python function behind a numba dispatcher (or ``fn`` itself)."""
    return getattr(fn, "py_func", fn)


def source_file(fn) -> Path | None:
    """The file that defines ``fn`` (None for a function typed into a session)."""
    try:
        path = inspect.getsourcefile(_py_function(fn))
    except TypeError:
        return None
    return Path(path) if path and Path(path).is_file() else None


_SIMPLE = (bool, int, float, complex, str, bytes, type(None))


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


def _fingerprint(fn) -> bytes:
    """Everything the compiled code of ``fn`` depends on: the source files of the functions
    and modules it reaches through its globals (recursively: a helper in the law's
    neighbour module counts), else their bytecode, and the values of the simple globals
    numba freezes into the code (a gains layout ``G``, a constant)."""
    digest = hashlib.sha256()
    files: set[Path] = set()
    seen: set[int] = set()
    stack = [fn]
    while stack:
        item = stack.pop()
        py = _py_function(item)
        if id(py) in seen:
            continue
        seen.add(id(py))
        if inspect.ismodule(py):
            path = Path(py.__file__) if getattr(py, "__file__", None) else None
            if _own_file(path) and path not in files:
                files.add(path)
                digest.update(path.read_bytes())
            continue
        if not inspect.isfunction(py):
            continue
        path = source_file(py)
        if path is not None:
            if path not in files:
                files.add(path)
                digest.update(path.read_bytes())
        for code in _code_objects(py.__code__):
            if path is None:
                digest.update(code.co_code + repr(code.co_consts).encode())
            for name in code.co_names:
                value = py.__globals__.get(name)
                if value is None:
                    continue
                if _simple(value):
                    digest.update(f"{name}={value!r}".encode())
                elif inspect.ismodule(value) or inspect.isfunction(_py_function(value)):
                    if inspect.ismodule(value) or _own_file(source_file(value)):
                        stack.append(value)
    return digest.digest()


@functools.cache
def _kernel_sources() -> bytes:
    root = Path(__file__).parent
    digest = hashlib.sha256()
    for path in [Path(__file__), *sorted((root / "kernels").rglob("*.py"))]:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.digest()


def _import_line(alias: str, fn) -> str:
    """``alias = <fn>`` as the generated module writes it."""
    py = _py_function(fn)
    module, name = py.__module__, py.__name__
    if "." in py.__qualname__ or name == "<lambda>":
        raise ManipctlError(f"{module}.{py.__qualname__}: a control law or plant function "
                            "must be a module-level function")
    # a law loaded by --law is in sys.modules under its content-addressed name: every
    # process imports it (a study's workers, from the source the study ships) before it
    # builds this engine
    return f"from {module} import {name} as {alias}"


# ---------------------------------------------------------------------- generation
def _chain(var: str, calls: list[str], indent: str = "    ") -> list[str]:
    """``if var == 0: calls[0] elif var == 1: ...``: an explicit branch per kind, none for a
    kind outside the list (checked when a plant model or a run is prepared, so that an
    unknown kind is an error, never another kind's code)."""
    out = []
    for i, call in enumerate(calls):
        out += [f"{indent}{'if' if i == 0 else 'elif'} {var} == {i}:", f"{indent}    {call}"]
    return out


def generate(laws, kinds, title: str) -> str:
    """The source of an engine module for ``laws`` (compiled law functions, in kind order)
    and ``kinds`` (``PlantKind`` records, in plant-kind order)."""
    lines = [f'"""manipctl engine (generated by manipctl.engine; do not edit): {title}."""',
             "from manipctl.kernels import loop as _loop",
             "from manipctl.kernels import policy as _policy",
             "from manipctl.kernels.jit import entry_no_refcount, kernel, routine, template",
             ""]
    for i, law in enumerate(laws):
        lines.append(_import_line(f"_law{i}", law))
    for i, kind in enumerate(kinds):
        for what in ("mass_matrix", "bias", "gravity", "coriolis_matrix",
                     "mass_matrix_and_bias"):
            lines.append(_import_line(f"_p{i}_{what}", getattr(kind, what)))
        if kind.pair is not None:
            lines.append(_import_line(f"_p{i}_pair", kind.pair))
    args = "g, inp, s, out, work"
    lines += ["", "", "@kernel", f"def law(kind, {args}):"]
    lines += _chain("kind", [f"_law{i}({args})" for i in range(len(laws))])
    lines += ["", "", "@routine", f"def law_routine(kind, {args}):",
              f"    law(kind, {args})"]
    plant_fns = (("_mass_matrix", "mass_matrix", "plant, q, out"),
                 ("_bias", "bias", "plant, q, v, out"),
                 ("_gravity", "gravity", "plant, q, out"),
                 ("_coriolis", "coriolis_matrix", "plant, q, v, out"),
                 ("_dynamics", "mass_matrix_and_bias", "plant, q, v, h, b"))
    for local, what, sig in plant_fns:
        lines += ["", "", "@kernel", f"def {local}({sig}):", "    kind = plant.header[0]"]
        lines += _chain("kind", [f"_p{i}_{what}({sig})" for i in range(len(kinds))])
        public = what if local != "_dynamics" else "dynamics"
        lines += ["", "", "@routine", f"def {public}({sig}):", f"    {local}({sig})"]
    lines += ["", "", "@kernel", "def dynamics_pair(a, b, q, v, ha, ba, hb, bb):",
              "    kind = a.header[0]",
              "    if kind == b.header[0]:"]
    for i, kind in enumerate(kinds):
        if kind.pair is not None:
            lines += [f"        if kind == {i}:",
                      f"            _p{i}_pair(a, b, q, v, ha, ba, hb, bb)",
                      "            return"]
    lines += ["        pass", "    dynamics(a, q, v, ha, ba)", "    dynamics(b, q, v, hb, bb)",
              "", "",
              "_bound = _loop.bind(template, law=law, law_routine=law_routine, "
              "dynamics=dynamics,",
              "                    dynamics_pair=dynamics_pair, coriolis=_coriolis, "
              "gravity=_gravity)",
              "_advance = _bound.advance",
              "", "", "@entry_no_refcount",
              "def run(plants, ctrl, sig, sched, carry, rec, work, k_begin, k_end):",
              "    _advance(plants, ctrl, sig, sched, carry, rec, work, k_begin, k_end)",
              ""]
    lines += _POLICY_STEP
    return "\n".join(lines)


#: ``policy_step``: one sample of the loop's sampled-data path (``loop._sample``) from
#: Python, for ``manipctl.policy``: flat arrays in (a namedtuple argument would be unboxed
#: array by array on every call), the bundles built inside (``kernels.policy``). Returns
#: -1, the joint found outside the funnel (a law that stops there), or -2 - i for a
#: non-finite entry i of [q, q']. Compiled on its first call; the law and plant routines
#: it calls are those ``run`` compiled, so it costs seconds.
_POLICY_STEP = [
    "", "_sample = _bound.sample", "", "",
    "@entry_no_refcount",
    "def policy_step(t, q, dq, y, held, gains, flags, header, params, ws, reference, funnel,",
    "                vec, mat, scratch, slots, ds, law_signals, zeros, period):",
    "    bad = _policy.load(t, q, dq, y, reference, funnel, slots)",
    "    if bad != -1:",
    "        return bad",
    "    plants, ctrl, sched, work = _policy.bundles(gains, flags, header, params, ws, vec,",
    "                                                mat, scratch, slots, ds, law_signals,",
    "                                                zeros, period)",
    "    return _sample(plants, ctrl, t, y, slots, sched, 0, held, work, y[2 * q.size:])",
    ""]


# ---------------------------------------------------------------------- engines
@dataclass(frozen=True)
class Engine:
    """A loaded engine module and the lists it was generated from."""

    family: str                   # "builtin" or "law-<name>"
    title: str                    # what it runs, e.g. "the built-in controllers"
    module: ModuleType
    controllers: tuple            # Controller records, in kind order
    kinds: tuple                  # PlantKind records, in plant-kind order

    @property
    def run(self):
        return self.module.run

    def kind_of(self, controller) -> int:
        """The kind number of ``controller`` in this engine (by identity of its law)."""
        for i, c in enumerate(self.controllers):
            if c.name == controller.name and c.law is controller.law:
                return i
        raise ManipctlError(f"controller '{controller.name}' is not in the {self.family} "
                            "engine")

    def needs_compiling(self) -> bool:
        """Whether ``run`` has no compiled code on disk yet (its first call compiles)."""
        run = self.module.run
        if run.signatures:
            return False
        index = getattr(getattr(run._cache, "_cache_file", None), "_index_path", None)
        return not (index and os.path.exists(index))

    def compile_estimate(self) -> float:
        return compile_estimate(self.family)

    def record_compile_time(self, seconds: float) -> None:
        record_compile_time(self.family, seconds)


def _family_key(family: str) -> str:
    return family.split("-")[0]


def compile_estimate(family: str) -> float:
    """Seconds the first compilation of ``family`` ("builtin", "law-...", "interpreted")
    is expected to take: as measured here the last time, else the development machine's
    figure."""
    key = _family_key(family)
    return float(_compile_times().get(key) or COMPILE_ESTIMATE_S.get(key, 60.0))


def record_compile_time(family: str, seconds: float) -> None:
    times = _compile_times()
    times[_family_key(family)] = round(seconds, 1)
    try:
        _write_atomic(cache_dir() / "compile-times.json", json.dumps(times))
    except OSError:
        pass


@dataclass(frozen=True)
class InterpretedLoop:
    """What the interpreted loop of a Python law compiles on its first use (the built-in
    engine's plant routines and the kernels it calls from Python), for ``on_compile``."""

    family: str = "interpreted"
    title: str = "the kernels of the interpreted loop"

    @property
    def _marker(self) -> Path:
        return cache_dir() / f"interpreted-{hashlib.sha256(_kernel_sources()).hexdigest()[:16]}"

    def needs_compiling(self) -> bool:
        return not self._marker.exists()

    def compile_estimate(self) -> float:
        return compile_estimate(self.family)

    def record_compile_time(self, seconds: float) -> None:
        record_compile_time(self.family, seconds)
        try:
            self._marker.touch()
        except OSError:
            pass


def _compile_times() -> dict:
    try:
        return json.loads((cache_dir() / "compile-times.json").read_text())
    except (OSError, ValueError):
        return {}


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _load(family: str, laws, kinds, title: str) -> ModuleType:
    depends = [*laws, *(getattr(k, a) for k in kinds
                        for a in ("mass_matrix", "bias", "gravity", "coriolis_matrix",
                                  "mass_matrix_and_bias", "pair") if getattr(k, a))]
    return load_module("manipctl_engine", family, generate(laws, kinds, title), depends)


def load_module(prefix: str, family: str, source: str, depends=(),
                salt: bytes = b"") -> ModuleType:
    """Import the generated module ``source`` from ``cache_dir()``, written there under the
    name ``<prefix>_<family>_<digest>``: a digest of the source, of every kernel source, of
    the files defining the functions ``depends`` and of ``salt`` (what else the code depends
    on), so that an edit anywhere makes a new module, compiled once (``_prune`` removes the
    modules no process has loaded for a month)."""
    digest = hashlib.sha256()
    digest.update(f"{GENERATOR_VERSION} {numba.__version__}".encode() + salt)
    digest.update(_kernel_sources())
    for fn in depends:
        digest.update(_fingerprint(fn))
    digest.update(source.encode())          # where it imports each function from, too
    slug = re.sub(r"[^0-9a-zA-Z]+", "_", family).strip("_").lower()
    name = f"{prefix}_{slug}_{digest.hexdigest()[:16]}"
    if name in sys.modules:
        return sys.modules[name]
    directory = cache_dir()
    path = directory / f"{name}.py"
    try:
        if not path.is_file() or path.read_text() != source:
            _write_atomic(path, source)
        # the module is in use: not stale (see _prune). Its own file is never touched:
        # numba keys its cached code on the source file's time stamp
        path.with_suffix(".used").touch()
    except OSError as err:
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
    _prune(directory, module)
    return module


#: an engine module not loaded for this long is removed (with its compiled code)
STALE_AFTER_S = 30 * 24 * 3600


def _prune(directory: Path, loaded) -> None:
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
        cached = {Path(d) for d in (directory / "__pycache__",
                                    getattr(getattr(loaded.run, "_cache", None),
                                            "_cache_path", None)) if d}
        for old in [*directory.glob("manipctl_engine_*.py"),
                    *directory.glob("manipctl_batch_*.py")]:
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


@functools.cache
def builtin() -> Engine:
    """The engine of the built-in controllers (``controllers.BUILTIN``)."""
    from . import controllers
    from .plants.kinds import KINDS

    laws = [c.law for c in controllers.BUILTIN]
    module = _load("builtin", laws, KINDS, "the built-in controllers")
    return Engine("builtin", "the built-in controllers", module, tuple(controllers.BUILTIN),
                  KINDS)


_ENGINES: dict = {}


def _module_laws(controller) -> tuple:
    """The registered compiled laws of the module of ``controller``'s law, in definition
    order, with ``controller`` itself: they share an engine, so a file of several laws
    compiles once (a law of the file that was not picked, ``FILE.py:NAME``, is not
    compiled: a broken neighbour does not block it)."""
    from . import controllers
    from .controllers import plugins

    module = sys.modules.get(_py_function(controller.law).__module__)
    known = set(controllers.registry().values())
    found = [c for c in plugins.laws_in(module).values() if c.compiled and c in known
             ] if module else []
    found = list(dict.fromkeys(found))
    return tuple(found) if controller in found else (controller,)


def for_controller(controller) -> Engine:
    """The engine that runs ``controller``: the built-in one for a built-in law, else one
    generated for the laws of its module (compiled once, cached on disk by content)."""
    from . import controllers
    from .plants.kinds import KINDS

    if any(c is controller for c in controllers.BUILTIN):
        return builtin()
    group = _module_laws(controller)
    key = tuple(id(c.law) for c in group)
    if key not in _ENGINES:
        names = ", ".join(f"'{c.name}'" for c in group)
        title = f"the law{'s' if len(group) > 1 else ''} {names}"
        family = f"law-{group[0].name}"
        module = _load(family, [c.law for c in group], KINDS, title)
        _ENGINES[key] = Engine(family, title, module, group, KINDS)
    return _ENGINES[key]


def compile_reason(err: BaseException, controller) -> str:
    """One line for a law whose kernel failed to compile: the user's file and line, and
    the first line of numba's reason."""
    from .controllers.plugins import origin_of

    text = str(err)
    where = ""
    path = source_file(controller.law)
    if path is not None:
        # numba prints the file relative to the working folder: match on its name, in its
        # two forms ('File "x.py", line 17' and 'at /path/x.py (17)')
        name = re.escape(path.name)
        lines = (re.findall(rf'File "[^"]*{name}", line (\d+)', text)
                 or re.findall(rf"at \S*{name} \((\d+)\)", text))
        shown = origin_of(controller) or path
        where = f"{shown}:{lines[0]}" if lines else str(shown)
    reason = next((ln.strip() for ln in text.splitlines()
                   if ln.strip() and not ln.startswith(("-", "File", "During:"))
                   and "Failed in nopython mode" not in ln), type(err).__name__)
    if "NRT required but not enabled" in text:
        reason = ("it allocates an array (a numpy expression such as inp.q - inp.qd, or "
                  "np.zeros): the loop runs without reference counting; write element by "
                  "element into out and work")
    # numba spells whole types out: "of type LawInput(float64, array(float64, ...), ...)"
    reason = re.sub(r"\b(LawInput|LawOutput|Scratch|NamedTuple)\([^\n]*\)", r"\1", reason)
    reason = re.sub(r"\x1b\[[0-9;]*m", "", reason)          # numba's terminal colours
    if len(reason) > 160:
        reason = reason[:157] + "..."
    return (f"{where or controller.name}: the law '{controller.name}' does not compile: "
            f"{reason} (--debug shows numba's full message)")


