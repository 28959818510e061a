"""The catalog of every law manipctl knows: the built-in list, and the laws from elsewhere.

``BUILTIN`` is the one list of the laws that ship with manipctl (in the order commands list
them; each law compiles into an entry of its own, ``manipctl.engine``), and a new built-in
law is one module plus one entry here. Laws from elsewhere join the registry by

- ``register(controller)`` in Python;
- ``--law FILE.py[:Name]`` on the command line (``load_laws``; the file is imported by
  ``plugins``);
- an installed package's entry point in the group ``manipctl.controllers`` (loaded on the
  first look-up), whose value is a ``Controller`` or a list of them.

A name is unique: a law that would shadow another is refused.

Layer: controllers (imports the law modules, ``controllers.base``, ``controllers.plugins``
and ``errors``). Used through the package's facade (``manipctl.controllers``).
"""

from __future__ import annotations

import difflib

from ..errors import ConfigError
from . import (
    atntsm,
    ctc,
    fast_tsm_yu2005,
    ftnhc,
    ftnhc_ppc,
    ftnhc_ppc_guarded,
    hinf_chen1994,
    nftsm_yang2011,
    ntsm_feng2002,
    plugins,
    ppc_br2014,
)
from .base import Configured, Controller

BUILTIN: tuple[Controller, ...] = (
    ftnhc_ppc.CONTROLLER,
    ftnhc.CONTROLLER,
    hinf_chen1994.CONTROLLER,
    ntsm_feng2002.CONTROLLER,
    atntsm.CONTROLLER,
    fast_tsm_yu2005.CONTROLLER,
    nftsm_yang2011.CONTROLLER,
    ppc_br2014.CONTROLLER,
    ctc.CONTROLLER,
    ftnhc_ppc_guarded.CONTROLLER,
)

#: the scenario default (``control.controller``) when a scenario names none
DEFAULT = BUILTIN[0].name

_REGISTRY: dict[str, Controller] = {c.name: c for c in BUILTIN}
_entry_points_loaded = False


def register(controller: Controller, origin: str = "") -> Controller:
    """Add ``controller`` to the registry; registering the same object again is a no-op."""
    if not isinstance(controller, Controller):
        raise ConfigError(f"{origin or 'register'}: expected a manipctl Controller "
                          f"(got {type(controller).__name__})")
    known = _REGISTRY.get(controller.name)
    if known is controller:
        return controller
    if known is not None:
        what = "a built-in controller" if known in BUILTIN else "a controller already loaded"
        raise ConfigError(f"{origin + ': ' if origin else ''}the name '{controller.name}' "
                          f"clashes with {what}; give the law another name")
    _REGISTRY[controller.name] = controller
    return controller


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    for controller, origin in plugins.entry_point_laws():
        register(controller, origin)


def registry() -> dict[str, Controller]:
    """Every known controller by name (built-ins first)."""
    _load_entry_points()
    return dict(_REGISTRY)


def get(name: str, where: str = "") -> Controller:
    """The controller ``name``; an unknown name fails naming ``where`` (the key it came
    from, e.g. ``control.controller``) when given."""
    found = registry().get(name)
    if found is not None:
        return found
    close = difflib.get_close_matches(str(name), list(_REGISTRY), n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    prefix = f"{where}: " if where else ""
    raise ConfigError(f"{prefix}unknown controller '{name}'{hint}; known: "
                      f"{', '.join(_REGISTRY)} (a law in a file: --law FILE.py)")


def names() -> list[str]:
    return list(registry())


def resolve(controller, scenario=None) -> Configured:
    """A name, a ``Controller`` or a ``Configured`` as a ``Configured`` law: gains from the
    object, else from ``scenario`` (its ``[controllers.NAME]`` table), else the defaults."""
    if isinstance(controller, Configured):
        return controller
    if isinstance(controller, str):
        controller = get(controller)
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller: expected a name, a Controller or a configured "
                          f"controller (got {type(controller).__name__})")
    if controller not in BUILTIN:            # a law from a session: what --law checks
        plugins.check_needs(controller)
    gains = scenario.controllers.get(controller.name) if scenario is not None else None
    return Configured(controller, gains if gains is not None else controller.gains())


def load_laws(spec: str) -> list:
    """The laws of a ``--law`` argument (every law of the file, or the one named), checked
    and registered."""
    file, wanted = plugins.split_spec(spec)
    module = plugins.module_from_file(file)
    return register_module(module, plugins.ORIGINS[module.__name__], wanted)


def register_module(module, path, wanted: str | None = None) -> list:
    """Check and register the laws of an imported law module (all, or the one named)."""
    found = plugins.laws_in(module)
    if not found:
        raise ConfigError(f"--law {path}: defines no law (a module-level "
                          "manipctl.lawkit.Controller)")
    if wanted is not None:
        picked = [c for attr, c in found.items() if wanted in (attr, c.name)]
        if not picked:
            names = ", ".join(sorted({c.name for c in found.values()}))
            raise ConfigError(f"--law {path}:{wanted}: no such law in the file (it defines: "
                              f"{names})")
        found = {wanted: picked[0]}
    out = []
    for controller in dict.fromkeys(found.values()):
        plugins.check(controller, f"--law {path}")
        register(controller, f"--law {path}")
        out.append(controller)
    return out
