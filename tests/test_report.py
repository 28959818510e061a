"""The report generator: claims as named checks on metrics dictionaries, and the two
renderings of one document."""

from __future__ import annotations

import base64

import pytest

from manipctl.paper import claims as C
from manipctl.paper.document import Bullets, Heading, Image, Para, Table, to_html, to_markdown

#: the letter's own metrics of a run of its law (metrics.json "law")
LAW = ("l2_gain_ratio", "gamma", "l2_lemma1_bound", "l2_ratio_above_gamma_until",
       "l2_ratio_exceeds_bound_at", "z_rms", "z_rms_after_Ts")


def m(**kw):
    base = {"status": "ok", "outcome": "ok", "horizon_reached": True,
            "first_violation_time": None, "min_funnel_margin": 5e-4, "event": None,
            "max_abs_error_after_Ts": [4e-4, 2e-4], "rms_error_after_Ts": [1e-4, 1e-4],
            "settling_time": [0.7, 0.7], "time_within_2rhoT": [0.8, 0.8],
            "max_abs_torque": [70.0, 60.0],
            "peak_torque_time": [0.48, 0.5],
            "control_energy": [1e4, 1e3], "control_energy_transient": [2e3, 1e2],
            "control_energy_steady": [8e3, 9e2], "torque_tv_rate": [100.0, 100.0],
            "max_abs_error_fault_window": [4e-4, 2e-4], "fault_onsets": [0.8, 1.0],
            "law": {"l2_gain_ratio": 0.5, "gamma": 0.8, "l2_lemma1_bound": 1.2,
                    "l2_ratio_above_gamma_until": None, "l2_ratio_exceeds_bound_at": None,
                    "z_rms": 0.7, "z_rms_after_Ts": 0.5}}
    base["law"] = {**base["law"], **{k: v for k, v in kw.items() if k in LAW}}
    base.update({k: v for k, v in kw.items() if k not in LAW})
    return base


def left(t=0.3, joint=1, **kw):
    """A run of a law without a barrier that left the funnel at t and ran on."""
    return m(status="left_funnel", outcome="left_funnel", first_violation_time=t,
             event={"time": t, "joint": joint}, **kw)


def diverged(t=0.77, joint=1):
    return m(status="diverged", outcome="diverged", horizon_reached=False,
             event={"time": t, "joint": joint}, max_abs_error_after_Ts=[None, None],
             settling_time=[None, None], max_abs_error_fault_window=[None, None])


RIVAL = left(settling_time=[None, 2.0], time_within_2rhoT=[None, 2.0],
             max_abs_error_after_Ts=[0.2, 0.1],
             max_abs_error_fault_window=[0.2, 0.1], control_energy_transient=[2.5e3, 1e2],
             control_energy_steady=[8e3, 9e2])

#: the robustness evidence of a letter's law that passes everything
ROBUST = {"long_run": m(), "montecarlo": {"ftnhc-ppc": {"kept": 100, "simulated": 100}},
          "ladder": {10000.0: m(), 1000.0: m(), 500.0: m()},
          "apriori": [{"rho_T": r, "T_s": t, "metrics": m()} for r in (0.001, 0.01, 0.05)
                      for t in (0.5, 1.0, 2.0)]}


def ev(ref=None, others=None, gamma=None, **robust):
    ctrl = {"ftnhc-ppc": ref or m()}
    ctrl.update(others or {"ftnhc": RIVAL})
    return C.Evidence(model="printed", controllers=ctrl, gamma=gamma or {},
                      **{**ROBUST, **robust})


def verdict(key, evidence):
    claim = next(c for c in (*C.CLAIMS, *C.CONSISTENCY) if c.key == key)
    return claim.check(evidence)


