"""The optional parts of manipctl (the extras of its ``pyproject.toml``).

``pip install manipctl`` brings what the letter's two-link study needs; a command that needs
more imports it through ``require``, which turns a missing module into one line naming the
``pip install`` that brings it (the CLI prints it and exits with status 2).

Layer: foundation; imports only ``errors``. Used by the modules that need an extra
(``plants.urdf``, ``plants.mujoco_plant``, ``figures_arm``, ``simulation.mujoco``, ``envs``,
``studies.executor``, ``verification``, ``paper.tuning``, ``simulation.cuda``).
"""

from __future__ import annotations

import importlib
import shlex
from pathlib import Path
from types import ModuleType

from .errors import ManipctlError

#: each extra, and what needs it (said in the error)
EXTRAS = {
    "arms": "URDF arms (Panda, UR) need it",
    "mujoco": "the MuJoCo cross-check needs it",
    "cluster": "--scheduler needs it",
    "gym": "the gymnasium environment needs it",
    "report": "report.html's zoomable figures need it",
    "docs": "the documentation site needs it",
    "tune": "manipctl tune needs it",
    "gpu": "--device cuda needs it",
}


def install_hint(extra: str) -> str:
    """The command that installs ``extra``, quoted for every shell (zsh globs brackets):
    from the source tree manipctl runs from (it is not on a package index: every install
    is from a clone), ``pip install -e '/path/to/clone[extra]'``; else (a wheel)
    ``pip install 'manipctl[extra]'`` from wherever that wheel came from."""
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}: expected one of {', '.join(EXTRAS)}")
    root = source_tree()
    if root is None:
        return f"pip install 'manipctl[{extra}]'"
    return f"pip install -e {shlex.quote(f'{root}[{extra}]')}"


def source_tree() -> Path | None:
    """The clone manipctl is imported from (its pyproject.toml two folders above the
    package), or None for an installed wheel."""
    root = Path(__file__).resolve().parents[2]
    project = root / "pyproject.toml"
    if project.is_file() and 'name = "manipctl"' in project.read_text(errors="replace"):
        return root
    return None


class MissingExtra(ManipctlError):
    """A command needs an optional dependency that is not installed (or does not import:
    ``broken`` then says why)."""

    def __init__(self, extra: str, missing: str, broken: str | None = None):
        hint = install_hint(extra)
        self.extra = extra
        self.missing = missing
        state = "is not installed" if broken is None else f"does not import ({broken})"
        super().__init__(f"{missing} {state}; {EXTRAS[extra]}: {hint}")


def require(extra: str, module: str) -> ModuleType:
    """Import ``module`` (part of ``extra``) and return it, or raise ``MissingExtra``."""
    install_hint(extra)                      # an unknown extra is a bug here, found at once
    top = module.partition(".")[0]
    try:
        return importlib.import_module(module)
    except ImportError as err:
        # absent, or installed but failing as it loads (a dependency of its own missing, a
        # system library): either way one line, the second with the loader's reason
        absent = (isinstance(err, ModuleNotFoundError)
                  and (err.name or top).partition(".")[0] == top)
        reason = None if absent else (str(err).splitlines() or [type(err).__name__])[0]
        raise MissingExtra(extra, top, reason) from None
