"""Work and memory are bounded before anything is allocated (issue 12, class 3): the
controller rate by the step, the steps of a run (its sampled grid included), its record
by this machine's available memory, a study's runs, total work and trajectories; each
refusal is one ConfigError line that says what would fit."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from manipctl import simulate, simulation
from manipctl.cli import main
from manipctl.errors import ConfigError
from manipctl.scenario import budget as budget_module
from manipctl.scenario import load
from manipctl.simulation import inputs as inputs_module
from manipctl.studies import builders, spec


def one_line_error(args, match, tmp_path):
    out = tmp_path / "never"
    res = CliRunner().invoke(main, [*args, "--out", str(out)])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and lines[0].startswith("error:") and match in lines[0], lines
    assert not out.exists()
    return lines[0]


# ---------------------------------------------------------------------- the steps
@pytest.mark.parametrize("overrides", [
    ["sim.horizon=1.0"],                                   # the faults' switch times
    ["sim.horizon=0.37", "sim.dt=3e-4"],
    ["sim.horizon=1.0", "control.rate_hz=1000"],           # a period of 10 steps
    ["sim.horizon=1.0", "control.rate_hz=3000"],           # 3.33 steps per period
    ["sim.horizon=0.5", "control.rate_hz=7000", "sim.dt=1e-4"],
    ["sim.horizon=0.2", "control.rate_hz=10000"],          # one step per period
    ["sim.horizon=0.31", "control.rate_hz=333", "sim.dt=7e-4"],
])
@pytest.mark.parametrize("refine", [1, 2])
def test_the_steps_are_counted_without_building_the_grid(overrides, refine):
    sc = load("paper", overrides)
    built = simulation.prepare(sc, refine=refine).grid.size - 1
    counted = simulation.grid_steps(sc, sc.sim.dt, refine)
    if sc.control.rate_hz is None:
        assert counted == built
    else:          # an upper bound: at most one step more per breakpoint (and the last one)
        assert built <= counted <= built + refine * (len(sc.breakpoints()) + 1)


def test_a_rate_faster_than_the_step_is_refused_and_the_limit_said():
    load("paper", ["control.rate_hz=10000"])                 # 1 / sim.dt: one step a sample
    with pytest.raises(ConfigError, match=r"control.rate_hz: 1e\+07 Hz samples faster than "
                                          r"the step sim.dt = 0.0001 s can follow \(at most "
                                          r"10000 Hz\)"):
        load("paper", ["control.rate_hz=1e7"])


@pytest.mark.parametrize("rate", ["1e7", "1e8", "20000"])
def test_the_rate_on_the_command_line(rate, tmp_path):
    one_line_error(["run", "paper", "--set", f"control.rate_hz={rate}"], "control.rate_hz",
                   tmp_path)
    line = one_line_error(["study", "sampling", "paper", "--rates", f"500,{rate}"],
                          "control.rate_hz: ", tmp_path)
    assert line.startswith(f"error: grid point control.rate_hz={float(rate):.0f}: ")


def test_the_step_cap_names_the_horizon_and_the_step_and_counts_the_samples():
    with pytest.raises(ConfigError, match=r"^sim.horizon / sim.dt: 6000 s in steps of 0.0001 "
                                          r"s is 6e\+07 steps, more than the 5e\+07"):
        load("paper", ["sim.horizon=6000"])
    # 4e7 steps of dt, but at 7 kHz each period takes 2 steps: 5.6e7 steps
    load("paper", ["sim.horizon=4000"])
    with pytest.raises(ConfigError, match=r"sim.horizon / sim.dt: .* \(and samples at 7000 "
                                          r"Hz\) is 5.6e\+07 steps"):
        load("paper", ["sim.horizon=4000", "control.rate_hz=7000"])
    sc = load("paper")
    with pytest.raises(ConfigError, match=r"^sim.horizon / dt: 10 s in steps of 1e-09 s"):
        simulate(sc, dt=1e-9)
    with pytest.raises(ConfigError, match=r"divided by 8"):
        simulate(load("paper", ["sim.horizon=1000"]), refine=8)


# ---------------------------------------------------------------------- memory
@pytest.fixture
def small_machine(monkeypatch):
    """A machine with 40 MB available; a simulation that starts fails the test."""
    monkeypatch.setattr(budget_module, "available_memory", lambda: 40_000_000)

    def refuse(*args, **kwargs):
        raise AssertionError("the grid was built before the budget was checked")

    return refuse


def test_a_record_that_does_not_fit_is_refused_before_anything_is_allocated(
        small_machine, monkeypatch):
    sc = load("paper")                     # 1e5 steps of 18 recorded values: about 60 MB
    budget = simulation.check_budget(sc, memory=False)
    assert budget.steps == 100_000 and budget.records == 100_000 and budget.values == 18
    monkeypatch.setattr(inputs_module, "time_grid", small_machine)
    with pytest.raises(ConfigError) as err:
        simulate(sc)
    message = str(err.value)
    assert message.startswith("sim.record_every: 1e+05 steps recording 1e+05 instants of "
                              "18 values (sim.record_every = 1) need about")
    assert "(20 MB, half of the 40 MB available)" in message
    fit = int(message.split("set sim.record_every = ")[1].split()[0])
    assert 1 < fit < 10
    # the advice fits, and one less does not
    simulation.check_budget(sc.with_overrides([f"sim.record_every={fit}"]))
    with pytest.raises(ConfigError):
        simulation.check_budget(sc.with_overrides([f"sim.record_every={fit - 1}"]))
    # the Python argument is named as such
    with pytest.raises(ConfigError, match=r"^record_every: .*set record_every = "):
        simulate(sc, record_every=1)


def test_a_grid_that_alone_does_not_fit_says_so(monkeypatch):
    monkeypatch.setattr(budget_module, "available_memory", lambda: 1_000_000)
    with pytest.raises(ConfigError, match=r"the grid alone takes 4.8 MB: shorten "
                                          r"sim.horizon or lengthen sim.dt"):
        simulation.check_budget(load("paper"))


def test_the_estimate_bounds_what_a_run_holds():
    """The record and its columns as the run makes them: never more than estimated."""
    sc = load("paper", ["sim.horizon=0.5", 'control.controller="ftnhc-ppc"'])
    b = simulation.check_budget(sc)
    r = simulate(sc)
    assert r.t.size == b.records
    assert b.values == 7 * 2 + 2 * len(r.law_signals) + r.state.shape[1]
    assert len(r.columns()) <= b.columns
    assert b.output >= sum(np.asarray(c).nbytes for c in r.columns().values())


def test_the_command_line_refuses_a_run_too_big_for_the_machine(small_machine, tmp_path,
                                                                monkeypatch):
    monkeypatch.setattr(inputs_module, "time_grid", small_machine)
    one_line_error(["run", "paper"], "set sim.record_every = ", tmp_path)


# ---------------------------------------------------------------------- studies
def test_a_study_with_too_many_runs_is_refused_before_building_them(tmp_path, monkeypatch):
    line = one_line_error(["study", "montecarlo", "paper", "--runs", "10000000"],
                          "study: 1 grid points x 10000000 draws x 1 controllers is 1e+07 runs",
                          tmp_path)
    assert "use fewer --runs" in line
    # a sweep's grid is counted before its points are enumerated (4e6 points)
    monkeypatch.setattr(builders.itertools, "product", small_machine_error)
    values = ",".join(str(v) for v in range(1, 2001))
    one_line_error(["study", "sweep", "paper", "--grid", f"ppf.rho0={values}", "--grid",
                    f"ppf.kappa={values}"], "4e+06 runs", tmp_path)


def small_machine_error(*args):
    raise AssertionError("the grid points were enumerated before they were counted")


def test_a_study_whose_total_work_is_absurd_is_refused(tmp_path):
    one_line_error(["study", "montecarlo", "paper", "--runs", "200000", "--set",
                    "sim.horizon=1000"], "study: the study's 200000 runs take 2e+12 steps",
                   tmp_path)


def test_a_study_whose_trajectories_do_not_fit_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(budget_module, "available_memory", lambda: 400_000_000)
    with pytest.raises(ConfigError, match=r"study: the error trajectories of 50000 runs "
                                          r"\(2 joints, 501 instants each\) need 0.401 GB, "
                                          r"more than this machine can spare \(0.2 GB\); use "
                                          r"at most 24950 runs"):
        builders.montecarlo("paper", ["sim.horizon=0.1"], runs=50_000)
    assert spec.MAX_RUNS == 10**6


def test_a_study_checks_the_budget_of_every_point_with_its_record(monkeypatch):
    monkeypatch.setattr(budget_module, "available_memory", lambda: 40_000_000)
    builders.sweep("paper", [], grid_items=["ppf.rho0=1.5,2"])     # records every 20th step
    with pytest.raises(ConfigError, match=r"^grid point ppf.rho0=1.5: --record-every: .*"
                                          r"set --record-every = \d"):
        builders.sweep("paper", [], grid_items=["ppf.rho0=1.5,2"], record_every=1)


def test_run_refuses_a_run_too_big_before_its_progress_bar(small_machine, tmp_path,
                                                            monkeypatch):
    """On a terminal the bar would leave a blank line above the error."""
    from manipctl.cli import run as run_cli

    monkeypatch.setattr(run_cli, "progress", small_machine)
    one_line_error(["run", "paper", "--set", "sim.horizon=50"], "the grid alone takes 24 MB",
                   tmp_path)
