"""The tracking task as gymnasium environments (extra ``gym``): ``TrackingEnv`` (one arm,
``envs.tracking``) and ``TrackingVectorEnv`` (N copies stepped in one compiled call,
``envs.vector``), registered as ``manipctl/Tracking-v0`` on import (its
``vector_entry_point`` the vector environment).

    >>> import gymnasium
    >>> env = gymnasium.make("manipctl.envs:manipctl/Tracking-v0")
    >>> envs = gymnasium.make_vec("manipctl.envs:manipctl/Tracking-v0", num_envs=64)

The ``module:`` prefix has gymnasium import this package itself: gymnasium 1.x loads no
plugins (no package entry points), so the short id ``manipctl/Tracking-v0`` exists only
once ``manipctl.envs`` has been imported.

Layer: ``manipctl.envs``, beside ``studies`` and ``verification`` (independent of both);
see its modules. Used by gymnasium's registry and users; nothing of manipctl imports it.
"""

from __future__ import annotations

from .tracking import ID, OBSERVATION, TrackingEnv, gymnasium
from .vector import TrackingVectorEnv


def register() -> None:
    """Register ``manipctl/Tracking-v0`` with gymnasium (done on import): ``make`` gives a
    ``TrackingEnv``, ``make_vec`` a ``TrackingVectorEnv``."""
    if ID not in gymnasium.registry:
        gymnasium.register(id=ID, entry_point="manipctl.envs:TrackingEnv",
                           vector_entry_point="manipctl.envs:TrackingVectorEnv",
                           kwargs={"scenario": "paper", "rate_hz": 1000.0})


register()

__all__ = ["ID", "OBSERVATION", "TrackingEnv", "TrackingVectorEnv", "register"]
