"""The comparison controllers: each law's closed-loop identity on the nominal plant (an
independent check of the kernel against the source's equations, by finite differences of the
simulated trajectory), convergence, non-singularity, validation, and the integrator
convergence check on the paper scenario.

Horizons are shortened where that suffices (sim.horizon = 3 s for the step-halving check:
the funnel reaches rho_T at T_s = 1 s, so 2 s of steady state are compared).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np
import pytest
from conftest import nominal_scenario

from manipctl import controllers, plants
from manipctl.config import parse
from manipctl.errors import ConfigError
from manipctl.lawkit import Gains
from manipctl.plants import dynamics
from manipctl.simulation import convergence_check, simulate

ALL = controllers.names()
NEW = ["hinf-chen1994", "ntsm-feng2002", "atntsm", "fast-tsm-yu2005", "nftsm-yang2011",
       "ppc-br2014", "ctc"]


def sig(x, p):
    return np.abs(x) ** p * np.sign(x)


def central(x, t):
    """d/dt by central differences on the (uniform inside each interval) record grid."""
    return (x[2:] - x[:-2]) / (t[2:] - t[:-2])[:, None]


@pytest.fixture(scope="module")
def nominal_runs():
    sc = nominal_scenario("sim.horizon=2.0", "plant.model=\"lagrange\"")
    return sc, {name: simulate(sc, name) for name in ALL}


def test_builtin_list_is_the_registry_and_the_engine_kinds():
    """One list: the built-in names are unique, registered in list order, and each law
    has an entry of its own (its own module and address)."""
    from manipctl import engine

    names = [c.name for c in controllers.BUILTIN]
    assert len(set(names)) == len(names)
    assert controllers.names()[:len(names)] == names
    parts = [engine.law_part(c) for c in controllers.BUILTIN]
    assert len({p.module.__name__ for p in parts}) == len(names)
    assert len({p.family for p in parts}) == len(names)
    for name in NEW:
        c = controllers.get(name)
        assert c.source and c.equations
        assert c.gains().pack(2).shape == (len(dataclasses.fields(c.gains)), 2)
    assert "not the original" in controllers.get("atntsm").stand_in_for


@pytest.mark.parametrize("name", ALL)
def test_converges_on_nominal_plant_without_disturbance(nominal_runs, name):
    """Every law drives the error down on the nominal arm."""
    sc, runs = nominal_runs
    r = runs[name]
    assert r.horizon_reached and r.status != "diverged"
    late = r.t >= 1.5
    e0 = np.max(np.abs(r.e[0]))
    e_late = np.max(np.abs(r.e[late]))
    # the slowest: hinf-chen1994, e ~ exp(-lambda t) on its surface, lambda = q2/q1 = 2
    assert e_late < 0.1 * e0, (name, e_late)
    # and still decreasing: the last 0.25 s are no worse than [1.5, 1.75)
    a = np.max(np.abs(r.e[(r.t >= 1.5) & (r.t < 1.75)]))
    b = np.max(np.abs(r.e[r.t >= 1.75]))
    assert b <= a * 1.05 + 1e-6          # or at a floor of 1 micro-rad


def _model(sc):
    return plants.build(sc.plant)[1]


def test_hinf_closed_loop_identity(nominal_runs):
    """Chen et al.: on the nominal plant H0 s' + C0 s = -s/r (finite differences), with
    R = r I = f gamma^2 I and s = T11 e' + T12 e, R1 = (1/r - 1/gamma^2)^(-1/2) (52)-(53)."""
    sc, runs = nominal_runs
    r = runs["hinf-chen1994"]
    gains = sc.gains("hinf-chen1994")
    r1 = 1.0 / math.sqrt(1.0 / gains.r - 1.0 / gains.gamma**2)
    assert r1 * gains.q1 == pytest.approx(gains.t11)
    s = r1 * gains.q1 * r.de + r1 * gains.q2 * r.e
    ds = central(s, r.t)
    model = _model(sc)
    for k in range(100, r.t.size - 2, 1500):
        q, v = r.q[k + 1], r.dq[k + 1]
        lhs = (dynamics.mass_matrix(model, q) @ ds[k]
               + dynamics.coriolis_matrix(model, q, v) @ s[k + 1])
        rhs = -s[k + 1] / gains.r
        assert np.allclose(lhs, rhs, atol=1e-4 * (1 + np.abs(rhs).max())), (k, lhs, rhs)


