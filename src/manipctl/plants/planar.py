"""The planar n-link arm with point masses: its builder, the pattern for a plant of your own.

A plant kind is one module of kernels, one builder and one entry in one list
(docs/plants.md). For the planar arm: the kernels are ``plants.kernels.planar`` (the
compiled dynamics, their formulas and layouts in its docstring, and ``KIND``); this module
is the builder: ``model`` packs a ``PlantModel`` (header ``[kind, n]``, the parameter vector
g, l_1..l_n, m_1..m_n, J_1..J_n, the workspace shape), ``PlanarConfig`` is the scenario
table [plant.planar], ``build(plant, kind)`` the (actual, nominal) pair of a [plant]
section, and ``ARM`` the record that ``plants.kinds.ARMS`` lists. The kind number comes in
from the list (``kind``): nothing here imports it.

Imports ``config`` (validation), ``plants.model`` and the kernels' ``KIND``; used by
``plants.kinds`` (the list) and the tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from .kernels.planar import KIND
from .model import Arm, PlantModel


def model(lengths, masses, rotor_inertia, gravity: float = 9.81,
          role: str = "actual", *, kind: int) -> PlantModel:
    """Pack a planar arm (lengths in m, tip masses in kg, rotor inertias in kg m^2);
    ``kind`` is the number of the planar kind (``plants.kinds.code("planar")``)."""
    lengths, masses, rotor = (tuple(float(x) for x in v)
                              for v in (lengths, masses, rotor_inertia))
    n = len(lengths)
    require(n >= 1, "lengths", "must list at least one link")
    require(len(masses) == n and len(rotor) == n, "masses",
            f"expected {n} masses and {n} rotor inertias, one per link")
    require(all(x > 0 for x in lengths), "lengths", "must be > 0", lengths)
    require(all(x > 0 for x in masses), "masses", "must be > 0", masses)
    require(all(x >= 0 for x in rotor), "rotor_inertia", "must be >= 0", rotor)
    return PlantModel(
        name=f"planar-{n}",
        header=np.array([kind, n]),
        params=np.array([gravity, *lengths, *masses, *rotor]),
        workspace_shape=(n + 5, n),
        joint_names=tuple(f"q{i + 1}" for i in range(n)),
        description=f"planar {n}-link arm, point masses at the link tips ({role})",
        metadata={"role": role, "link_mass": list(masses)},
    )


@dataclass(frozen=True)
class PlanarConfig:
    """[plant.planar]: a planar n-link arm with point masses at the link tips
    (``plants.planar``): link lengths (m), tip masses (kg) and rotor inertias (kg m^2) of
    the actual arm, and the masses and rotor inertias the controller's nominal model
    believes (the actual ones when omitted)."""

    lengths: tuple[float, ...] = (1.0, 0.8, 0.6)
    masses: tuple[float, ...] = (0.5, 1.5, 1.0)
    rotor_inertia: tuple[float, ...] = (5.0, 5.0, 3.0)
    nominal_masses: tuple[float, ...] | None = None
    nominal_rotor_inertia: tuple[float, ...] | None = None

    def __post_init__(self):
        n = len(self.lengths)
        require(n >= 1, "lengths", "must list at least one link")
        require(all(x > 0 for x in self.lengths), "lengths", "must be > 0", self.lengths)
        for name in ("masses", "rotor_inertia", "nominal_masses", "nominal_rotor_inertia"):
            value = getattr(self, name)
            if value is None:
                continue
            require(len(value) == n, name, f"expected {n} values, one per link (got "
                                           f"{len(value)})")
            if "rotor" in name:
                require(all(x >= 0 for x in value), name, "must be >= 0", value)
            else:
                require(all(x > 0 for x in value), name, "must be > 0", value)


def build(plant, kind: int) -> tuple[PlantModel, PlantModel]:
    """(actual, nominal) arms of a [plant] section whose [plant.planar] table is
    ``plant.arm`` (a ``PlanarConfig``), with ``kind`` in their headers."""
    config, gravity = plant.arm, plant.gravity
    return (model(config.lengths, config.masses, config.rotor_inertia, gravity, "actual",
                  kind=kind),
            model(config.lengths, config.nominal_masses or config.masses,
                  config.nominal_rotor_inertia or config.rotor_inertia, gravity, "nominal",
                  kind=kind))


#: [plant.planar]: the scenario model "planar" (its entry in ``plants.kinds.ARMS``)
ARM = Arm("planar", PlanarConfig, build, KIND)
