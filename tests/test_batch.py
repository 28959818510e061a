"""The lock-step batch engine: each lane is the run ``simulate`` computes (up to vmath's
rounding), keeps its own status when it drops out, and does not depend on its batch; the
Monte Carlo study's --batch, its replay and its bad input.

Two batch engines are compiled for the whole file (the letter's law on the two-link arm,
continuous and sampled-data control: about a minute each on the 2-core machine)."""

import re

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl import engine
from manipctl.cli import main
from manipctl.errors import ConfigError
from manipctl.simulation import batch
from manipctl.simulation.inputs import inputs_for
from manipctl.studies import builders, replay, study

SHORT = ["sim.horizon=1.5"]
METRICS = ("max_abs_error_after_Ts", "rms_error_after_Ts", "rms_torque", "control_energy")


def drawn(runs, seed=11, overrides=SHORT):
    spec = builders.montecarlo("paper", overrides, runs=runs, seed=seed)
    return [spec.build(k)[0] for k in range(runs)]


@pytest.fixture(scope="module")
def six():
    scenarios = drawn(6)
    return scenarios, batch.simulate_many(scenarios, lanes=8)


def close(a, b, rel):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.all(np.abs(a - b) <= rel * np.maximum(np.abs(b), 1e-300))


def test_lanes_agree_with_simulate(six):
    scenarios, results = six
    for sc, lane in zip(scenarios, results, strict=True):
        ref = manipctl.simulate(sc)
        assert lane.status == ref.status == "ok"
        assert lane.q.shape == ref.q.shape and np.array_equal(lane.t, ref.t)
        assert np.max(np.abs(lane.q - ref.q)) < 1e-11
        assert np.max(np.abs(lane.tau - ref.tau)) < 1e-9 * np.max(np.abs(ref.tau))
        assert np.allclose(lane.state, ref.state, rtol=1e-9, atol=1e-12)
        for key in METRICS:
            assert close(lane.metrics[key], ref.metrics[key], 1e-9), key
        # not the same bits: vmath is not glibc (a lane copied from simulate would pass
        # the bounds above trivially)
        assert not np.array_equal(lane.q, ref.q)


def test_a_lane_does_not_depend_on_its_batch(six):
    scenarios, results = six
    k = 4
    alone = batch.simulate_many([scenarios[k]], lanes=1)[0]
    inside = results[k]
    for name in ("q", "dq", "tau", "w", "rho", "state", "final_state"):
        assert np.array_equal(getattr(alone, name), getattr(inside, name)), name
    assert alone.metrics["max_abs_error_after_Ts"] == inside.metrics[
        "max_abs_error_after_Ts"]


