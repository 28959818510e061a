"""A run is prepared once: its law resolved, its plants built, its kernel tables made and its
budget checked once, and what that made travels down to the loop and up to the result (the
issue "Layers without circles" counted 4 budget checks, 3 resolutions and 2 plant builds per
``manipctl run``)."""

from __future__ import annotations

import collections
import contextlib

import numpy as np
import pytest

from manipctl import controllers, plants
from manipctl.cli import main
from manipctl.scenario import scenario
from manipctl.simulation import inputs


@pytest.fixture
def counted(monkeypatch):
    """Count the calls of the preparation steps, wherever they are called from."""
    calls = collections.Counter()

    def count(module, name, key=None):
        real = getattr(module, name)

        def wrapper(*args, **kwargs):
            calls[key or name] += 1
            return real(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapper)

    count(plants, "build")
    count(inputs, "check_budget", "run budget")       # the run's: steps, record, memory
    count(scenario, "check_budget", "load budget")    # the scenario's: steps only, at load
    count(scenario.Scenario, "_signal_tables", "signal tables")
    count(scenario.Scenario, "_funnel_table", "funnel table")
    real = controllers.resolve

    def resolve(controller, sc=None):
        if not isinstance(controller, controllers.Configured):  # (passed through as it is)
            calls[("resolve", getattr(controller, "name", controller))] += 1
        return real(controller, sc)

    monkeypatch.setattr(controllers, "resolve", resolve)
    return calls


@pytest.mark.parametrize("args", [["paper"], ["paper", "-c", "ctc"], ["panda"]])
def test_manipctl_run_prepares_its_run_once(counted, tmp_path, args):
    if args[0] == "panda":
        pytest.importorskip("pinocchio")        # a URDF arm: its metadata is written too
    with pytest.raises(SystemExit) as done:
        main(["run", *args, "--set", "sim.horizon=0.01", "--no-figures", "--out",
              str(tmp_path / "run")], standalone_mode=True)
    assert done.value.code == 0
    # every law's gains are resolved once: the run's, and the others' for the scenario.toml
    # written beside it (each controller's table)
    resolved = {("resolve", name): 1 for name in controllers.names()}
    assert counted == {"build": 1, "load budget": 1, "run budget": 1, "signal tables": 1,
                       "funnel table": 1, **resolved}, counted


def test_the_count_sees_a_second_preparation(counted):
    """The check can fail: a second run of the same scenario is a second run budget (its
    plants and tables, made once per scenario, are not made again)."""
    sc = scenario.load("paper", ["sim.horizon=0.01"])
    from manipctl import simulate

    simulate(sc)
    simulate(sc)
    assert counted["run budget"] == 2 and counted["build"] == 1
    assert counted["signal tables"] == 1 and counted[("resolve", "ftnhc-ppc")] == 1
    simulate(sc, "ctc")
    assert counted["run budget"] == 3 and counted[("resolve", "ctc")] == 1


def test_what_a_scenario_made_once_is_shared_or_each_callers_own():
    """The tables are made once: the funnel's (a few rows) is each caller's copy, so a
    caller that writes into it changes no later run; the signal tables are the same arrays
    for every caller, never copied (a trajectory table's may be 0.5 GB), and read-only
    where Python reads them (``signal_table``; tests/test_table_sharing.py shows the
    kernels do not write them); a scenario that differs in its gains only shares the
    plant models."""
    sc = scenario.load("paper", ["sim.horizon=0.01"])
    rho0 = sc.rho(0.0).copy()
    sc.funnel_table(2)[:, 1] = 99.0
    assert np.array_equal(sc.rho(0.0), rho0)
    assert sc.signal_tables(2)["reference"] is sc.signal_tables(2)["reference"]
    with pytest.raises(ValueError, match="read-only"):
        sc.signal_table("reference", 2)[:] = 0.0
    gains = sc.gains("ctc")
    other = sc.with_controllers({**sc.controllers, "ctc": gains.__class__(kp=9.0)})
    assert other.models() is sc.models() and other.gains("ctc").kp == 9.0
    assert sc.gains("ctc") == gains                  # its own resolution, not the other's


def test_simulate_refuses_arguments_its_prepared_inputs_would_ignore():
    sc = scenario.load("paper", ["sim.horizon=0.01"])
    prepared = inputs.inputs_for(sc)
    from manipctl import simulate

    assert simulate(sc, inputs=prepared).steps == 100
    with pytest.raises(TypeError, match="inputs= were prepared with their own controller"):
        simulate(sc, "ctc", inputs=prepared)
    with pytest.raises(TypeError, match="inputs= were prepared"):
        simulate(sc, refine=2, inputs=prepared)


def test_a_first_call_tries_only_the_law_that_runs(monkeypatch, one_part_engine):
    """An engine's first call tries the law being run on that law's arguments (a
    neighbour with other gains would fail on them), and only while something compiles."""
    from manipctl import engine
    from manipctl.engine import compiling

    tried = []
    monkeypatch.setattr(compiling, "check_law", lambda law, args: tried.append((law, args)))

    eng = one_part_engine("law-first", "two laws", ("first", "second"))

    def call():
        eng.compiled = True

    made = []
    engine.first_call(eng, call, law="second", law_args=lambda: made.append(1) or "args",
                      on_compile=lambda e: contextlib.nullcontext())
    assert tried == [("second", "args")] and made == [1]
    engine.first_call(eng, call, law="second", law_args=lambda: made.append(1))
    assert made == [1], "a compiled engine makes no trial arguments"