def test_every_claim_is_named_once_and_has_metric_and_rule():
    keys = [c.key for c in (*C.CLAIMS, *C.CONSISTENCY)]
    assert len(keys) == len(set(keys))
    assert {"funnel", "a-priori", "faster", "effort", "l2", "gamma-z", "gamma-effort",
            "faults", "superior"} == {c.key for c in C.CLAIMS}
    assert {"l2-lemma1", "chen-dissipation"} == {c.key for c in C.CONSISTENCY}
    for c in (*C.CLAIMS, *C.CONSISTENCY):
        assert c.metric and c.rule and c.statement and c.where


def test_funnel_claim_fails_on_any_exit_and_caveats_on_robustness():
    assert verdict("funnel", ev()).verdict == C.HOLDS
    v = verdict("funnel", ev(ref=left(0.5)))
    assert v.verdict == C.FAILS and "left the funnel at t = 0.5 s (joint 1)" in v.detail
    v = verdict("funnel", ev(long_run=left(23.1)))
    assert v.verdict == C.FAILS and "40 s" in v.detail and "23.1" in v.detail
    v = verdict("funnel", ev(long_run=left(23.1), long_run_fine=left(23.2)))
    assert v.verdict == C.FAILS and "half the step" in v.detail
    v = verdict("funnel", ev(long_run=left(36.7, final_adaptive_gain=[3.8e4, 3.7e4]),
                             long_run_fine=m()))
    assert v.verdict == C.CAVEAT and "keeps it at half the step" in v.detail
    assert "eta = 3.8e+04" in v.detail
    v = verdict("funnel", ev(montecarlo={"ftnhc-ppc": {"kept": 97, "simulated": 100}}))
    assert v.verdict == C.CAVEAT and "3 of 100 Monte Carlo draws" in v.detail
    v = verdict("funnel", ev(ladder={10000.0: m(), 1000.0: left(3.3153), 500.0: left(1.2)}))
    assert v.verdict == C.CAVEAT and "up to 1000 Hz" in v.detail and "3.315" in v.detail
    assert verdict("funnel", ev(ref=m(min_funnel_margin=1e-5))).verdict == C.CAVEAT
    v = verdict("funnel", ev(montecarlo={}, ladder={}, long_run=None))
    assert v.verdict == C.CAVEAT and "not checked: Monte Carlo" in v.detail


def test_a_diverged_run_is_never_said_to_have_left():
    v = verdict("funnel", ev(others={"ppc-br2014": diverged(0.7683, 2)}))
    text = v.values["ppc-br2014"]
    assert text.startswith("diverged at t = 0.7683 s (joint 2)") and "left" not in text
    assert "left the funnel at t = 0.3 s (joint 1)" in verdict("funnel", ev()).values["ftnhc"]


def test_a_priori_claim_varies_the_specification():
    assert verdict("a-priori", ev()).verdict == C.HOLDS
    bad = [dict(x) for x in ROBUST["apriori"]]
    bad[1] = {"rho_T": 0.001, "T_s": 1.0, "metrics": left(0.9)}
    v = verdict("a-priori", ev(apriori=bad))
    assert v.verdict == C.FAILS and "rho_T=0.001, T_s=1" in v.detail
    bad[1] = {"rho_T": 0.01, "T_s": 1.0, "metrics": m(max_abs_error_after_Ts=[0.012, 1e-3])}
    v = verdict("a-priori", ev(apriori=bad))
    assert v.verdict == C.FAILS and "rho_T=0.01, T_s=1" in v.detail
    # the old check's blind spot: the letter's run left the funnel, errors below rho_T
    blind = [{"rho_T": 0.001, "T_s": 1.0, "metrics": left(0.9, max_abs_error_after_Ts=[5e-4,
                                                                                   2e-4])}]
    assert verdict("a-priori", ev(apriori=blind)).verdict == C.FAILS
    assert verdict("a-priori", ev(apriori=[])).verdict == C.CAVEAT


