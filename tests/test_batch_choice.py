"""Where a study uses the lock-step batch engine by default (``batch.batch_choice``): only
where every law is compiled, the plant is not MuJoCo and the expected saving repays the
compilation the batch engine still needs; the line says which and why. Nothing is
compiled here (the engines' compile state and estimates are set by the tests)."""

import pytest

from manipctl import engine as _engine
from manipctl.engine import engines
from manipctl.scenario import load
from manipctl.simulation import batch

PAPER = load("paper")            # 10 s at dt 1e-4: 100,000 steps a run


@pytest.fixture
def uncompiled(monkeypatch):
    """Batch engines not compiled yet, each about 90 s to compile."""
    monkeypatch.setattr(engines.Engine, "needs_compiling", lambda self: True)
    monkeypatch.setattr(_engine, "compile_estimate", lambda family: (90.0, True))


def test_a_large_study_uses_the_batch_engine(uncompiled):
    # 10,000 runs x 100,000 steps: 370 s one by one on 2 workers, 313 batches of 32 lanes
    # 110.5 s: 259 s saved > 90 s compiling
    lanes, line = batch.batch_choice(PAPER, ["ftnhc-ppc"], 10_000, 2)
    assert lanes == batch.DEFAULT_LANES
    assert "lock-step batches of 32" in line and "about 259 s saved" in line
    assert "after compiling it (about 90 s)" in line


def test_a_small_study_does_not_repay_the_compilation(uncompiled):
    # 1000 runs: 37 s one by one, 32 batches 11.3 s: 26 s saved < 90 s compiling
    lanes, line = batch.batch_choice(PAPER, ["ftnhc-ppc"], 1000, 2)
    assert lanes is None
    assert line.startswith("one run at a time: lock-step batches would save about 26 s")
    assert "--batch 32 to use them anyway" in line


def test_a_compiled_batch_engine_wins_from_a_few_batches(monkeypatch):
    monkeypatch.setattr(engines.Engine, "needs_compiling", lambda self: False)
    # 100 runs: 3.7 s one by one on 2 workers, 4 batches (2 a worker) 1.4 s
    lanes, line = batch.batch_choice(PAPER, ["ftnhc-ppc"], 100, 2)
    assert lanes == batch.DEFAULT_LANES and "after compiling" not in line


def test_a_few_runs_do_not_fill_a_batch(monkeypatch):
    """10 runs: one batch of 32 lanes (0.70 s) is slower than 10 runs on 2 workers (0.37 s),
    even with the engine compiled."""
    monkeypatch.setattr(engines.Engine, "needs_compiling", lambda self: False)
    lanes, line = batch.batch_choice(PAPER, ["ftnhc-ppc"], 10, 2)
    assert lanes is None and "would save about 0 s" in line


def test_a_python_law_runs_one_run_at_a_time(monkeypatch):
    from pathlib import Path

    from manipctl.controllers import plugins

    path = Path(__file__).parent.parent / "examples" / "laws" / "pd_gravity_python.py"
    (controller,) = plugins.laws_in(plugins.module_from_file(path)).values()
    monkeypatch.setattr(engines.Engine, "needs_compiling", lambda self: False)
    lanes, line = batch.batch_choice(PAPER, [controller], 10_000, 2)
    assert lanes is None and f"'{controller.name}' is a Python law" in line


def test_the_points_of_a_sweep_batch_together(monkeypatch):
    """Ten grid points of ten runs each: alone, ten runs do not fill a batch (above), but
    the hundred runs of one engine batch together across the points (4 batches, 2 a
    worker: 1.4 s against 3.7 s one by one)."""
    monkeypatch.setattr(engines.Engine, "needs_compiling", lambda self: False)
    points = [PAPER.with_overrides([f"ppf.rho_T={0.001 * (i + 1)!r}"]) for i in range(10)]
    lanes, line = batch.batch_choice(points, ["ftnhc-ppc"], 10, 2)
    assert lanes == batch.DEFAULT_LANES and "about 2 s saved" in line


def test_continuous_and_sampled_points_cost_two_engines(uncompiled):
    """A sampling study's continuous and 1 kHz points run on two batch engines, and the
    choice pays for compiling both (2 x 90 s); one engine is paid once whatever the number
    of its points."""
    sampled = PAPER.with_overrides(["control.rate_hz=1000"])
    lanes, line = batch.batch_choice([PAPER, sampled], ["ftnhc-ppc"], 10_000, 2)
    assert lanes == batch.DEFAULT_LANES and "after compiling it (about 180 s)" in line
    lanes, line = batch.batch_choice([sampled, sampled.with_overrides(
        ["control.rate_hz=500"])], ["ftnhc-ppc"], 10_000, 2)
    assert "after compiling it (about 90 s)" in line


def test_a_piecewise_signal_names_itself(monkeypatch):
    """A via-point disturbance (not the reference) runs one at a time, and the line says
    which signal is the table (it once always said "the reference")."""
    monkeypatch.setattr(engines.Engine, "needs_compiling", lambda self: False)
    vias = PAPER.with_overrides(['disturbance=[{type = "quintic", points = [[0.0, 0.0], '
                                 '[1.0, -1.0]], durations = [2.0]}]'])
    lanes, line = batch.batch_choice(vias, ["ftnhc-ppc"], 10_000, 2)
    assert lanes is None
    assert line.startswith("one run at a time: the disturbance is piecewise polynomial")


def test_the_line_counts_the_engines_still_to_compile(uncompiled):
    lanes, line = batch.batch_choice(PAPER, ["ftnhc-ppc", "ctc"], 100, 2)
    assert lanes is None and "not more than compiling their 2 engines (about 180 s" in line


def test_tunes_line_names_tunes_own_options(uncompiled):
    """``tune`` takes --batch/--no-batch (flags), not --batch N: its line says those (it
    once told the user "--batch 32 to use them anyway", which tune refuses)."""
    from manipctl.paper import tuning

    lanes, line = tuning.batching(PAPER, ["ftnhc-ppc", "ctc"], 200)
    assert lanes is None and line.endswith("--batch to use them anyway)")
    assert "--batch 32" not in line and "runs" not in line.split("(")[0]
    _, line = batch.batch_choice(PAPER, ["ftnhc-ppc"], 10_000, 2,
                                 words=(f"{tuning.BATCH} trials", "--batch", "--no-batch"))
    assert f"lock-step batches of {tuning.BATCH} trials" in line and "--no-batch for" in line
