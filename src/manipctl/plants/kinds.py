"""The one list of the arms a scenario can name, and the plant kinds the engine compiles.

An *arm* is what a scenario selects with ``plant.model``: an ``Arm`` record
(``plants.model``) that names its scenario table, its builder and its plant *kind*, the
compiled dynamics of ``plants.kernels`` (a ``PlantKind``). ``ARMS`` lists every arm, the
letter's two-link arm ("printed", "lagrange") like the others. ``KINDS`` follows from it:
the distinct kinds of ``ARMS`` in the order they first appear. A kind's position in
``KINDS`` is its number in ``header[0]``, and the engine (``manipctl.engine``) generates its
dispatch over ``KINDS``. This list gives the numbers: ``plants.build`` hands each builder
the number of its kind, so neither a kind module nor a builder imports this module.

To add a plant of your own (for example a planar n-link arm with closed-form dynamics):
one module of kernels (``plants/kernels/<kind>.py``: the kind's five compiled functions and
its ``KIND`` record), one builder (``plants/<arm>.py``: the table's frozen dataclass,
``build(plant, kind)`` and ``ARM = Arm(name, table, build, KIND)``), and ``ARM`` appended
to ``ARMS`` below (appended: the numbers of the kinds before it never change).
``plants.kernels.planar`` with ``plants.planar`` is a plant written this way
(docs/plants.md).

Imports the builders (and through them the kind modules) and ``errors``. Used by
``plants.build``, ``plants.dynamics``, ``plants.mujoco_plant``, the scenario schema (the
model names and their tables) and the engine generator (``KINDS``).
"""

from __future__ import annotations

from ..errors import ConfigError
from . import planar, twolink, urdf

#: every arm a scenario can name with ``plant.model``; the order numbers the kinds too
#: (append a new arm, never insert one)
ARMS = (twolink.ARM_PRINTED, twolink.ARM_LAGRANGE, urdf.ARM, planar.ARM)

#: the compiled plant kinds in kind-number order, the distinct kinds of ``ARMS`` as they
#: first appear: the letter's two-link arm 0, the serial chain 1, the planar arm 2
KINDS = tuple(dict.fromkeys(arm.kind for arm in ARMS))


def arm(name: str):
    """The ``Arm`` of ``ARMS`` that ``plant.model = name`` selects."""
    for a in ARMS:
        if a.name == name:
            return a
    raise ConfigError(f"plant.model: '{name}' is not an arm of plants.kinds.ARMS "
                      f"({', '.join(a.name for a in ARMS)})")


def code(name: str) -> int:
    """The kind number of the plant kind ``name``."""
    for i, kind in enumerate(KINDS):
        if kind.name == name:
            return i
    raise ConfigError(f"plant kind '{name}': unknown; known: "
                      f"{', '.join(k.name for k in KINDS)}")


def kind_of(header):
    """The ``PlantKind`` of a plant header (or of a ``PlantModel``): ``KINDS[header[0]]``;
    a number outside the list is an error, never another kind."""
    header = getattr(header, "header", header)
    kind = int(header[0])
    if not 0 <= kind < len(KINDS):
        raise ConfigError(f"plant kind {kind}: not one of the {len(KINDS)} kinds "
                          f"({', '.join(k.name for k in KINDS)})")
    return KINDS[kind]


def name_of(header) -> str:
    """The name of the kind of a plant header (or of a ``PlantModel``; an unknown number is
    an error)."""
    return kind_of(header).name
