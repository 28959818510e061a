"""The controller registry: ``REGISTRY[name] -> Controller``."""

from __future__ import annotations

from ..errors import ConfigError
from . import ftnhc, ftnhc_ppc, ftnhc_ppc_guarded
from .base import Controller

REGISTRY: dict[str, Controller] = {
    c.name: c for c in (ftnhc_ppc.CONTROLLER, ftnhc.CONTROLLER, ftnhc_ppc_guarded.CONTROLLER)
}


def get(name: str) -> Controller:
    try:
        return REGISTRY[name]
    except KeyError:
        raise ConfigError(
            f"unknown controller '{name}' (known: {', '.join(REGISTRY)})") from None


def names() -> list[str]:
    return list(REGISTRY)


__all__ = ["Controller", "REGISTRY", "get", "names"]