def test_ctc_closed_loop_identity(nominal_runs):
    """Computed torque: e'' + kd e' + kp e = 0 on the nominal plant."""
    sc, runs = nominal_runs
    r = runs["ctc"]
    g = sc.gains("ctc")
    dde = central(r.de, r.t)
    res = dde + g.kd * r.de[1:-1] + g.kp * r.e[1:-1]
    assert np.max(np.abs(res)) < 1e-4 * (1 + np.max(np.abs(dde)))


@pytest.mark.parametrize("name", ["ntsm-feng2002", "atntsm"])
def test_ntsm_reaching_identity(nominal_runs, name):
    """Feng et al.: s' = -(1/b)(p/q)|e'|^(p/q-1)(k + rho) sw(s) on the nominal plant."""
    sc, runs = nominal_runs
    r = runs[name]
    g = sc.gains(name)
    ratio = g.p / g.q
    s = r.e + sig(r.de, ratio) / g.b
    ds = central(s, r.t)
    width = g.epsilon if name == "atntsm" else g.phi
    sm = s[1:-1]
    sw = (2 / np.pi * np.arctan(sm / width) if name == "atntsm" else
          (np.clip(sm / width, -1, 1) if width > 0 else np.sign(sm)))
    rho = (g.k + g.b0 + g.b1 * np.linalg.norm(r.q[1:-1], axis=1)
           + g.b2 * np.sum(r.dq[1:-1] ** 2, axis=1))
    pred = -(1 / g.b) * ratio * np.abs(r.de[1:-1]) ** (ratio - 1) * rho[:, None] * sw
    # away from the kinks of sat and of |e'|^(p/q - 1) at e' = 0
    ok = (np.abs(r.de[1:-1]) > 1e-3) & (np.abs(np.abs(sm / width) - 1) > 0.05)
    err = np.abs(ds - pred)[ok]
    assert ok.sum() > 1000
    assert np.quantile(err, 0.99) < 1e-3 * (1 + np.abs(pred).max())


def test_nftsm_reaching_identity(nominal_runs):
    """s' = -k2 g2 |e'|^(g2-1) o (K1 s + K2 sig^r(s)) on the nominal plant."""
    sc, runs = nominal_runs
    r = runs["nftsm-yang2011"]
    g = sc.gains("nftsm-yang2011")
    s = r.e + g.k1 * sig(r.e, g.g1) + g.k2 * sig(r.de, g.g2)
    ds = central(s, r.t)
    sm = s[1:-1]
    pred = -g.k2 * g.g2 * np.abs(r.de[1:-1]) ** (g.g2 - 1) * (g.K1 * sm + g.K2 * sig(sm, g.r))
    # away from s = 0, where the sampled finite-time term sig^r(s) (its slope unbounded at 0)
    # chatters at the step's scale whatever dt: the identity is the continuous law's
    ok = (np.abs(r.de[1:-1]) > 1e-3) & (np.abs(sm) > 1e-4)
    err = np.abs(ds - pred)[ok]
    assert ok.sum() > 1000
    assert np.quantile(err, 0.99) < 1e-3 * (1 + np.abs(pred).max())


@pytest.mark.parametrize("name", ["ntsm-feng2002", "atntsm", "fast-tsm-yu2005",
                                  "nftsm-yang2011", "hinf-chen1994", "ctc", "ftnhc"])
def test_finite_at_zero_error(name):
    """Non-singular: starting exactly on the reference (e = e' = 0) the first command is
    finite and equals the computed-torque feedforward H0 q''_d + C0 q'_d + G0 (every feedback
    term vanishes with e, e' and s; the sliding laws' fractional powers of |e'| are all
    positive)."""
    sc = nominal_scenario("sim.horizon=0.001", "initial.q=[0.0, 1.5]", "initial.dq=[1.5, 0.0]")
    r = simulate(sc, name)
    assert r.horizon_reached and r.status != "diverged"
    assert np.all(np.isfinite(r.tau))
    model = _model(sc)
    q, v = np.array([0.0, 1.5]), np.array([1.5, 0.0])
    ar = np.array([0.0, -1.5])                     # (-2.25 sin 0, -1.5 cos 0)
    ff = dynamics.mass_matrix(model, q) @ ar + dynamics.bias(model, q, v)
    # the reference's q_d'(0) carries a 1e-16 round-off delta; the NTSM equivalent control's
    # |e'|^(2 - p/q) (nftsm's |e'|^(2 - g2)) turns it into gain * delta^(2 - p/q) rad/s^2:
    # continuous, not Lipschitz, so the tolerance follows the law's exponent and gain
    g = sc.gains(name)
    power, gain = ((2 - g.p / g.q, g.b * g.q / g.p) if name in ("ntsm-feng2002", "atntsm")
                   else (2 - g.g2, 1 / (g.k2 * g.g2)) if name == "nftsm-yang2011" else (1, 0))
    atol = 1e-3 + np.linalg.norm(dynamics.mass_matrix(model, q), 2) * gain * 1e-15 ** power
    assert np.allclose(r.tau[0], ff, atol=atol), atol


