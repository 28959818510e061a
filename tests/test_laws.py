"""The comparison laws against their sources, and their design rules: each law's defining
property is checked, and each check is shown to fail on a constructed wrong case (a wrong
formula, a gain that ignores a term, a scenario without the uncertainty it must cover).

Horizons are short where that suffices; the laws are evaluated directly (``LawAt``: the
engine's compiled law at a chosen state) where no closed loop is needed.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import nominal_scenario

from manipctl import controllers, plants
from manipctl.controllers import (
    ctc,
    design,
    fast_tsm_yu2005,
    hinf_chen1994,
    nftsm_yang2011,
    ntsm_feng2002,
    ppc_br2014,
)
from manipctl.errors import ConfigError
from manipctl.paper.bandwidth import LawAt, local_bandwidth
from manipctl.paper.compare import check_conditions, origin, with_gains
from manipctl.plants import dynamics
from manipctl.scenario import load
from manipctl.simulation import simulate


def sig(x, p):
    return np.abs(x) ** p * np.sign(x)


def central(x, t):
    return (x[2:] - x[:-2]) / (t[2:] - t[:-2])[:, None]


# ---------------------------------------------------------------------- hinf-chen1994
def test_hinf_gamma_enters_the_torque_through_r():
    """With R = f gamma^2 I the attenuation level is in the torque: two gammas at the same
    f, q1, q2 command different torques at t = 0 (more than 1 N m apart). The source's
    scalar-weight algebra makes gamma cancel for a fixed R: at the same r = f gamma^2 the
    torques are equal to round-off, which is the failing case of the old gain set."""
    sc = load("paper")
    q, v = np.array(sc.initial.q), np.array(sc.initial.dq)

    def tau(**gains):
        return LawAt(sc, controllers.get("hinf-chen1994")(**gains)).at(0.0).torque(q, v)

    a = tau(gamma=0.8, r_fraction=0.25, q1=1.0, q2=5.0)
    b = tau(gamma=0.4, r_fraction=0.25, q1=1.0, q2=5.0)
    assert np.max(np.abs(a - b)) > 1.0
    same_r = tau(gamma=0.5, r_fraction=0.25 * 0.64 / 0.25, q1=1.0, q2=5.0)
    assert np.allclose(a, same_r, atol=1e-9)


@pytest.fixture(scope="module")
def chen_runs():
    return {m: simulate(load("paper", ["sim.horizon=3.0", f'plant.model="{m}"']),
                        "hinf-chen1994") for m in ("lagrange", "printed")}


def test_hinf_l2_bound_of_the_source_holds_on_lagrange(chen_runs):
    """Theorem 1 of Chen et al. on the lagrange arm (C0 skew-consistent): the dissipation
    identity int |z*|^2 + 2V(T) - 2V(0) = gamma^2 int |d|^2 - int |s/gamma - gamma d|^2
    holds along the run to 1e-5 (relative), hence the bound int |z*|^2 <= gamma^2 int |d|^2
    + 2 V(0)."""
    own = chen_runs["lagrange"].metrics["law"]
    assert own["skew_consistent"] is True
    assert abs(own["dissipation_residual"]) < 1e-5
    assert own["bound_holds"] and own["l2_gain_ratio"] <= own["l2_bound"]


def test_hinf_identity_misses_on_printed_and_for_a_wrong_gain(chen_runs):
    """The identity is a real check: on the printed arm, whose C0 makes H0' - 2 C0 not
    skew-symmetric (the source's (38)), it misses by the skew term (1e-4 and more, relative:
    the guarantee does not apply there); and on lagrange, evaluated with a gamma the run did
    not use, it misses by far more."""
    printed = chen_runs["printed"].metrics["law"]
    assert printed["skew_consistent"] is False
    assert abs(printed["dissipation_residual"]) > 1e-4
    run = chen_runs["lagrange"]
    wrong = dataclasses.replace(run, gains=dataclasses.replace(run.gains, gamma=0.4))
    assert abs(hinf_chen1994.chen_metrics(wrong)["dissipation_residual"]) > 1e-3


def test_skew_consistency_test_tells_the_models_apart():
    q = np.array([[0.3, -1.1], [1.2, 0.4]])
    v = np.array([[0.7, -0.2], [-1.5, 2.0]])
    for model, expect in (("lagrange", True), ("printed", False)):
        nominal = plants.build(load("paper", [f'plant.model="{model}"']).plant)[1]
        assert hinf_chen1994.skew_consistent(nominal, q, v) is expect


# ---------------------------------------------------------------------- ntsm-feng2002
@pytest.mark.parametrize("name", ["ntsm-feng2002", "atntsm"])
def test_ntsm_switching_gain_is_the_state_dependent_bound(name):
    """rho = b0 + b1 |q| + b2 |q'|^2: raising b1 by db1 and b2 by db2 changes the torque by
    exactly -H0 (db1 |q| + db2 |q'|^2) sw(s) at any state; a kernel that ignored either
    term would give no change."""
    sc = load("paper")
    q, v = np.array([0.7, -0.4]), np.array([1.3, -0.8])
    base = sc.gains(name).values()
    at = {"t": 0.3}

    def tau(**change):
        law = controllers.get(name)(**{**base, **change})
        return LawAt(sc, law).at(at["t"]).torque(q, v)

    probe = LawAt(sc, controllers.get(name)(**base)).at(at["t"])
    e, de = q - probe.qr, v - probe.vr
    g = sc.gains(name)
    s = e + sig(de, g.p / g.q) / g.b
    width = g.epsilon if name == "atntsm" else g.phi
    sw = (2 / np.pi * np.arctan(s / width)) if name == "atntsm" else np.clip(s / width, -1, 1)
    h0 = dynamics.mass_matrix(plants.build(sc.plant)[1], q)
    for change, extra in (({"b1": g.b1 + 0.5}, 0.5 * np.linalg.norm(q)),
                          ({"b2": g.b2 + 0.5}, 0.5 * np.sum(v * v))):
        assert np.allclose(tau(**change) - tau(), -h0 @ (extra * sw), atol=1e-9)
        assert np.abs(tau(**change) - tau()).max() > 0.1


def test_uncertainty_bound_covers_the_lumped_disturbance():
    """The design rule's bound b0 + b1 |q| + b2 |q'|^2 (from the scenario: Table I, d(t),
    the faults) is above |w(t)| along the runs on both arms. The same bound computed for the
    scenario without model error and faults (only d(t) left) is exceeded: the check is
    able to fail."""
    for model in ("printed", "lagrange"):
        sc = load("paper", ["sim.horizon=3.0", f'plant.model="{model}"'])
        r = simulate(sc, "ntsm-feng2002")
        w = np.linalg.norm(r.w, axis=1)
        bound = design.uncertainty_bound(sc)
        rho = bound.b0 + bound.b1 * np.linalg.norm(r.q, axis=1) + bound.b2 * np.sum(
            r.dq**2, axis=1)
        assert np.all(w < rho), (model, float(np.max(w / rho)))
        bare = load("paper", ["sim.horizon=3.0", f'plant.model="{model}"',
                              "plant.actual.m1=0.4", "plant.actual.m2=1.2",
                              "faults.effectiveness=[]", "faults.additive=[]"])
        weak = design.uncertainty_bound(bare)
        assert np.any(w > weak.b0 + weak.b2 * np.sum(r.dq**2, axis=1))


def test_ntsm_design_rule_sliding_time():
    """b of the rule makes the sliding phase from the largest initial error 70% of T_s:
    t = |e0|^(1 - q/p) / ((1 - q/p) b^(q/p))."""
    sc = load("paper")
    rule = ntsm_feng2002.design_rule(sc)
    e0 = np.max(np.abs(design.setting(sc).e0))
    ratio = rule["q"] / rule["p"]
    t = e0 ** (1 - ratio) / ((1 - ratio) * rule["b"] ** ratio)
    assert t == pytest.approx(0.7 * sc.settle_time(), rel=1e-3)
    assert rule["b2"] > 0 and rule["b0"] > 0


# ---------------------------------------------------------------------- fast-tsm-yu2005
def _beta_gap(beta, r=0.5, mu=0.01):
    """Largest relative jump of beta and of its slope across |e| = mu (both sides)."""
    gaps = []
    for e in (mu, -mu):
        inner, outer = e * (1 - 1e-9), e * (1 + 1e-9)
        (bi, dbi), (bo, dbo) = beta(inner, 1.0, r), beta(outer, 1.0, r)
        gaps += [abs(bi - bo) / abs(bo), abs(dbi - dbo) / abs(dbo)]
    return max(gaps)


def test_fast_tsm_beta_is_c1_at_the_band_edge_and_bounded_inside():
    """beta of the switched fast TSM and its slope are continuous at |e| = mu (r1, r2 of
    the docstring), and beta' stays bounded as e -> 0 with e' != 0 (no singularity); the
    same check catches r2 = (r - 1) mu^(r - 1), a wrong exponent."""
    mu = 0.01

    def kernel_beta(e, de, r):
        # sbar != 0: c1, c2 chosen so the ideal surface is not met exactly
        return fast_tsm_yu2005.beta(e, de, 1.0, 1.0, r, mu)

    for r in (0.5, 0.7):
        assert _beta_gap(kernel_beta, r, mu) < 1e-6
    for e in (1e-3, 1e-6, 1e-12):
        _, db = kernel_beta(e, 1.0, 0.5)
        assert abs(db) < 2 * (2 - 0.5) * mu ** (0.5 - 1)

    def wrong(e, de, r):
        if abs(e) > mu:
            return sig(e, r), r * abs(e) ** (r - 1) * de
        r1, r2 = (2 - r) * mu ** (r - 1), (r - 1) * mu ** (r - 1)
        return r1 * e + r2 * np.sign(e) * e * e, r1 * de + 2 * r2 * abs(e) * de

    assert _beta_gap(wrong, 0.5, mu) > 1e-3


@pytest.fixture(scope="module")
def fast_tsm_nominal():
    sc = nominal_scenario("sim.horizon=1.5", 'plant.model="lagrange"')
    return sc, simulate(sc, "fast-tsm-yu2005")


def test_fast_tsm_reaching_law_on_the_nominal_plant(fast_tsm_nominal):
    """On the nominal, undisturbed arm s' = -K1 s - K2 sig^rho(s) along the run (finite
    differences of s rebuilt from the recorded e, e'), and |s| is below 1e-6 once the
    reaching-time bound of the docstring has passed; with K2 -> 0.01 K2 the same bound is
    missed (the finite-time term is what reaches)."""
    sc, r = fast_tsm_nominal
    g = sc.gains("fast-tsm-yu2005")
    beta = np.vectorize(lambda e, de: fast_tsm_yu2005.beta(e, de, g.C1, g.C2, g.r, g.mu)[0])
    s = r.de + g.C1 * r.e + g.C2 * beta(r.e, r.de)
    ds = central(s, r.t)
    pred = -g.K1 * s[1:-1] - g.K2 * sig(s[1:-1], g.rho)
    ok = np.abs(s[1:-1]) > 1e-4
    assert ok.sum() > 100
    assert np.quantile(np.abs(ds - pred)[ok], 0.99) < 1e-3 * (1 + np.abs(pred).max())
    s0 = np.abs(s[0])
    t_r = max(fast_tsm_yu2005.reaching_time(g.K1, g.K2, g.rho, x) for x in s0)
    late = r.t > 1.01 * t_r
    # the band that stepping leaves: a step of K2 |s|^rho dt overshoots once it exceeds |s|,
    # below |s| = (K2 dt)^(1 / (1 - rho)) (sig^rho's slope is unbounded at 0; any dt)
    band = max(1e-6, (g.K2 * sc.sim.dt) ** (1.0 / (1.0 - g.rho)))
    assert late.any() and np.max(np.abs(s[late])) < band
    slow = simulate(with_gains(sc, "fast-tsm-yu2005", K2=0.01 * g.K2), "fast-tsm-yu2005")
    s_slow = slow.de + g.C1 * slow.e + g.C2 * beta(slow.e, slow.de)
    assert np.max(np.abs(s_slow[slow.t > 1.01 * t_r])) > 1e-3


def test_fast_tsm_design_rule_times():
    """The rule's C1 = C2 give a sliding phase of T_s / 2 from the largest initial error
    (t_s of the docstring), and its K2 keeps the error's residual at rho_T / 2."""
    sc = load("paper")
    rule = fast_tsm_yu2005.design_rule(sc)
    st = design.setting(sc)
    e0 = np.max(np.abs(st.e0))
    assert fast_tsm_yu2005.sliding_time(rule["C1"], rule["C2"], rule["r"], e0) == \
        pytest.approx(0.5 * st.T_s, rel=1e-3)
    w = design.reference_bound(sc)
    residual = ((w / rule["K2"]) ** (1 / rule["rho"]) / rule["C2"]) ** (1 / rule["r"])
    assert residual == pytest.approx(0.5 * st.rho_T, rel=1e-2)


def test_nftsm_sliding_time_quadrature():
    """The NFTSM's sliding time against a direct integration of e' = -sig^(1/g2)((e + k1
    sig^g1(e)) / k2) from e0 = 1, and the rule's k2 gives T_s / 2."""
    k1, k2, g1, g2 = 1.0, 0.1, 2.0, 1.5
    e, t, h = 1.0, 0.0, 1e-6
    while e > 1e-9:
        e -= h * ((e + k1 * e**g1) / k2) ** (1 / g2)
        t += h
    t += k2 ** (1 / g2) * e ** (1 - 1 / g2) / (1 - 1 / g2)    # the rest, where x^g1 << x
    assert nftsm_yang2011.sliding_time(k1, k2, g1, g2, 1.0) == pytest.approx(t, rel=1e-3)
    sc = load("paper")
    rule = nftsm_yang2011.design_rule(sc)
    assert nftsm_yang2011.sliding_time(rule["k1"], rule["k2"], rule["g1"], rule["g2"],
                                       1.0) == pytest.approx(0.5 * sc.settle_time(), rel=1e-3)


# ---------------------------------------------------------------------- ppc-br2014
def test_ppc_design_rule_meets_r3_and_keeps_the_funnel():
    """The rule's gains give the inner loop at least 4x the funnel's contraction rate on
    [0, T_s) (R3) and keep the funnel on the paper scenario; gains breaking R3 (margin
    0.48) lose it."""
    sc = load("paper", ["sim.horizon=3.0"])
    rule = ppc_br2014.PpcGains(**ppc_br2014.design_rule(sc))
    ratio, _ = ppc_br2014.inner_loop_margin(sc, rule)
    assert ratio >= 0.999 * ppc_br2014.INNER_LOOP_FACTOR
    r = simulate(with_gains(sc, "ppc-br2014", **rule.values()), "ppc-br2014")
    assert r.status == "ok" and r.horizon_reached
    bad = ppc_br2014.PpcGains(k1=2.0, k2=300.0, rho2_0=10.0, rho2_inf=1.0, l2=1.0)
    assert ppc_br2014.inner_loop_margin(sc, bad)[0] < 1.0
    assert simulate(with_gains(sc, "ppc-br2014", **bad.values()), "ppc-br2014").status == \
        "diverged"


def test_ppc_condition_on_the_initial_velocity_error():
    """|xi2(0)| < 1: a velocity funnel narrower than e'(0) - alpha(0) is refused, naming the
    key and the rule; one that holds it passes."""
    sc = with_gains(load("paper"), "ppc-br2014", k1=2.0, rho2_0=0.5)
    with pytest.raises(ConfigError, match=r"controllers.ppc-br2014.rho2_0: must exceed the "
                                          r"initial velocity error .* = 2.219"):
        check_conditions(sc, ["ppc-br2014"])
    check_conditions(with_gains(sc, "ppc-br2014", rho2_0=2.5), ["ppc-br2014"])


# ---------------------------------------------------------------------- ctc
def test_ctc_design_rule_meets_the_specification_on_the_nominal_arm():
    """Critical damping with the rule's bandwidth: on the nominal, undisturbed arm the error
    is within rho_T from T_s on, and 0.9 times that bandwidth is not."""
    sc = nominal_scenario("sim.horizon=3.0")
    rule = ctc.design_rule(sc)
    omega = np.sqrt(rule["kp"])
    assert rule["kd"] == pytest.approx(2 * omega, rel=1e-3)
    rho_t = design.setting(sc).rho_T

    def error_after_ts(w):
        r = simulate(with_gains(sc, "ctc", kp=w**2, kd=2 * w), "ctc")
        return max(r.metrics["max_abs_error_after_Ts"])

    assert error_after_ts(omega) < rho_t < error_after_ts(0.9 * omega)


def test_ctc_closed_form_error():
    """The rule's closed form solves e'' + 2 omega e' + omega^2 e = 0 from e(0), e'(0)."""
    t, h = np.linspace(0.0, 2.0, 21), 1e-4

    def e(x):
        return ctc.critically_damped_error(1.0, -1.0, 4.0, x)

    d1 = (e(t + h) - e(t - h)) / (2 * h)
    d2 = (e(t + h) - 2 * e(t) + e(t - h)) / h**2
    assert np.max(np.abs(d2 + 8.0 * d1 + 16.0 * e(t))) < 1e-5
    assert e(0.0) == 1.0 and d1[0] == pytest.approx(-1.0, abs=1e-6)


# ---------------------------------------------------------------------- gains origin
def test_gains_origin_is_one_field():
    """The origin of every built-in law's shipped gains: 'source' for the letter's laws,
    'tuned: ...', 'kept: none of n trials feasible ...' or 'kept: the k best feasible trials
    ... are not converged at the step' for the searched ones, the design
    rule for the guarded variant (its paper.toml gains are its rule's), and 'scenario' for
    gains set by the user."""
    sc = load("paper")
    seen = {}
    for c in controllers.BUILTIN:
        seen[c.name] = origin(controllers.resolve(c, sc), sc)
    assert seen["ftnhc-ppc"].startswith("source") and seen["ftnhc"].startswith("source")
    assert seen["ftnhc-ppc-guarded"] == "design rule"
    for name in ("hinf-chen1994", "ntsm-feng2002", "atntsm", "fast-tsm-yu2005",
                 "nftsm-yang2011", "ppc-br2014", "ctc"):
        assert (seen[name].startswith("tuned: NSGA-II front + CMA-ES seed 0, ")
                or seen[name].startswith("kept: none of 300 trials feasible")
                or seen[name].startswith("kept: the 8 best feasible trials within the cap are "
                                         "not converged at the step")), (name, seen[name])
    changed = with_gains(sc, "ctc", kp=30.0)
    assert origin(controllers.resolve("ctc", changed), changed).startswith("scenario")


# ---------------------------------------------------------------------- bandwidth
def test_local_bandwidth_of_computed_torque_is_its_largest_root():
    """omega_max of computed torque with kp = 9, kd = 10 is 9 rad/s (the roots of
    lambda^2 + 10 lambda + 9 are -1 and -9) at every instant, whatever the arm's state;
    its position gain ||d tau / d q|| is H0 kp, far above 9 (the bandwidth divides by H0)."""
    sc = with_gains(load("paper", ["sim.horizon=1.0"]), "ctc", kp=9.0, kd=10.0)
    r = simulate(sc, "ctc")
    bw = local_bandwidth(r)
    assert bw["omega_max"] == pytest.approx(9.0, rel=1e-6)
    lam = design.setting(sc).lambda_min
    assert bw["position_gain_max"] > 9.0 * lam


def test_local_bandwidth_sees_the_adaptive_gain_grow():
    """The letter's law: eta grows about 1/rho_T per second after T_s, and with it the
    loop's fastest mode; a run twice as long has a larger omega_max, found at its end."""
    short = local_bandwidth(simulate(load("paper", ["sim.horizon=2.0"]), "ftnhc-ppc"))
    long = local_bandwidth(simulate(load("paper", ["sim.horizon=4.0"]), "ftnhc-ppc"))
    assert long["omega_max"] > 1.5 * short["omega_max"]
    assert long["omega_time"] > 3.9
