"""The two-link arm of Section IV, Table I: its builder, ``printed`` (eq. 26) or ``lagrange``.

The builder of the plant kind "twolink" (its kernels: ``plants.kernels.twolink``): Table I's
parameters (``TwoLinkParameters``, the letter's ``ACTUAL`` and ``NOMINAL`` arms), ``model``
that packs one arm for the kernels (header ``[kind, 2, form]``), ``build(plant, kind)`` the
(actual, nominal) pair of a [plant] section, and the two entries of ``plants.kinds.ARMS``:
``ARM_PRINTED`` and ``ARM_LAGRANGE``, the scenario models "printed" and "lagrange", whose
parameters are [plant]'s own keys ``actual`` and ``nominal`` (no table of their own). The
kind number comes in from the list (``kind``): nothing here imports it.

Imports ``config`` (validation), ``plants.model`` and the kernels; used by ``plants.kinds``
(the list), ``plants`` (``TwoLinkParameters``), the scenario schema (the defaults) and tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from .kernels import twolink as ktwolink
from .model import Arm, PlantModel


@dataclass(frozen=True)
class TwoLinkParameters:
    """Table I: link lengths r (m), rotor inertias J (kg m^2), tip masses m (kg)."""

    r1: float = 1.0
    r2: float = 0.8
    J1: float = 5.0
    J2: float = 5.0
    m1: float = 0.5
    m2: float = 1.5

    def __post_init__(self):
        for name in ("r1", "r2", "m1", "m2"):
            require(getattr(self, name) > 0, name, "must be > 0", getattr(self, name))
        for name in ("J1", "J2"):
            require(getattr(self, name) >= 0, name, "must be >= 0", getattr(self, name))


ACTUAL = TwoLinkParameters()
NOMINAL = TwoLinkParameters(m1=0.4, m2=1.2)


def model(params: TwoLinkParameters, form: str, gravity: float = 9.81, *,
          kind: int) -> PlantModel:
    """Pack the two-link arm for the kernels (``form`` is 'printed' or 'lagrange'; ``kind``
    the number of the two-link kind, ``plants.kinds.code("twolink")``)."""
    form_code = ktwolink.PRINTED if form == "printed" else ktwolink.LAGRANGE
    p = np.array([params.r1, params.r2, params.J1, params.J2, params.m1, params.m2, gravity])
    return PlantModel(
        name=f"twolink-{form}",
        header=np.array([kind, 2, form_code]),
        params=p,
        workspace_shape=(1, 1),
        joint_names=("q1", "q2"),
        description=("two-link arm, eq. (26) as printed" if form == "printed"
                     else "two-link arm, Euler-Lagrange consistent "
                          "(docs/reading/letter.md, section 5)"),
    )


def build(plant, kind: int) -> tuple[PlantModel, PlantModel]:
    """(actual, nominal) arms of a [plant] section: ``plant.actual`` and ``plant.nominal``
    in the form ``plant.model`` names, with ``kind`` in their headers."""
    return (model(plant.actual, plant.model, plant.gravity, kind=kind),
            model(plant.nominal, plant.model, plant.gravity, kind=kind))


#: the scenario models "printed" and "lagrange": one kind, two forms (header[2])
ARM_PRINTED = Arm("printed", None, build, ktwolink.KIND)
ARM_LAGRANGE = Arm("lagrange", None, build, ktwolink.KIND)
