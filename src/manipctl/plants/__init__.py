"""Plants: immutable models of the arm that the controller drives (actual) and believes in
(nominal). ``build(plant_config)`` returns both."""

from __future__ import annotations

from .model import PlantModel
from .twolink import TwoLinkParameters
from .twolink import model as twolink_model


def build(config) -> tuple[PlantModel, PlantModel]:
    """(actual, nominal) models for a ``PlantConfig``."""
    if config.model in ("printed", "lagrange"):
        return (twolink_model(config.actual, config.model, config.gravity),
                twolink_model(config.nominal, config.model, config.gravity))
    if config.model == "urdf":
        from .urdf import models

        return models(config.urdf, config.gravity)
    raise NotImplementedError(f"plant model {config.model!r}")


__all__ = ["PlantModel", "TwoLinkParameters", "build"]