@pytest.mark.parametrize("values", [{"p": 3, "q": 3}, {"p": 7, "q": 3}, {"p": 4, "q": 3},
                                    {"p": 5, "q": 2}])
def test_ntsm_rejects_singular_or_invalid_exponents(values):
    """p/q must lie in (1, 2) with p, q odd (Feng et al.): p/q >= 2 would make the
    equivalent control's exponent 2 - p/q <= 0, singular at e' = 0."""
    for name in ("ntsm-feng2002", "atntsm"):
        with pytest.raises(ConfigError):
            parse(controllers.get(name).gains, values, f"controllers.{name}")


@pytest.mark.parametrize("name,values", [
    ("nftsm-yang2011", {"g2": 2.0}), ("nftsm-yang2011", {"g1": 1.2, "g2": 1.5}),
    ("nftsm-yang2011", {"r": 1.0}), ("hinf-chen1994", {"r_fraction": 1.0}),
    ("hinf-chen1994", {"q2": 0.0}), ("fast-tsm-yu2005", {"r": 1.0}),
    ("fast-tsm-yu2005", {"rho": 0.0}), ("fast-tsm-yu2005", {"mu": 0.0}),
    ("ppc-br2014", {"rho2_inf": 20.0, "rho2_0": 10.0}), ("ctc", {"kp": 0.0}),
    ("ntsm-feng2002", {"phi": -1.0}), ("atntsm", {"epsilon": 0.0})])
def test_gains_validation(name, values):
    with pytest.raises(ConfigError, match=f"controllers.{name}"):
        parse(controllers.get(name).gains, values, f"controllers.{name}")


def test_ppc_on_exponential_funnel():
    """The model-free PPC law keeps the error in an exponential funnel on the nominal arm."""
    sc = nominal_scenario("sim.horizon=3.0", 'ppf.kind="exponential"', "ppf.rho_T=0.01")
    r = simulate(sc, "ppc-br2014")
    assert r.status == "ok" and r.first_violation is None
    assert np.max(np.abs(r.e[r.t >= 2.5])) < 0.01


def test_ppc_stops_at_funnel_boundary():
    """uses_funnel: the transform is undefined outside, so the run stops there."""
    assert controllers.get("ppc-br2014").uses_funnel
    sc = nominal_scenario("sim.horizon=1.0", "controllers.ppc-br2014.k2=0.01")
    r = simulate(sc, "ppc-br2014")
    assert r.status in ("left_funnel", "diverged")
    assert r.steps_done < r.steps


@pytest.mark.parametrize("name", ALL)
def test_integrator_converged_at_scenario_step(name):
    """simulation.convergence_check on the paper scenario (horizon 3 s): halving dt moves
    the headline metric by under 2% and the trajectory by under 1e-4 rad."""
    from manipctl.scenario import load

    sc = load("paper", ["sim.horizon=3.0"])
    rep = convergence_check(sc, name)
    assert rep.status[0] == rep.status[1]
    assert rep.relative_change < 0.02, rep.as_dict()
    assert rep.max_state_difference < 1e-4, rep.as_dict()


#: gains that break ppc-br2014's rule R3 (the ones shipped before issue 11)
BREAKS_R3 = ("controllers.ppc-br2014.k1=2.0", "controllers.ppc-br2014.k2=300.0",
             "controllers.ppc-br2014.rho2_0=10.0", "controllers.ppc-br2014.rho2_inf=1.0",
             "controllers.ppc-br2014.l2=1.0")


def test_ppc_blow_up_under_gains_breaking_rule_r3_does_not_move_with_the_step():
    """ppc-br2014 with gains that break its rule R3 (inner loop 0.48x the funnel's
    contraction rate at t = 0.75 s): a finite-time escape of the continuous closed loop.
    The run diverges at the same instant at dt, dt/2 and dt/4 (to 1e-4 s), while its
    position error stays inside the funnel (the velocity funnel is what is lost) and its
    last commanded torque grows as the step shrinks: not the integrator stepping across the
    barrier. (It is why the step-halving check is run with the shipped gains only.) The
    shipped (tuned) gains keep the funnel on the same scenario."""
    from manipctl.controllers import ppc_br2014
    from manipctl.scenario import load

    sc = load("paper", ["sim.horizon=1.0", *BREAKS_R3])
    ratio, at = ppc_br2014.inner_loop_margin(sc, sc.gains("ppc-br2014"))
    assert ratio < 1.0 and 0.7 < at < 0.8
    runs = [simulate(sc, "ppc-br2014", refine=k) for k in (1, 2, 4)]
    assert {r.status for r in runs} == {"diverged"}
    times = [r.event["time"] for r in runs]
    assert max(times) - min(times) < 1e-4, times
    for r in runs:
        assert np.all(np.abs(r.e) < r.rho)              # x1 never left its funnel
    peaks = [np.abs(r.tau).max() for r in runs]
    assert peaks[0] < peaks[-1]
    shipped = simulate(load("paper", ["sim.horizon=1.0"]), "ppc-br2014")
    assert shipped.status == "ok"