def test_faster_claim_is_symmetric_on_a_measure_the_funnel_does_not_decide():
    assert verdict("faster", ev()).verdict == C.HOLDS
    quick = ev(others={"ctc": m(time_within_2rhoT=[0.5, 0.6])})
    v = verdict("faster", quick)
    assert v.verdict == C.FAILS and "ctc" in v.detail
    # within 5 % either way is a caveat: a rival 2 % faster no longer fails it, the letter's
    # law 2 % faster no longer holds
    for t in (0.784, 0.816):
        close = ev(others={"ctc": m(time_within_2rhoT=[t, 0.6])})
        assert verdict("faster", close).verdict == C.CAVEAT, t
    # the settling band (0.01 rad) is not the measure: same 0.7 s settling, 0.8 s vs 0.9 s
    apart = ev(others={"ctc": m(settling_time=[0.7, 0.7], time_within_2rhoT=[0.9, 0.9])})
    assert verdict("faster", apart).verdict == C.HOLDS
    stopped = ev(others={"ppc-br2014": {**diverged(), "time_within_2rhoT": [0.3, 0.3]}})
    v = verdict("faster", stopped)
    assert v.verdict == C.NOT_CHECKED and "not compared" in v.values["ppc-br2014"]
    never = ev(others={"ctc": m(time_within_2rhoT=[None, 0.6])})
    assert verdict("faster", never).values["ctc"] == "never within 2 rho_T"


def test_effort_claim_judges_both_windows_against_the_funnel_keepers():
    keepers = {k: m() for k in ("a", "b")}
    assert verdict("effort", ev(others=keepers)).verdict == C.HOLDS
    lean = {k: m(control_energy_transient=[1e3, 1e2], control_energy_steady=[4e3, 4e2])
            for k in ("a", "b", "c")}
    assert verdict("effort", ev(others=lean)).verdict == C.FAILS
    transient_only = {k: m(control_energy_transient=[1e3, 1e2]) for k in ("a", "b", "c")}
    v = verdict("effort", ev(others=transient_only))
    assert v.verdict == C.CAVEAT and "one window" in v.detail
    assert "peak 70 N m (joint 1) at t = 0.48 s" in v.detail      # the instant from the data
    # laws that left the funnel are not the yardstick: lean ones that left do not fail it
    gone = {k: left(control_energy_transient=[1e2, 1e1], control_energy_steady=[4e2, 4e1])
            for k in ("a", "b", "c")}
    v = verdict("effort", ev(others={**gone, "d": m()}))
    assert v.verdict == C.HOLDS and "Not compared (did not keep the funnel): a" in v.detail
    assert verdict("effort", ev(others=gone)).verdict == C.NOT_CHECKED
    # one family counts once: two lean members of one family against one heavy other law
    fam = {"x": m(family="f", control_energy_transient=[1e2, 1e1]),
           "y": m(family="f", control_energy_transient=[1e2, 1e1]),
           "z": m(family="z", control_energy_transient=[8e3, 1e3])}
    # over families the transient median is that of (110, 9000) = 4555 (holds); counting
    # x and y apart it would be 110, and the letter's 2100 twenty times it (a caveat)
    assert verdict("effort", ev(others=fam)).verdict == C.HOLDS


def test_l2_raw_claim_on_two_horizons():
    assert verdict("l2", ev()).verdict == C.HOLDS
    early = ev(ref=m(l2_ratio_above_gamma_until=3.4))
    assert verdict("l2", early).verdict == C.CAVEAT
    gam = {0.2: m(gamma=0.2, l2_gain_ratio=0.214, l2_ratio_above_gamma_until=10.0)}
    v = verdict("l2", ev(gamma=gam))
    assert v.verdict == C.FAILS and "gamma=0.2" in v.detail and "not checked" in v.detail
    # below gamma from 11.1 s on a 20 s run: the verdict depends on the horizon
    long = {0.2: m(gamma=0.2, l2_gain_ratio=0.18, l2_ratio_above_gamma_until=11.1)}
    v = verdict("l2", ev(gamma=gam, gamma_long=long))
    assert v.verdict == C.CAVEAT and "depends on the horizon" in v.detail
    assert "11.1 s" in v.detail
    still = {0.2: m(gamma=0.2, l2_gain_ratio=0.205, l2_ratio_above_gamma_until=20.0)}
    v = verdict("l2", ev(gamma=gam, gamma_long=still))
    assert v.verdict == C.FAILS and "at 20 s" in v.detail


