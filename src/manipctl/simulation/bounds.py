"""A user's compiled law, run once with numba's bounds checks.

numba checks no index in the compiled loop: a law that writes ``out.tau[n]`` corrupts the
loop's next buffer, or far off crashes the process. So the first run of a user's compiled
law in a process (a ``manipctl run``, a study worker's first run, the first ``simulate``
of a session) calls a second entry of the law, compiled with ``boundscheck=True`` (its
kernel and the blocks it inlines checked; about a second to compile, cached on disk like
the law's own entry): an index out of bounds raises there, and the loop makes it one line
naming the law, the time and, replayed in Python, the file, line and statement. Once a run
of the law has passed, the law's own entry runs at full speed. A law's index that goes
out of bounds only in some other run is not seen (the run is not checked).

Layer: simulation (imports ``engine``, ``controllers`` and ``kernels``). Used by
``simulation.loop``.
"""

from __future__ import annotations

import linecache
import traceback
from pathlib import Path

from .. import engine
from ..controllers import BUILTIN
from ..kernels import bundles, jit, law_abi

#: the laws (by their function's id, kept alive) one run of which passed the checks here
_PASSED: dict[int, object] = {}
_ENTRIES: dict[int, tuple[int, object]] = {}


def unchecked(ctrl) -> bool:
    """Whether ``ctrl`` is a user's compiled law no run of which was bounds-checked in this
    process (the package's own laws are tested, and not checked)."""
    return (ctrl.compiled and not any(c is ctrl for c in BUILTIN)
            and id(ctrl.law) not in _PASSED)


def passed(ctrl) -> None:
    _PASSED[id(ctrl.law)] = ctrl.law


def forget(ctrl) -> None:
    """Check ``ctrl``'s next run again (a run made only to compile proves nothing)."""
    _PASSED.pop(id(ctrl.law), None)


def _source(ctrl) -> str:
    args = ", ".join(law_abi.ARGS)
    return "\n".join([
        f'"""manipctl bounds-checked law entry (generated; do not edit): {ctrl.name}."""',
        "import numba",
        "from manipctl.kernels import law_abi as _abi",
        engine.import_line("_law", ctrl.law), "", "",
        "@numba.njit(cache=True, error_model='numpy', boundscheck=True)",
        f"def entry({args}):",
        f"    g, inp, s, out, scratch = _abi.bundles({args})",
        "    _law(g, inp, s, out, scratch)", ""])


def checked_address(ctrl) -> int:
    """The address of the bounds-checked entry of ``ctrl``'s law (``law_abi.address``)."""
    key = id(ctrl.law)
    if key not in _ENTRIES:
        module = engine.load_module("manipctl", f"law-checked-{ctrl.name}", _source(ctrl),
                                    [ctrl.law, law_abi, bundles, jit], shared=False)
        _ENTRIES[key] = (law_abi.address(module.entry), (module, ctrl.law))
    return _ENTRIES[key][0]


def is_bounds_error(err: BaseException) -> bool:
    """numba's bounds check failing (an IndexError out of compiled code)."""
    return isinstance(err, IndexError)


def statement(err: BaseException, ctrl) -> tuple[str, str]:
    """('FILE:LINE', the statement) of the deepest frame of ``err`` in the law's file."""
    path = engine.source_file(ctrl.law)
    where, text = engine.where(err, ctrl), ""
    for frame in traceback.extract_tb(err.__traceback__):
        if path is not None and Path(frame.filename) == path:
            text = linecache.getline(frame.filename, frame.lineno).strip()
    return where, text or "?"
