"""Shared fixtures: the paper scenario, its runs, and its nominal, undisturbed variant."""

from __future__ import annotations

import pytest

import manipctl
from manipctl.scenario import load

#: The actual arm set to the nominal one, no disturbance, no faults.
NOMINAL = ("plant.actual.m1=0.4", "plant.actual.m2=1.2", "disturbance=[]",
           "faults.effectiveness=[]", "faults.additive=[]")


def nominal_scenario(*extra):
    return load("paper", [*NOMINAL, *extra])


@pytest.fixture(scope="session")
def paper():
    return load("paper")


@pytest.fixture(scope="session")
def paper_result(paper):
    """The letter's Section IV run (printed model, 10 s, dt = 1e-4)."""
    return manipctl.simulate(paper)


@pytest.fixture(scope="session")
def lagrange_result(paper):
    return manipctl.simulate(paper.with_overrides(["plant.model=lagrange"]))
