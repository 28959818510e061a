"""The two-link arm of Section IV, Table I; ``printed`` (eq. 26) or ``lagrange`` form."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import require
from .kernels import twolink as ktwolink
from .kinds import code
from .model import PlantModel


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


def model(params: TwoLinkParameters, form: str, gravity: float = 9.81) -> PlantModel:
    """Pack the two-link arm for the kernels (``form`` is 'printed' or 'lagrange')."""
    form_code = ktwolink.PRINTED if form == "printed" else ktwolink.LAGRANGE
    p = np.array([params.r1, params.r2, params.J1, params.J2, params.m1, params.m2, gravity])
    return PlantModel(
        name=f"twolink-{form}",
        header=np.array([code(ktwolink.KIND.name), 2, form_code]),
        params=p,
        workspace_shape=(1, 1),
        joint_names=("q1", "q2"),
        description=("two-link arm, eq. (26) as printed" if form == "printed"
                     else "two-link arm, Euler-Lagrange consistent "
                          "(docs/reading/letter.md, section 5)"),
    )