def test_gamma_claims_need_monotonicity():
    mono = {0.2: m(z_rms=0.3, z_rms_after_Ts=0.1, max_abs_torque=[200.0, 1.0],
                   control_energy=[3e4, 0.0]),
            0.8: m(z_rms=0.7, z_rms_after_Ts=0.5, max_abs_torque=[80.0, 1.0],
                   control_energy=[1e4, 0.0]),
            1.6: m(z_rms=0.8, z_rms_after_Ts=0.6, max_abs_torque=[70.0, 1.0],
                   control_energy=[0.9e4, 0.0])}
    assert verdict("gamma-z", ev(gamma=mono)).verdict == C.HOLDS
    assert verdict("gamma-effort", ev(gamma=mono)).verdict == C.HOLDS
    bumpy = dict(mono)
    bumpy[0.8] = m(z_rms=0.9, z_rms_after_Ts=0.9, max_abs_torque=[60.0, 1.0],
                   control_energy=[0.8e4, 0.0])
    assert verdict("gamma-z", ev(gamma=bumpy)).verdict == C.FAILS
    v = verdict("gamma-effort", ev(gamma=bumpy))
    assert v.verdict == C.CAVEAT
    assert "not monotone" in v.detail and "smallest gamma costs the most" in v.detail
    assert "peak x2.86" in v.detail                          # 200 / 70 N m
    worse = dict(bumpy)
    worse[1.6] = m(max_abs_torque=[300.0, 1.0], control_energy=[5e4, 0.0])
    assert verdict("gamma-effort", ev(gamma=worse)).verdict == C.FAILS


def test_faults_claim_is_the_fault_sensitivity():
    """The window's error with the faults over the same window without them: the letter's
    3.06e-4 rad without faults and 4.55e-4 with them is a sensitivity of 1.49."""
    ref = m(max_abs_error_fault_window=[4.55e-4, 2.04e-4])
    rival = {"ntsm-feng2002": m(max_abs_error_fault_window=[6.6e-5, 3.9e-5])}
    # smaller error with faults, but the faults move it more: ratio 6.6e-5/2e-5 = 3.3
    clean = {"ftnhc-ppc": [3.06e-4, 1.5e-4], "ntsm-feng2002": [2e-5, 1e-5]}
    v = verdict("faults", ev(ref=ref, others=rival, faultless=clean))
    assert v.verdict == C.HOLDS and "1.49" in v.detail and "3.3" in v.detail
    calm = {**clean, "ntsm-feng2002": [6.0e-5, 3.9e-5]}            # sensitivity 1.1
    v = verdict("faults", ev(ref=ref, others=rival, faultless=calm))
    assert v.verdict == C.FAILS and "ntsm-feng2002" in v.detail
    near = {**clean, "ntsm-feng2002": [5.0e-5, 3.9e-5]}            # sensitivity 1.32
    assert verdict("faults", ev(ref=ref, others=rival, faultless=near)).verdict == C.CAVEAT
    assert verdict("faults", ev(ref=left(1.2), faultless=clean)).verdict == C.FAILS
    assert verdict("faults", ev(ref=ref, others=rival)).verdict == C.NOT_CHECKED
    # a law that left the funnel is not the yardstick: its error is its tracking failure,
    # which the faults barely move (sensitivity 1.0 here)
    lost = {"ctc": left(max_abs_error_fault_window=[0.2, 0.1])}
    v = verdict("faults", ev(ref=ref, others={**rival, **lost},
                             faultless={**clean, "ctc": [0.2, 0.1]}))
    assert v.verdict == C.HOLDS and "Not compared: ctc" in v.detail
    assert verdict("faults", ev(ref=m(fault_onsets=[]))).verdict == C.NOT_CHECKED


