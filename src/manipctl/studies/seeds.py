"""Per-run seeds: derived from the study seed and the draw index, never from the order in
which runs happen to execute, so run k can be replayed alone and gives the same numbers
serially, on local processes or on a cluster.

    seed sequence of draw k = numpy SeedSequence([study_seed, k])

Layer: ``manipctl.studies``, its bottom; imports only numpy. Used by ``spec``.
"""

from __future__ import annotations

import numpy as np


def sequence(study_seed: int, draw: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(study_seed), int(draw)])


def generator(study_seed: int, draw: int) -> np.random.Generator:
    """The random generator of draw ``draw`` (parameters, fault times, initial state)."""
    return np.random.default_rng(sequence(study_seed, draw))


def run_seed(study_seed: int, draw: int) -> int:
    """A 32-bit integer seed of draw ``draw``: stored with the run and used as the
    scenario's ``control.seed`` (measurement noise) for that draw."""
    return int(sequence(study_seed, draw).generate_state(1, np.uint32)[0])
