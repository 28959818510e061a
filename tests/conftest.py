import pytest

import manipctl


@pytest.fixture(scope="session")
def paper():
    return manipctl.load_scenario("paper")


@pytest.fixture(scope="session")
def paper_result(paper):
    """The letter's Section IV run (printed model, 10 s, dt = 1e-4)."""
    return manipctl.simulate(paper)


@pytest.fixture(scope="session")
def lagrange_result(paper):
    return manipctl.simulate(paper.with_overrides(["plant.model=lagrange"]))
