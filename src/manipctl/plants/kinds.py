"""The one list of arms a scenario can name, and the plant kinds the engine compiles.

A plant *kind* is a ``plants.kernels.kind.PlantKind`` (its compiled dynamics taking a ``Plant``
bundle); its position in ``KINDS`` is its number in ``header[0]``, and the engine
(``manipctl.engine``) generates the dispatch over ``KINDS``. An *arm* is what a scenario
selects with ``plant.model``: the letter's two-link arm ("printed", "lagrange", parameters
in [plant] itself) or an ``Arm`` of ``ARMS``, described by its own table [plant.<name>].

To add a plant of your own (for example a planar n-link arm with closed-form dynamics):
write one module of kernels in ``plants/kernels`` with the kind's five compiled functions
and its ``KIND`` record, and a builder with the table's frozen dataclass, ``build(table,
gravity)`` and ``ARM = Arm(name, table, build, KIND)``; then add ``ARM`` to ``ARMS``
below. ``plants.kernels.planar`` with ``plants.planar`` is a plant written this way
(docs/plants.md).
"""

from __future__ import annotations

from ..errors import ConfigError
from . import planar, urdf
from .kernels import chain, twolink

#: the arms described by a [plant.<name>] table, each with its kind
ARMS = (urdf.ARM, planar.ARM)

#: the compiled plant kinds, in kind-number order: the letter's two-link arm, the serial
#: chain, then each arm's own kind (an order that only grows: a number never changes)
KINDS = (twolink.KIND, chain.KIND,
         *dict.fromkeys(a.kind for a in ARMS if a.kind not in (twolink.KIND, chain.KIND)))


def code(name: str) -> int:
    """The kind number of the plant kind ``name``."""
    for i, kind in enumerate(KINDS):
        if kind.name == name:
            return i
    raise ConfigError(f"plant kind '{name}': unknown; known: "
                      f"{', '.join(k.name for k in KINDS)}")


def name_of(header) -> str:
    """The name of the kind of a plant header (an unknown number is an error)."""
    kind = int(header[0])
    if not 0 <= kind < len(KINDS):
        raise ConfigError(f"plant kind {kind}: not one of the {len(KINDS)} kinds "
                          f"({', '.join(k.name for k in KINDS)})")
    return KINDS[kind].name
