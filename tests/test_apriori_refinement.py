"""The 'a-priori' claim's step-refinement column: a specification the letter's law misses is
run again at dt/2 and dt/4; an exit that stays while the peak torque grows without bound is
the continuous law's need for unbounded torque, an exit that moves is the integrator's."""

from __future__ import annotations

from manipctl.paper import checks, robustness
from manipctl.scenario import load


def test_at_ts_half_a_second_the_exit_stays_and_the_peak_torque_grows():
    """The issue's finding: at T_s = 0.5 s the run leaves the funnel at 0.1089 s whatever
    dt, while its peak torque grows as dt shrinks (17.5, 56, 110 kN m)."""
    rows = robustness.refined(load("paper"), "ftnhc-ppc", 0.001, 0.5)
    assert [r["dt"] for r in rows] == [1e-4, 5e-5, 2.5e-5]
    assert all(r["status"] == "left_funnel" for r in rows)
    assert max(r["exit"] for r in rows) - min(r["exit"] for r in rows) <= 2e-4
    assert abs(rows[0]["exit"] - 0.1089) < 1e-3
    peaks = [r["peak"] for r in rows]
    assert peaks[0] > 1e4 and peaks[1] > 1.5 * peaks[0] and peaks[2] > 1.5 * peaks[1]
    column, note = checks.step_refinement("rho_T=0.001, T_s=0.5", rows)
    assert column.startswith("step refinement (dt, dt/2, dt/4): exit 0.109 / 0.109 / 0.109 s")
    assert note.endswith("the continuous law needs unbounded torque there")


def _rows(exits, peaks):
    return [{"dt": 1e-4 / k, "status": "left_funnel", "exit": e, "peak": p}
            for k, e, p in zip((1, 2, 4), exits, peaks, strict=True)]


def test_the_verdict_says_which_limit_the_refinement_shows():
    law = checks.step_refinement("x", _rows([0.1089] * 3, [1.75e4, 5.6e4, 1.1e5]))[1]
    moves = checks.step_refinement("x", _rows([0.1089, 0.2, 0.4], [1e3, 1e3, 1e3]))[1]
    stays = checks.step_refinement("x", _rows([0.1089] * 3, [1e3, 1.1e3, 1.2e3]))[1]
    assert "unbounded torque" in law and "unbounded" not in moves + stays
    assert "the integrator's limit" in moves and "the law's own result" in stays
    assert checks.step_refinement("x", []) == ("", "")
    # runs stopped at their first step: no peak to compare, no sentence, no error
    column, note = checks.step_refinement("x", _rows([1e-4] * 3, [None] * 3))
    assert note == "" and column.endswith("peak |tau| - / - / - N m")
    # in the verdict: the column in the values, the sentence in the detail
    item = {"rho_T": 0.001, "T_s": 0.5, "refined": _rows([0.1089] * 3, [1.75e4, 5.6e4, 1.1e5]),
            "metrics": {"status": "left_funnel", "horizon_reached": False,
                        "first_violation": {"time": 0.1089, "joint": 1},
                        "first_violation_time": 0.1089,
                        "max_abs_error_after_Ts": [None, None]}}
    from manipctl.paper.verdicts import Evidence

    v = checks.prescribed_accuracy(Evidence(model="printed", controllers={},
                                            apriori=[item]))
    assert v.verdict == checks.FAILS
    assert "step refinement (dt, dt/2, dt/4)" in v.values["rho_T=0.001, T_s=0.5"]
    assert "Step refinement: at rho_T=0.001, T_s=0.5 the run leaves the funnel at 0.109 s" \
        in v.detail and "unbounded torque there" in v.detail
