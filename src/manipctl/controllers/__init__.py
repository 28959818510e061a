"""The controller registry: ``REGISTRY[name] -> Controller``."""

from __future__ import annotations

import difflib

from ..errors import ConfigError
from . import (
    atntsm,
    ctc,
    ftnhc,
    ftnhc_ppc,
    ftnhc_ppc_guarded,
    hinf_chen1994,
    nftsm_yu2005,
    ntsm_feng2002,
    ppc_br2014,
)
from .base import Controller

REGISTRY: dict[str, Controller] = {
    c.name: c for c in (ftnhc_ppc.CONTROLLER, ftnhc.CONTROLLER)
}
REGISTRY.update({c.name: c for c in (
    hinf_chen1994.CONTROLLER, ntsm_feng2002.CONTROLLER, atntsm.CONTROLLER,
    nftsm_yu2005.CONTROLLER, ppc_br2014.CONTROLLER, ctc.CONTROLLER,
    ftnhc_ppc_guarded.CONTROLLER)})


def get(name: str, where: str = "") -> Controller:
    """The controller ``name``; an unknown name fails naming ``where`` (the key it came
    from, e.g. ``control.controller``) when given."""
    try:
        return REGISTRY[name]
    except KeyError:
        close = difflib.get_close_matches(str(name), list(REGISTRY), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        prefix = f"{where}: " if where else ""
        raise ConfigError(f"{prefix}unknown controller '{name}'{hint}; known: "
                          f"{', '.join(REGISTRY)}") from None


def names() -> list[str]:
    return list(REGISTRY)


__all__ = ["Controller", "REGISTRY", "get", "names"]
