"""The paper scenario end to end: funnel kept, converged, failures reported."""

import numpy as np

import manipctl


def test_paper_keeps_the_funnel(paper_result):
    m = paper_result.metrics
    assert paper_result.status == "ok" and m["horizon_reached"]
    assert m["funnel_kept"]
    assert m["first_violation_time"] is None
    assert 0 < m["min_funnel_margin"] < 0.001
    assert max(m["max_abs_error_after_Ts"]) < 0.001          # rho_T
    assert np.all(np.abs(paper_result.e) < paper_result.rho)


def test_paper_l2_ratio_and_lemma1_bound(paper_result):
    m = paper_result.metrics["law"]
    assert m["l2_gain_ratio"] < m["gamma"]
    assert m["l2_gain_ratio"] <= m["l2_lemma1_bound"]


def test_paper_is_converged_at_its_step(paper, paper_result):
    """Halving dt changes max |x1| after T_s by less than 0.1 % (issue 2)."""
    report = manipctl.convergence_check(paper, base=paper_result)
    assert report.status == ("ok", "ok")
    assert report.relative_change < 1e-3
    assert report.max_state_difference < 1e-8


def test_lagrange_plant_also_keeps_the_funnel(lagrange_result):
    assert lagrange_result.metrics["funnel_kept"]


def test_leaving_the_funnel_is_a_result(paper):
    s = paper.with_overrides(["ppf.T_s=0.05", "sim.horizon=1"])
    r = manipctl.simulate(s)
    assert r.status == "left_funnel"
    ev = r.event
    assert ev["joint"] in (1, 2) and 0 < ev["time"] < 0.05
    assert abs(ev["x1"]) >= ev["rho"] * (1 - 1e-9)
    m = r.metrics
    assert m["status"] == "left_funnel" and m["first_violation_time"] == ev["time"]
    assert not m["funnel_kept"]
    assert np.all(np.isfinite(r.q)) and r.t[-1] < ev["time"] + 1e-12


def test_divergence_is_a_result(paper):
    s = paper.with_overrides(["control.controller='ftnhc'", "control.rate_hz=10",
                              "controllers.ftnhc.k0=60.0", "sim.horizon=3"])
    r = manipctl.simulate(s)
    assert r.status == "diverged"
    assert r.metrics["status"] == "diverged"
    assert np.all(np.isfinite(r.q))


def test_chunked_run_equals_single_call(paper):
    s = paper.with_overrides(["sim.horizon=1.5"])
    a = manipctl.simulate(s)
    b = manipctl.simulate(s, progress=lambda f: None, chunks=7)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)


def test_results_are_bit_reproducible(paper):
    s = paper.with_overrides(["sim.horizon=0.5"])
    assert np.array_equal(manipctl.simulate(s).q, manipctl.simulate(s).q)


def test_to_pandas_and_plot(paper):
    r = manipctl.simulate(paper.with_overrides(["sim.horizon=0.3"]))
    df = r.to_pandas()
    assert {"q_1", "q_ref_2", "x1_1", "tau_1", "eta_2", "z_norm", "l2_ratio"} <= set(df.columns)
    assert df.index.name == "t" and len(df) == r.t.size + 1     # then the horizon's row
    figs = r.plot()
    assert len(figs) == 12                 # Figs. 1-10, the law's eta and xi
    import matplotlib.pyplot as plt

    for fig in figs:
        plt.close(fig)


def test_a_doubled_step_agrees(paper):
    """dt = 2e-4 still lands within 0.1 % of the dt = 1e-4 max error after T_s."""
    a = manipctl.simulate(paper.with_overrides(["sim.dt=2e-4"])).metrics
    b = manipctl.simulate(paper).metrics
    rel = np.abs(np.subtract(a["max_abs_error_after_Ts"], b["max_abs_error_after_Ts"]))
    assert np.all(rel / np.asarray(b["max_abs_error_after_Ts"]) < 1e-3)