def test_a_lane_does_not_depend_on_its_engines_interleave(six):
    """The default engine (32 lanes) interleaves four vector iterations of its lane loops,
    the 8-lane engine none (``vectorize.interleave_for``): the same runs give the same
    bits in both (each lane's arithmetic is the same instructions, only scheduled apart)."""
    scenarios, narrow = six
    x = inputs_for(scenarios[0], None)
    assert engine.batch_engine(x.controller, x.actual.kind, x.actual.dof, False,
                               32).interleave == 4
    wide = batch.simulate_many(scenarios, lanes=32)
    for a, b in zip(wide, narrow, strict=True):
        for name in ("q", "dq", "tau", "state", "final_state"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.metrics["rms_error_after_Ts"] == b.metrics["rms_error_after_Ts"]


@pytest.mark.parametrize("lanes, count", [(8, 1), (16, 2), (24, 1), (32, 4), (40, 1),
                                          (48, 2), (64, 4), (96, 4)])
def test_the_interleave_is_the_largest_that_leaves_no_lane_in_a_remainder(lanes, count):
    from manipctl.engine.vectorize import MAX_INTERLEAVE, VECTOR_WIDTH, interleave_for

    assert interleave_for(lanes) == count
    assert lanes % (VECTOR_WIDTH * count) == 0
    assert count == MAX_INTERLEAVE or lanes % (VECTOR_WIDTH * 2 * count)


def test_a_batch_lays_out_each_lanes_grid_and_step_flags_as_its_column():
    """Lane b of the batch's grid and flags is its run's own, written in place: the grid
    goes on with its last step past its end, the flags are zero there. Two horizons give
    grids of different lengths; lanes 5-7 repeat runs 0-2."""
    scenarios = drawn(3) + drawn(2, overrides=["sim.horizon=1.2"])
    inputs = [inputs_for(s, None, record_every=20) for s in scenarios]
    first = inputs[0]
    eng = engine.batch_engine(first.controller, first.actual.kind, first.actual.dof, False, 8)
    arrays = batch.Batch(eng, inputs, 20).arrays
    assert len({x.grid.size for x in inputs}) > 1
    assert arrays["t"].shape == (max(x.grid.size for x in inputs), 8)
    for b in range(8):
        x = inputs[b % 5]
        n = x.grid.size
        assert np.array_equal(arrays["t"][:n, b], x.grid)
        assert np.allclose(np.diff(arrays["t"][n - 2:, b]), x.grid[-1] - x.grid[-2],
                           rtol=1e-9, atol=0.0)
        assert np.array_equal(arrays["flags"][:n - 1, b], x.step_flags)
        assert x.step_flags.any() and not arrays["flags"][n - 1:, b].any()


def test_lanes_that_leave_the_funnel_drop_out_with_their_own_status():
    scenarios = drawn(5)
    broken = {1, 3}
    runs = [sc.with_overrides(["faults.effectiveness.0.value=-0.97"]) if k in broken else sc
            for k, sc in enumerate(scenarios)]
    results = batch.simulate_many(runs, lanes=8)
    for k, (sc, lane) in enumerate(zip(runs, results, strict=True)):
        ref = manipctl.simulate(sc)
        assert lane.status == ref.status
        if k in broken:
            assert lane.status == "left_funnel" and lane.event is not None
            assert lane.event["step"] == ref.event["step"]
            assert lane.event["joint"] == ref.event["joint"]
            assert lane.steps_done == ref.steps_done < lane.steps
            assert lane.q.shape == ref.q.shape
        else:
            assert lane.status == "ok" and lane.steps_done == lane.steps
            # the lanes that stopped beside it changed nothing
            alone = batch.simulate_many([sc], lanes=1)[0]
            assert np.array_equal(alone.q, lane.q)


def test_sampled_data_lanes_hold_the_state_as_simulate_does():
    """Sampled-data control (its own batch engine): the held forward-Euler step of eta is
    taken at the start of the next sample, in each lane as in ``simulate``; three of these
    four runs leave the funnel at 2 kHz, each on simulate's step."""
    scenarios = drawn(4, seed=5, overrides=[*SHORT, "control.rate_hz=2000"])
    results = batch.simulate_many(scenarios, lanes=8)
    statuses = []
    for sc, lane in zip(scenarios, results, strict=True):
        ref = manipctl.simulate(sc)
        statuses.append(lane.status)
        assert lane.status == ref.status and lane.steps_done == ref.steps_done
        if ref.event is None:
            assert lane.event is None
        else:
            assert (lane.event["step"], lane.event["joint"]) == (ref.event["step"],
                                                                 ref.event["joint"])
        assert np.max(np.abs(lane.q - ref.q)) < 1e-11
        assert np.allclose(lane.state, ref.state, rtol=1e-9, atol=1e-12)
    assert set(statuses) == {"ok", "left_funnel"}


def test_runs_it_cannot_batch_go_through_simulate(monkeypatch):
    """A Python law has no batch engine: simulate_many hands its runs to simulate."""
    import importlib.util
    from pathlib import Path

    from manipctl import simulation

    # imported, not registered (the registry is the whole session's)
    path = Path(__file__).parents[1] / "examples" / "laws" / "pd_gravity_python.py"
    spec = importlib.util.spec_from_file_location("batch_test_pd_python", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    python = module.PD_GRAVITY_PYTHON
    calls = []
    real = batch.run
    monkeypatch.setattr(batch, "run",
                        lambda *a, **k: calls.append(a[1].controller) or real(*a, **k))
    sc = drawn(1, overrides=["sim.horizon=0.01"])[0]
    out = batch.simulate_many([sc], python)
    assert calls == [python] and out[0].loop == "python"
    assert not batch.batchable(simulation.prepare(sc, python))


@pytest.mark.parametrize("lanes", [0, -3, 2.5, True])
def test_a_batch_size_below_one_is_an_error(lanes):
    with pytest.raises(ConfigError, match="lanes"):
        batch.simulate_many(drawn(1), lanes=lanes)


def test_montecarlo_batch_replays_bit_for_bit(tmp_path):
    out = tmp_path / "mc"
    res = CliRunner().invoke(main, ["study", "montecarlo", "paper", "-n", "6", "--seed", "3",
                                    "--batch", "4", "--jobs", "1", "--no-figures",
                                    "--set", "sim.horizon=1.2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    df = manipctl.load_study(out)
    assert len(df) == 6 and set(df["status"]) == {"ok"}
    spec = study.load_spec(out)
    assert spec.batch == 4
    for k in (0, 5):                              # first lane of a batch, the last batch
        outcome = replay.replay(out, k)
        assert outcome["identical"], outcome["differences"]
    # a per-run study of the same draws agrees within vmath's rounding, not bit for bit
    per_run = study.run(builders.montecarlo("paper", ["sim.horizon=1.2"], runs=6, seed=3),
                        tmp_path / "per-run", jobs=1, figures=False)[0]
    other = manipctl.load_study(per_run)
    columns = [c for c in df.columns if c.startswith(("max_abs_error", "rms_torque"))]
    assert columns
    a, b = df[columns].to_numpy(float), other[columns].to_numpy(float)
    assert np.allclose(a, b, rtol=1e-9, atol=0, equal_nan=True)
    assert not np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("value, match", [
    ("0", r"--batch: must be an integer >= 1 \(got 0\)"),
    ("-2", r"--batch: must be an integer >= 1 \(got -2\)"),
    ("1000000000", r"--batch 1000000000: .* GiB of memory available; at most \d+ fit"),
])
def test_bad_batch_sizes_are_one_line_errors_and_write_nothing(tmp_path, value, match):
    """A batch that does not fit counts the lanes that exist: here a study of 10^6 runs
    (a 4-run study with the same --batch is a batch of 4, below)."""
    out = tmp_path / "mc"
    res = CliRunner().invoke(main, ["study", "montecarlo", "paper", "-n", "1000000",
                                    "--batch", value, "--jobs", "1", "--out", str(out)])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert re.search(match, lines[0]), lines[0]
    assert not out.exists()


def test_a_batch_larger_than_the_study_is_a_batch_of_its_runs():
    from manipctl.cli.study import with_batch

    spec = builders.montecarlo("paper", SHORT, runs=4, seed=0)
    chosen, line = with_batch(spec, 1_000_000_000, 1)
    assert chosen.batch == 4 and line is None


def test_the_memory_check_names_what_fits(monkeypatch):
    monkeypatch.setattr(batch, "available_memory", lambda: 10 * 2**30)
    batch.check_fits(100, 2**20, 2)                   # 200 MiB of 10 GiB: fine
    with pytest.raises(ConfigError, match=r"--batch 8000: .* at most 4096 fit"):
        batch.check_fits(8000, 2**20, 2)


def test_runs_of_the_1000_run_monte_carlo_agree_on_every_metric():
    """Runs 48-55 of `study montecarlo paper --runs 1000 --seed 0`, the whole 10 s: every
    metric of each lane within 1e-9 relative of ``simulate`` (a fault-injection pass found
    run 49's rms_error_after_Ts[1] off by 3.9e-8 with the engine before it vectorized;
    measured now: at most 1.4e-11 over runs 32-63)."""
    spec = builders.montecarlo("paper", [], runs=1000, seed=0)
    scenarios = [spec.build(k)[0] for k in range(48, 56)]
    lanes = batch.simulate_many(scenarios, lanes=8, record_every=20)
    for sc, lane in zip(scenarios, lanes, strict=True):
        ref = manipctl.simulate(sc, record_every=20)
        assert lane.status == ref.status
        compared = 0
        for key, value in ref.metrics.items():
            if key.endswith("wall_time_s") or not isinstance(value, int | float | list):
                continue
            a, b = np.asarray(lane.metrics[key], float), np.asarray(value, float)
            finite = np.isfinite(b)
            assert np.array_equal(finite, np.isfinite(a)), key
            assert close(a[finite], b[finite], 1e-9), (key, a, b)
            compared += 1
        assert compared >= 10


def test_the_comparisons_monte_carlo_column_runs_as_the_batch_choice_says(monkeypatch):
    """The comparison's Monte Carlo column is a study of the batch choice's engine: its
    spec has the chosen batch (capped at the draws), the draws' counts do not depend on
    it, and the line is in the document (the report and the command say it)."""
    from manipctl.paper import robustness
    from manipctl.scenario import load

    specs, results = [], []
    original = robustness._run
    monkeypatch.setattr(robustness, "_run",
                        lambda spec, *rest: specs.append(spec) or original(spec, *rest))
    scenario = load("paper", SHORT)
    for choice in ((32, "lock-step batches of 32 runs (here)"),
                   (None, "one run at a time (here)")):
        monkeypatch.setattr(robustness, "batch_choice", lambda *a, c=choice: c)
        results.append(robustness.run(scenario, ["ftnhc-ppc"], reference="-", draws=4,
                                      jobs=1))
    assert [s.batch for s in specs if s.kind == "montecarlo"] == [4, 0]
    assert results[0].montecarlo == results[1].montecarlo
    assert results[0].montecarlo["ftnhc-ppc"]["simulated"] == 4
    assert [r.document()["montecarlo"]["engine"] for r in results] == [
        "lock-step batches of 32 runs (here)", "one run at a time (here)"]


def test_a_sampling_study_takes_the_batch_engine_and_says_what_it_chose(tmp_path):
    base = ["study", "sampling", "paper", "--rates", "1000,2000", "-c", "ftnhc-ppc",
            "--runs", "2", "--jobs", "1", "--no-figures", "--set", "sim.horizon=1.2"]
    res = CliRunner().invoke(main, [*base, "--out", str(tmp_path / "auto")])
    assert res.exit_code == 0, res.output
    assert "manipctl: one run at a time: lock-step batches would save about 0 s" in res.output
    assert study.load_spec(tmp_path / "auto").batch == 0
    res = CliRunner().invoke(main, [*base, "--batch", "4", "--out", str(tmp_path / "b4")])
    assert res.exit_code == 0, res.output
    assert study.load_spec(tmp_path / "b4").batch == 4
    df, other = (manipctl.load_study(tmp_path / d) for d in ("b4", "auto"))
    columns = [c for c in df.columns if c.startswith("max_abs_error")]
    assert np.allclose(df[columns].to_numpy(float), other[columns].to_numpy(float),
                       rtol=1e-9, atol=0, equal_nan=True)
    assert replay.replay(tmp_path / "b4", 3)["identical"]
