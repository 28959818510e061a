"""The controllers: one module per law (gains dataclass + kernel + ``Controller`` record),
the comparison laws' design rules, the registry and the law files.

This facade re-exports the catalog of laws (``controllers.catalog``) and the records
(``controllers.base``); the submodules import each other directly, never this facade.

Layer: controllers, above ``plants`` (imports ``kernels``, the foundation modules and
``plants``). Used by ``scenario`` and every layer above it.
"""

from .base import Configured, Controller, Gains
from .catalog import (
    BUILTIN,
    DEFAULT,
    get,
    load_laws,
    names,
    register,
    register_module,
    registry,
    resolve,
)

__all__ = ["BUILTIN", "DEFAULT", "Configured", "Controller", "Gains", "get", "load_laws",
           "names", "register", "register_module", "registry", "resolve"]
