"""A run that stops at its very first step (or records one instant, or nothing) is a result
like any other: its metrics are written with its status, and every figure is drawn, the run
without a curve and its legend entry saying where it stopped, never a crash."""

from __future__ import annotations

import json

import matplotlib
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from manipctl import figures, simulate, style  # noqa: E402
from manipctl.output import write_run  # noqa: E402
from manipctl.scenario import load  # noqa: E402

#: ppc-br2014 with a huge k1 diverges at t = 0: it records nothing
AT_ONCE = ["sim.horizon=1.0", "controllers.ppc-br2014.k1=1000"]
#: ppc-br2014 with the gains shipped before issue 11 (an inner loop too slow for the funnel,
#: which its design rule now rejects) diverges at t = 0.768 s
SLOW = ["sim.horizon=1.0", *(f"controllers.ppc-br2014.{k}={v}" for k, v in (
    ("k1", 2.0), ("k2", 300.0), ("rho2_0", 10.0), ("rho2_inf", 1.0), ("l2", 1.0)))]


@pytest.fixture(scope="module")
def runs():
    sc = load("paper", ["sim.horizon=1.0"])
    empty = simulate(load("paper", AT_ONCE), "ppc-br2014")
    # a disturbance of 1e200 N m from 2.5 ms: 25 steps, one instant recorded of every 50
    one = simulate(load("paper", ["sim.horizon=1.0", "sim.record_every=50",
                                  'disturbance=[{type="constant", value=1e200, '
                                  'start=0.0025}]']), "ctc")
    return {"ok": simulate(sc, "ftnhc-ppc"), "stopped": simulate(load("paper", SLOW), "ppc-br2014"),
            "empty": empty, "one": one}


def labels_of(fig):
    return [t.get_text() for lg in fig.legends for t in lg.get_texts()] + [
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def test_the_runs_are_what_the_tests_need(runs):
    assert runs["empty"].status == "diverged" and runs["empty"].t.size == 0
    assert runs["empty"].steps_done == 0 and runs["empty"].event["time"] == 0.0
    assert runs["one"].status == "diverged" and runs["one"].t.size == 1
    assert runs["stopped"].status == "diverged" and runs["stopped"].t.size > 2


@pytest.mark.parametrize("order", [("ok", "stopped", "empty"), ("empty", "ok"),
                                   ("one", "stopped", "ok"), ("empty",), ("one",),
                                   ("empty", "one")])
def test_every_figure_is_drawn_whatever_the_runs_recorded(runs, order):
    chosen = [runs[k] for k in order]
    figs = figures.letter_figures(chosen)
    assert len(figs) == 10 + 2 * ("ok" in order)       # ftnhc-ppc's eta and xi figures
    for k, fig in enumerate(figs):
        text = " ".join(labels_of(fig))
        if "empty" in order and k < 10:     # it ends after the step that blew up (its law,
            # ppc-br2014, declares no state: the figures after the tenth are ftnhc-ppc's)
            assert "ppc-br2014 (stopped at 0.0001 s)" in text
        plt.close(fig)


def test_a_panel_without_any_curve_says_so_on_the_scenarios_time_axis(runs):
    fig = figures.errors([runs["empty"]], [0])
    ax = fig.axes[0]
    assert ax.get_xlim() == (0.0, 1.0)
    assert any("no curve" in t.get_text() for t in ax.texts)
    plt.close(fig)
    # with a run that recorded, the funnel and the reference come from it, whichever is first
    fig = figures.tracking([runs["empty"], runs["ok"]], [0])
    dashed = [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "--"
              and ln.get_color() == style.REFERENCE]              # q_d, not a law's dashes
    assert len(dashed) == 1 and len(dashed[0].get_xdata()) > 2
    assert not fig.axes[0].texts
    plt.close(fig)


def test_a_short_horizon_with_one_record_is_not_a_stopped_run():
    r = simulate(load("paper", ["sim.horizon=0.001", "sim.record_every=20"]))
    assert r.horizon_reached and r.t.size == 1
    assert figures.stopped_at(r) is None


def test_a_run_that_stopped_at_once_writes_its_metrics_and_figures(runs, tmp_path):
    r = runs["empty"]
    out = tmp_path / "run"
    write_run(out, r.scenario, [r], csv=True, dpi=40)
    m = json.loads((out / "metrics.json").read_text())["controllers"]["ppc-br2014"]
    assert m["status"] == "diverged" and m["event"]["time"] == 0.0 and m["event"]["joint"]
    assert len(list((out / "figures").glob("*.png"))) == 10
    assert (out / "timeseries.npz").is_file()
    files = r.plot(tmp_path / "plot")                 # the Python API's figures too
    assert len(files) == 10
