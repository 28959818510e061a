"""The optional parts of manipctl (the extras of its ``pyproject.toml``).

``pip install manipctl`` brings what the letter's two-link study needs; a command that needs
more imports it through ``require``, which turns a missing module into one line naming the
``pip install`` that brings it (the CLI prints it and exits with status 2).

Layer: foundation; imports only ``errors``. Used by the modules that need an extra
(``plants.urdf``, ``plants.mujoco_plant``, ``figures_arm``, ``simulation.mujoco``, ``envs``,
``studies.executor``, ``verification``, ``paper.tuning``).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import ManipctlError

#: each extra, and what needs it (said in the error)
EXTRAS = {
    "arms": "URDF arms (Panda, UR) need it",
    "mujoco": "the MuJoCo cross-check needs it",
    "cluster": "--scheduler needs it",
    "gym": "the gymnasium environment needs it",
    "docs": "the documentation site needs it",
    "tune": "manipctl tune needs it",
}


def install_hint(extra: str) -> str:
    """The command that installs ``extra``, quoted for every shell (zsh globs brackets)."""
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}: expected one of {', '.join(EXTRAS)}")
    return f"pip install 'manipctl[{extra}]'"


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
