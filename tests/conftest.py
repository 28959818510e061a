"""Shared fixtures: the paper scenario, its runs, and its nominal, undisturbed variant; the
closed loops compiled side by side before a whole run of the suite."""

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


class OnePartEngine:
    """A stand-in engine that is its own one part (``engine.first_call``'s protocol): not
    compiled until a test's call says so; its recorded compile times in ``recorded``."""

    vectorized, signature = False, None

    def __init__(self, family="loop-x", title="x", controllers=()):
        self.family, self.title, self.controllers = family, title, controllers
        self.compiled, self.recorded = False, []

    @property
    def parts(self):
        return (self,)

    def needs_compiling(self):
        return not self.compiled

    def compile_estimate(self):
        return 1.0, True

    def record_compile_time(self, seconds):
        self.recorded.append(seconds)


@pytest.fixture(autouse=True, scope="module")
def registry_per_module():
    """Every test file starts from the registry as the files before it found it (a study's
    resolved scenario holds the gains of every registered law: a law that a file leaves
    registered would change the studies, and the study ids, of the files after it)."""
    from manipctl.controllers import catalog

    saved = dict(catalog._REGISTRY)
    yield
    catalog._REGISTRY.clear()
    catalog._REGISTRY.update(saved)


@pytest.fixture
def registry_as_it_was(monkeypatch):
    """The laws a test loads leave the session's registry as it was (a study's resolved
    scenario holds the gains of every registered law: a law left registered changes the
    studies of the tests after)."""
    from manipctl import controllers

    monkeypatch.setattr(controllers.catalog, "_REGISTRY", dict(controllers.catalog._REGISTRY))


@pytest.fixture
def one_part_engine():
    """``OnePartEngine``, the class: ``one_part_engine(family, title, controllers)``."""
    return OnePartEngine


@pytest.fixture(scope="session", autouse=True)
def compiled_side_by_side(request):
    """Before a run of the whole suite (not a few chosen tests): the closed loop of every
    shipped arm's plant kind and every built-in law's entry, compiled side by side on the
    machine's cores (``simulation.compile_all``), as ``compare`` does, with the batch engines
    of tests/test_batch.py. On an empty cache
    that is about half the time of compiling them one after another as the tests reach
    them; on a warm one there is nothing to do."""
    if len(request.session.items) < 200:
        return
    from manipctl import controllers
    from manipctl.errors import ManipctlError
    from manipctl.simulation import compile_all

    scenarios = []
    for name in ("paper", "panda", "planar3"):
        try:
            scenario = load(name, ["sim.horizon=0.01"])
            scenario.models()
        except ManipctlError:          # an arm whose extra is not installed: its tests skip
            continue
        scenarios.append(scenario)
    paper = scenarios[0]
    batch = [(paper, "ftnhc-ppc"),                # tests/test_batch.py's two batch engines
             (paper.with_overrides(["control.rate_hz=2000"]), "ftnhc-ppc")]
    compile_all(scenarios, controllers.names(), batch=batch, lanes=8)   # their width
