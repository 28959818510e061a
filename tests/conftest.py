"""Shared fixtures: the paper scenario and its nominal, undisturbed variant."""

from __future__ import annotations

import pytest

from manipctl.scenario import load

#: The actual arm set to the nominal one, no disturbance, no faults.
NOMINAL = ("plant.actual.m1=0.4", "plant.actual.m2=1.2", "disturbance=[]",
           "faults.effectiveness=[]", "faults.additive=[]")


@pytest.fixture(scope="session")
def paper():
    return load("paper")


def nominal_scenario(*extra):
    return load("paper", [*NOMINAL, *extra])