def test_superior_claim():
    assert verdict("superior", ev()).verdict == C.HOLDS
    sharp = {"ctc": m(max_abs_error_after_Ts=[1e-5, 1e-5]), "ftnhc": RIVAL}
    assert verdict("superior", ev(others=sharp)).verdict == C.CAVEAT   # ctc is no stand-in
    stand = {"atntsm": m(max_abs_error_after_Ts=[1e-5, 1e-5])}
    assert verdict("superior", ev(others=stand)).verdict == C.FAILS
    # no stand-in ran: not checked, never "better than the stand-ins ()"
    v = verdict("superior", ev(others={"ctc": m(max_abs_error_after_Ts=[1e-5, 1e-5])}))
    assert v.verdict == C.NOT_CHECKED and "()" not in v.detail


def test_implementation_checks_can_fail():
    assert verdict("l2-lemma1", ev()).verdict == C.HOLDS
    assert verdict("l2-lemma1", ev(ref=m(l2_ratio_exceeds_bound_at=0.2))).verdict == C.FAILS
    chen = {"controller": "hinf-chen1994"}
    ok = {**m(), **chen, "law": {"dissipation_residual": 1e-7, "skew_consistent": True}}
    assert verdict("chen-dissipation", ev(others={"hinf-chen1994": ok})).verdict == C.HOLDS
    off = {**ok, "law": {"dissipation_residual": 3e-2, "skew_consistent": True}}
    assert verdict("chen-dissipation", ev(others={"hinf-chen1994": off})).verdict == C.FAILS
    skew = {**ok, "law": {"dissipation_residual": 3e-3, "skew_consistent": False}}
    v = verdict("chen-dissipation", ev(others={"hinf-chen1994": skew}))
    assert v.verdict == C.CAVEAT and "not skew-consistent" in v.detail


def test_failed_runs_are_not_compared():
    failed = {"ppc-br2014": diverged()}
    for c in (*C.CLAIMS, *C.CONSISTENCY):
        c.check(ev(others=failed))                      # no check crashes on a failure
    v = verdict("superior", ev(others=failed))
    assert v.verdict == C.NOT_CHECKED and "Not compared" in v.detail and "diverged at" in v.detail
    v = verdict("superior", ev(others={**failed, "ftnhc": RIVAL}))
    assert v.verdict == C.HOLDS and "Not compared" in v.detail and "diverged at" in v.detail


@pytest.fixture()
def png(tmp_path):
    # a valid 1x1 PNG
    data = base64.b64decode(
        "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNkYPhfDwAChwGA60e6kgAAAABJRU5"
        "ErkJggg==")
    (tmp_path / "figs").mkdir()
    (tmp_path / "figs" / "a.png").write_bytes(data)
    return data


def test_markdown_and_html_render_the_same_blocks(tmp_path, png):
    blocks = [Heading("Title", 1), Para("a **bold** claim with `code`"),
              Bullets(("one", "two")), Table(("x", "|y|"), (("1", "a|b"),)),
              Image("figs/a.png", "caption")]
    md = to_markdown(blocks)
    assert md.startswith("# Title")
    assert "| x | \\|y\\| |" in md and "a\\|b" in md
    assert "![caption](figs/a.png)" in md
    html = to_html(blocks, tmp_path, title="t")
    assert "<strong>bold</strong>" in html and "<code>code</code>" in html
    assert "data:image/png;base64," + base64.b64encode(png).decode() in html
    assert html.count("<tr>") == 2 and "<li>two</li>" in html
    assert "figs/a.png" not in html                   # self-contained
