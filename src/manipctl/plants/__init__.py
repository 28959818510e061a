"""Plants: immutable models of the arm that the controller drives (actual) and believes in
(nominal). ``build(plant_config)`` returns both, from the arm of ``plants.kinds.ARMS`` that
``plant_config.model`` names.

Layout: ``model`` (``PlantModel``, ``Arm``), ``kernels`` (each kind's compiled dynamics and
the ``PlantKind`` protocol), the builders ``twolink``, ``urdf``, ``planar``, the one list
``kinds``, ``dynamics`` (H, C, G of a model from Python) and ``mujoco_plant``.

The package may import ``manipctl.kernels`` and the foundation (``errors``, ``config``,
``io``, ``extras``), nothing above it. Its submodules never import this ``__init__``. Used
by the controllers' design rules, the scenario schema, the engine and everything above.
"""

from __future__ import annotations

from . import kinds
from .model import PlantModel
from .twolink import TwoLinkParameters


def build(config) -> tuple[PlantModel, PlantModel]:
    """(actual, nominal) models for a ``PlantConfig``: those of the arm of
    ``plants.kinds.ARMS`` that ``config.model`` names, numbered by the list."""
    arm = kinds.arm(config.model)
    return arm.build(config, kinds.code(arm.kind.name))


def describe(config, models=None) -> dict:
    """What a run records about its plant beyond the model name: for a URDF arm, the robot,
    the URDF, the joints and the uncertainty draw that made the actual arm (``models``: the
    run's (actual, nominal), when the caller has them; else built from ``config``)."""
    if config.model != "urdf":
        return {}
    actual, nominal = models or build(config)
    meta = dict(actual.metadata)
    meta.pop("role", None)
    meta["link_mass_actual"] = meta.pop("link_mass")
    meta["link_mass_nominal"] = nominal.metadata["link_mass"]
    return meta


__all__ = ["PlantModel", "TwoLinkParameters", "build", "describe"]