def test_pure_sign_ntsm_is_not_converged_at_the_step():
    """The source's discontinuous sgn: halving dt changes max|x1| after T_s by far more than
    2% (the chattering amplitude scales with the step), which is why the shipped
    ntsm-feng2002 uses the boundary layer (phi > 0), converged in the test above."""
    from manipctl.scenario import load

    sc = load("paper", ["sim.horizon=3.0", "controllers.ntsm-feng2002.phi=0.0"])
    rep = convergence_check(sc, "ntsm-feng2002")
    assert rep.relative_change > 0.5
    assert simulate(sc, "ntsm-feng2002").metrics["chattering"]


@pytest.mark.parametrize("gamma", [0.2, 1.6])
def test_gamma_study_converged_at_scenario_step(gamma):
    """The extreme gammas of the Figs. 9-10 study (c = 1/(2 gamma^2) + 1 is stiffest at 0.2)."""
    from manipctl.paper.compare import with_gains
    from manipctl.scenario import load

    sc = with_gains(load("paper", ["sim.horizon=3.0"]), "ftnhc-ppc", gamma=gamma)
    rep = convergence_check(sc, "ftnhc-ppc")
    assert rep.status == ("ok", "ok")
    assert rep.relative_change < 0.02 and rep.max_state_difference < 1e-4


def test_gains_fields_are_the_packed_layout():
    """Gains.pack writes field i into row i (numbers on every joint, per-joint tuples
    as given, Literal choices by index) and layout() names the rows: no order is written
    twice. The guarded law's gains extend the letter's, so the shared blocks read the same
    rows."""
    letter = [0.95, 1.0, 1.0, 0.8, 0.001, 3.0, 0.7, 0.7]
    for name, expect in (("ftnhc-ppc", letter), ("ftnhc", letter),
                         ("ftnhc-ppc-guarded", [*letter, 1000.0])):
        packed = controllers.get(name).gains().pack(3)
        assert packed.shape == (len(expect), 3)
        assert np.array_equal(packed, np.repeat(np.array(expect)[:, None], 3, axis=1))
    ppc, guarded = (controllers.get(n).gains.layout() for n in ("ftnhc-ppc",
                                                                 "ftnhc-ppc-guarded"))
    assert guarded[:len(ppc)] == tuple(ppc) and guarded.eta_max == len(ppc)

    @dataclasses.dataclass(frozen=True)
    class Mixed(Gains):
        a: float = 2.0
        b: tuple[float, ...] = (1.0, 2.0, 3.0)
        mode: Literal["x", "y", "z"] = "z"
        on: bool = True

    g = Mixed()
    assert Mixed.layout() == (0, 1, 2, 3) and Mixed.layout().mode == 2
    assert g.pack(3).tolist() == [[2.0] * 3, [1.0, 2.0, 3.0], [2.0] * 3, [1.0] * 3]
    with pytest.raises(ConfigError, match="controllers.b: expected 1 value, or one per "
                                          "joint .2."):
        g.pack(2)
    assert controllers.get("ftnhc").stand_in_note == "stand-in for the letter's FTHC [28]"
    assert controllers.get("ctc").stand_in_note == ""


def test_per_joint_gains_reach_each_joint():
    """ctc with kp, kd per joint gives each joint its own e'' + kd_i e' + kp_i e = 0."""
    sc = nominal_scenario("sim.horizon=1.0", "controllers.ctc.kp=[9.0, 36.0]",
                          "controllers.ctc.kd=[6.0, 12.0]")
    r = simulate(sc, "ctc")
    dde = central(r.de, r.t)
    res = dde + np.array([6.0, 12.0]) * r.de[1:-1] + np.array([9.0, 36.0]) * r.e[1:-1]
    assert np.max(np.abs(res)) < 1e-4 * (1 + np.max(np.abs(dde)))
    uniform = simulate(nominal_scenario("sim.horizon=1.0"), "ctc")
    assert not np.allclose(r.e[:, 1], uniform.e[:, 1])
