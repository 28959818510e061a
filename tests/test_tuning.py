"""Tuning by optimization: the laws' search spaces (validated, every field searched or
fixed), the sampling (ratios and odd integers always met), the constraints and the choice,
reproducibility, the objective's bad input, and the fronts' arithmetic."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import pytest
from click.testing import CliRunner

from manipctl import controllers, extras
from manipctl.cli import main
from manipctl.config import require
from manipctl.controllers.base import Gains
from manipctl.controllers.space import Range, Ratio, Space
from manipctl.errors import ConfigError
from manipctl.paper import fronts, tuning
from manipctl.scenario import load


@dataclass(frozen=True)
class PQGains(Gains):
    p: int = 5
    q: int = 3
    b: float = 1.0
    w: float = 1.0

    def __post_init__(self):
        require(self.p % 2 == 1 and self.q % 2 == 1, "p", "p, q odd", self.p)
        require(1.0 < self.p / self.q < 2.0, "p", "p/q must lie in (1, 2)", self.p / self.q)
        require(0.0 < self.b < 10.0, "b", "must lie in (0, 10)", self.b)


def _space(**ranges):
    base = {"q": Range(3, 15, integer=True, odd=True), "p": Range(5, 29, integer=True, odd=True),
            "b": Range(0.1, 5.0, log=True)}
    return Space(ranges={**base, **ranges}, fixed={"w": "the weight"},
                 ratios=(Ratio("p", "q", 1.0, 2.0),))


# ------------------------------------------------------------------ the spaces
def test_a_valid_space_passes():
    _space().check("toy", PQGains)


@pytest.mark.parametrize("space, words", [
    (Space(ranges={"b": Range(2.0, 1.0)}, fixed={"p": "", "q": "", "w": ""}), "b: inverted"),
    (Space(ranges={"b": Range(1.0, 1.0)}, fixed={"p": "", "q": "", "w": ""}), "b: empty"),
    (Space(ranges={"b": Range(0.0, 1.0, log=True)}, fixed={"p": "", "q": "", "w": ""}),
     "b: a log range must start above 0"),
    (Space(ranges={"b": Range(0.5, 20.0)}, fixed={"p": "", "q": "", "w": ""}),
     "b = 20, an end of its range, is refused"),
    (Space(ranges={"b": Range(0.5, 2.0)}, fixed={"p": "", "q": ""}),
     "gain 'w' is neither searched"),
    (Space(ranges={"b": Range(0.5, 2.0), "x": Range(1, 2)}, fixed={"p": "", "q": "", "w": ""}),
     "'x' is not a gain"),
    (Space(ranges={"b": Range(0.5, 2.0), "q": Range(4, 4.5, integer=True, odd=True)},
           fixed={"p": "", "w": ""}), "q: empty" if False else "q: no odd integer"),
    (Space(ranges={"b": Range(0.5, 2.0), "q": Range(3, 15, integer=True, odd=True),
                   "p": Range(5, 41, integer=True, odd=True)}, fixed={"w": ""},
           ratios=(Ratio("p", "q", 1.0, 2.0),)), "p = 41 (an end of its range): no value"),
    (Space(ranges={"b": Range(0.5, 2.0)}, fixed={"p": "", "q": "", "w": ""},
           ratios=(Ratio("p", "q", 1.0, 2.0),)), "'p' has no range"),
])
def test_a_bad_space_is_one_line_naming_the_law_and_the_field(space, words):
    with pytest.raises(ConfigError) as err:
        space.check("toy", PQGains)
    text = str(err.value)
    assert "controller 'toy': search space" in text and words in text, text
    assert "\n" not in text


def test_a_controller_with_a_bad_space_is_refused():
    ctc = controllers.get("ctc")
    with pytest.raises(ConfigError, match="controller 'ctc-x': search space: kd: inverted"):
        type(ctc)(name="ctc-x", law=ctc.law, gains=ctc.gains, title="x",
                  space=Space(ranges={"kp": Range(1.0, 10.0), "kd": Range(5.0, 1.0)}))


def test_every_builtin_law_searches_or_fixes_every_gain_and_starts_inside(paper):
    """Every built-in law declares a space over every field of its gains, exponents
    included; its starting points (the scenario's gains, the design rule's) lie inside."""
    exponents = {"fast-tsm-yu2005": {"r", "rho"}, "nftsm-yang2011": {"g1", "g2", "r"},
                 "ntsm-feng2002": {"p", "q"}, "atntsm": {"p", "q"}, "ftnhc-ppc": {"alpha"}}
    for c in controllers.BUILTIN:
        if c.name == "ftnhc-ppc-guarded":         # the letter's gains and eta_max's rule
            assert c.space is None
            continue
        assert c.space is not None, c.name
        fields = set(c.gains().values())
        assert set(c.space.ranges) | set(c.space.fixed) == fields, c.name
        assert exponents.get(c.name, set()) <= set(c.space.ranges), c.name
        for point in tuning.starting_points(paper, c.name):
            for key, rng in c.space.ranges.items():
                assert rng.low <= point[key] <= rng.high, (c.name, key, point[key])
            for r in c.space.ratios:
                assert r.holds(point[r.num], point[r.den]), (c.name, r)


def test_sampled_gains_always_meet_the_ratio_and_the_law():
    """Odd p, q with 1 < p/q < 2 in every sample (the ratio is what is searched), and every
    sample is valid gains of the law (ntsm-feng2002's own dataclass)."""
    import optuna

    ctrl = controllers.get("ntsm-feng2002")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    seen = set()
    for _ in range(300):
        t = study.ask()
        values, why = tuning.suggest(t, ctrl.space, ctrl.gains().values())
        if why:
            assert "meets 1 < p/q < 2" in why
            continue
        assert values["p"] % 2 == 1 and values["q"] % 2 == 1 and 1 < values["p"] / values["q"] < 2
        ctrl.make_gains(values)
        seen.add((values["p"], values["q"]))
        study.tell(t, 0.0)
    assert len(seen) > 10


# ------------------------------------------------------------------ constraints and choice
def _metrics(err=1e-4, peak=(50.0, 40.0), status="ok", chattering=False, exit_time=None):
    return {"status": status, "horizon_reached": status != "diverged", "final_time": 10.0,
            "max_abs_error_after_Ts": [err, err / 2], "max_abs_torque": list(peak),
            "chattering": chattering,
            **({"first_violation_time": exit_time} if exit_time is not None else {})}


def test_the_constraints_of_a_trial():
    cap, one = [80.0, 70.0], tuning.Objective(("max_abs_error_after_Ts",))
    assert tuning.judge(0, {}, _metrics(), cap, one, 10.0).feasible
    left = tuning.judge(0, {}, _metrics(status="left_funnel", exit_time=0.4), cap, one, 10.0)
    assert not left.feasible and left.violations["funnel"] == pytest.approx(0.96)
    over = tuning.judge(0, {}, _metrics(peak=(88.0, 1.0)), cap, one, 10.0)
    assert not over.feasible and over.violations["cap"] == pytest.approx(0.1)
    assert not tuning.judge(0, {}, _metrics(chattering=True), cap, one, 10.0).feasible
    bad = tuning.judge(0, {}, {"status": "invalid", "message": "k0 must exceed"}, cap, one,
                       10.0)
    assert not bad.feasible and bad.violations["conditions"] == 1.0
    assert bad.objectives == (tuning.PENALTY,)
    gone = tuning.judge(0, {}, {**_metrics(status="diverged"), "max_abs_error_after_Ts":
                                [None, None]}, cap, one, 10.0)
    assert not gone.feasible and gone.objectives == (tuning.PENALTY,)
    # the front's search: the peak is an objective, capped at FRONT_CAP x the cap only
    front = tuning.Objective()
    wide = tuning.judge(0, {}, _metrics(peak=(150.0, 1.0)), cap, front, 10.0)
    assert wide.feasible and not wide.within_cap
    assert not tuning.judge(0, {}, _metrics(peak=(250.0, 1.0)), cap, front, 10.0).feasible


def _run(status="left_funnel", reached=True, errors=(0.5, 0.2), rho=(0.4, 0.4),
         final=10.0, first=None):
    """A stand-in for a run's result: two record instants of one joint."""
    from types import SimpleNamespace

    import numpy as np

    return SimpleNamespace(status=status, horizon_reached=reached, final_time=final,
                           first_violation=first, t=np.array([0.0, 1.0]),
                           e=np.array(errors, float)[:, None], rho=np.array(rho, float)[:, None])


def test_the_funnel_violation_is_graded_by_how_far_outside():
    """A law that runs on outside the funnel: the violation grows with how far outside the
    error went relative to rho (log scale, in (0, 1]); kept: None; diverged: 1. The
    share of the horizon after the exit (the old violation) is the same 0.956 for both
    runs, which left at 0.44 s: it gave the sampler nothing to climb."""
    sc = load("paper")
    at = {"time": 0.44, "joint": 1, "rho": 0.4}
    near = tuning.funnel_grade(sc, _run(errors=(0.41, 0.1), first=at))
    far = tuning.funnel_grade(sc, _run(errors=(4.0, 0.1), first=at))
    assert 0.0 < near < far < 1.0
    assert near == pytest.approx(math.log1p(0.41 / 0.4 - 1.0) / math.log(tuning.EXCESS_FULL))
    assert tuning.funnel_grade(sc, _run(status="ok", errors=(0.1, 0.1))) is None
    assert tuning.funnel_grade(sc, _run(status="diverged", first=at)) == 1.0
    assert tuning.funnel_grade(sc, _run(errors=(1e9, 0.1), first=at)) == 1.0


def test_a_stopped_run_is_graded_by_the_funnel_still_ahead():
    """A law undefined outside the funnel stops at its boundary: the later (the narrower
    the funnel) it left, the smaller the violation, down to the horizon's share after T_s."""
    sc = load("paper")             # rho0 = 1.5, rho_T = 1e-3, T_s = 1 s, horizon 10 s

    def stopped(t, rho):
        return tuning.funnel_grade(sc, _run(reached=False, final=t,
                                            first={"time": t, "joint": 2, "rho": rho}))
    early, late, after = stopped(0.42, 0.5), stopped(0.9, 0.01), stopped(3.0, 1e-3)
    assert 1.0 > early > late > after > 0.0
    share = math.log(0.5 / 1e-3) / math.log(1.5 / 1e-3)
    assert early == pytest.approx(0.5 * share + 0.5 * (1.0 - 0.042))
    assert after == pytest.approx(0.5 * 0.7)


def test_judge_uses_the_graded_funnel_and_chattering():
    """The funnel's violation is the run's funnel_grade (the constrained samplers climb
    it); chattering is log10 of the worst TV rate over the threshold; both stay > 0."""
    cap, one = [80.0, 70.0], tuning.Objective(("max_abs_error_after_Ts",))
    graded = {**_metrics(status="left_funnel", exit_time=0.44), "funnel_grade": 0.05}
    assert tuning.judge(0, {}, graded, cap, one, 10.0).violations["funnel"] == 0.05
    loud = {**_metrics(chattering=True), "torque_tv_rate": [2e5, 5e3]}
    trial = tuning.judge(0, {}, loud, cap, one, 10.0, chatter=1e4)
    assert trial.violations["chattering"] == pytest.approx(math.log10(20.0))
    assert not trial.feasible
    edge = {**_metrics(chattering=True), "torque_tv_rate": [1e4, 5e3]}
    assert tuning.judge(0, {}, edge, cap, one, 10.0, chatter=1e4).violations[
        "chattering"] > 0.0
    quiet = {**_metrics(), "torque_tv_rate": [5e3, 5e3]}
    assert tuning.judge(0, {}, quiet, cap, one, 10.0, chatter=1e4).feasible


def test_evaluate_grades_the_funnel_of_each_run(paper):
    """The metrics of a trial carry its funnel_grade: a law that ran on outside the funnel
    (fast-tsm-yu2005 with the design rule's exponents and weak gains) is graded by how far
    outside it went; a kept run has None."""
    sc = paper.with_overrides(["sim.horizon=1.2"])
    weak = {"C1": 0.5, "C2": 0.5, "r": 0.5, "mu": 0.01, "K1": 0.5, "K2": 0.5, "rho": 0.5}
    (m,) = tuning.evaluate(sc, "fast-tsm-yu2005", [weak])
    assert m["status"] == "left_funnel" and m["horizon_reached"]
    assert 0.0 < m["funnel_grade"] <= 1.0
    (printed,) = tuning.evaluate(sc, "ftnhc-ppc", [sc.gains("ftnhc-ppc").values()])
    assert printed["status"] == "ok" and printed["funnel_grade"] is None


def test_the_tuned_point_is_feasible_within_the_cap_and_the_least_error():
    cap, front = [80.0, 70.0], tuning.Objective()
    trials = [tuning.judge(i, {"i": i}, m, cap, front, 10.0) for i, m in enumerate([
        _metrics(err=1e-6, peak=(150.0, 1.0)),           # feasible for the front, over the cap
        _metrics(err=1e-7, status="left_funnel", exit_time=0.5),
        _metrics(err=3e-5), _metrics(err=2e-5), _metrics(err=2e-5, peak=(60.0, 1.0))])]
    assert tuning.select(trials).number == 3
    assert tuning.select(trials[:2]) is None


# ------------------------------------------------------------------ the search
def _toy_evaluator(scenario, name, points):
    """A stand-in for the runs: ctc's error falls with kp, its torque grows with it; the
    funnel is lost for kp < 20 and the run 'diverges' for kd > 150."""
    out = []
    for p in points:
        if p["kd"] > 150:
            out.append({"status": "diverged", "horizon_reached": False, "final_time": 0.1,
                        "max_abs_torque": [None], "chattering": False,
                        "max_abs_error_after_Ts": [None]})
            continue
        status = "ok" if p["kp"] >= 20 else "left_funnel"
        out.append({"status": status, "horizon_reached": True, "final_time": 10.0,
                    "first_violation_time": None if status == "ok" else 0.5,
                    "max_abs_error_after_Ts": [1.0 / p["kp"] + 1e-3 * p["kd"] / 100],
                    "max_abs_torque": [p["kp"] + p["kd"]], "chattering": False})
    return out


def _search(paper, seed, objective=None, budget=40):
    return tuning.search(paper, "ctc", [300.0], budget=budget, seed=seed, objective=objective,
                         evaluator=_toy_evaluator)


def test_the_search_is_seeded_and_reproducible(paper):
    a, b, c = _search(paper, 0), _search(paper, 0), _search(paper, 1)
    assert [t.values for t in a.trials] == [t.values for t in b.trials]
    assert [t.values for t in a.trials] != [t.values for t in c.trials]
    assert len(a.trials) == 40 and a.sampler == "NSGA-II front + CMA-ES"
    assert [t.phase for t in a.trials] == ["front"] * 14 + ["point"] * 26
    assert [t.number for t in a.trials] == list(range(40))
    # the first trials are the starting points: the scenario's gains, the design rule's
    starts = tuning.starting_points(paper, "ctc")
    assert [t.values for t in a.trials[:2]] == starts
    assert tuning.law_seed(0, "ctc") != tuning.law_seed(0, "ppc-br2014")


def test_the_point_phase_is_told_the_front_and_runs_nothing_twice(paper):
    """Several objectives: NSGA-II on a third of the budget, then CMA-ES warm-started from
    those results (no run repeated: the evaluator sees exactly the budget) closes in under
    the cap."""
    seen = []

    def counting(scenario, name, points):
        seen.extend(points)
        return _toy_evaluator(scenario, name, points)

    res = tuning.search(paper, "ctc", [300.0], budget=60, seed=0, evaluator=counting)
    assert len(seen) == 60 == len(res.trials)
    point = [t for t in res.trials if t.phase == "point"]
    best = next(t for t in res.trials if t.number == res.best)
    assert best.within_cap and best.peak[0] > 150
    # the point phase's trials are judged against the cap itself
    assert all(t.violations["cap"] > 0 for t in point if t.peak[0] is not None
               and sum(t.peak) > 300)


def test_tpe_for_one_objective_finds_the_constrained_optimum(paper):
    """Minimizing the error under the cap kp + kd <= 300: the optimum is near the cap."""
    res = _search(paper, 0, tuning.Objective(("max_abs_error_after_Ts",)), budget=60)
    assert res.sampler == "TPE + CMA-ES"
    assert {t.phase for t in res.trials} == {"explore", "point"}
    best = next(t for t in res.trials if t.number == res.best)
    assert best.feasible and best.within_cap and sum(best.peak) <= 300
    assert best.peak[0] > 150, best        # far better than the starting points (kp ~ 16-83)
    assert res.origin.startswith("tuned: TPE + CMA-ES seed 0,")
    diverged = [t for t in res.trials if t.status == "diverged"]
    assert all(not t.feasible for t in diverged)
    assert res.n_feasible < len(res.trials)          # infeasible trials kept and counted


def test_a_penalized_value_puts_every_feasible_trial_first_then_the_least_violation():
    cap, point = [80.0], tuning.Objective(("max_abs_error_after_Ts",))
    judged = [tuning.judge(i, {}, m, cap, point, 10.0) for i, m in enumerate([
        _metrics(err=5e-2, peak=(60.0,)),                          # feasible, a poor error
        _metrics(err=1e-7, peak=(90.0,)),                          # over the cap by 1/8
        _metrics(err=1e-7, peak=(120.0,)),                         # over it by 1/2
        _metrics(err=1e-7, peak=(60.0,), status="left_funnel", exit_time=9.0)])]
    values = [tuning.penalized(t) for t in judged]
    assert values[0] == 5e-2
    assert values[0] < values[1] < values[2] and values[0] < values[3]
    assert values[1] == pytest.approx(tuning.INFEASIBLE * (1 + 0.125))


def _needle(scenario, name, points):
    """A law whose funnel is kept only within 5 % of (kp, kd) = (2000, 3) (far from the
    starting points, a thousandth of the log-space), graded by the distance in decades."""
    out = []
    for p in points:
        d = math.hypot(math.log10(p["kp"] / 2000.0), math.log10(p["kd"] / 3.0))
        kept = d < math.log10(1.05)
        out.append({"status": "ok" if kept else "left_funnel", "horizon_reached": True,
                    "final_time": 10.0, "first_violation_time": None if kept else 0.5,
                    "funnel_grade": None if kept else min(1.0, d / 4.0),
                    "max_abs_error_after_Ts": [1.0 / p["kp"]],
                    "max_abs_torque": [1.0], "chattering": False})
    return out


def test_the_cma_phase_follows_the_graded_violations_into_a_small_feasible_region(paper):
    """The CMA-ES phase, warm-started from the front's trials, reaches a feasible region
    that the front never touched, and starts near the front's least infeasible trials:
    its first generation is drawn closer to the region than the front's trials were.
    (This toy does not separate CMA-ES from TPE, which finds the needle too; the laws
    do: docs/tuning.md's seed-by-seed table.)"""
    res = tuning.search(paper, "ctc", [300.0], budget=200, seed=0, evaluator=_needle)
    front = [t for t in res.trials if t.phase == "front"]
    point = [t for t in res.trials if t.phase == "point"]
    assert not any(t.feasible for t in front)
    assert res.sampler == "NSGA-II front + CMA-ES" and res.best is not None
    assert next(t for t in res.trials if t.number == res.best).phase == "point"

    def distance(t):
        return math.hypot(math.log10(t.values["kp"] / 2000.0),
                          math.log10(t.values["kd"] / 3.0))

    generation = point[:tuning.cma_population(2)]
    median = sorted(map(distance, generation))[len(generation) // 2]
    assert median < sorted(map(distance, front))[len(front) // 2]


def test_warm_start_values_the_front_on_the_point_terms(paper):
    """A trial feasible for the front (peak up to 3x the cap) is infeasible for the point
    phase, whose cap is the cap itself: the warm start values it so."""
    import optuna

    study = optuna.create_study(directions=["minimize"] * 2)
    replay = []
    for i in range(12):
        t = study.ask()
        kp = t.suggest_float("kp", 1.0, 1e4, log=True)
        peak = 400.0 if i == 0 else 100.0                       # the first over the cap
        metrics = _metrics(err=1.0 / kp, peak=(peak,))
        study.tell(t, [1.0 / kp, peak])
        replay.append((t.params, {"kp": kp}, metrics))
    sources = tuning.warm_start(optuna, study, replay, paper, [300.0],
                                tuning.Objective(("max_abs_error_after_Ts",)))
    assert len(sources) == 12
    assert sources[0].value > tuning.INFEASIBLE > max(s.value for s in sources[1:])
    few = optuna.create_study(directions=["minimize"] * 2)
    for _ in range(tuning.WARM_MIN - 1):
        t = few.ask()
        t.suggest_float("kp", 1.0, 1e4, log=True)
        few.tell(t, [1.0, 1.0])
    assert tuning.warm_start(optuna, few, replay[:tuning.WARM_MIN - 1], paper, [300.0],
                             tuning.Objective(("max_abs_error_after_Ts",))) == []


def test_a_small_budget_closes_in_with_tpe(paper):
    res = _search(paper, 0, budget=12)
    assert res.sampler == "NSGA-II front + TPE" and len(res.trials) == 12


def test_a_trial_that_raises_is_an_infeasible_trial(paper, monkeypatch):
    def boom(*args, **kwargs):
        raise FloatingPointError("overflow")

    monkeypatch.setattr(tuning, "simulate", boom)
    (m,) = tuning.evaluate(paper, "ctc", [{"kp": 10.0, "kd": 5.0}])
    assert m["status"] == "error" and "overflow" in m["message"]
    t = tuning.judge(0, {}, m, [80.0, 70.0], tuning.Objective(), 10.0)
    assert not t.feasible
    (bad,) = tuning.evaluate(paper, "ftnhc-ppc", [{**paper.gains("ftnhc-ppc").values(),
                                                   "k0": 0.9}])
    assert bad["status"] == "invalid" and "k0" in bad["message"]


# ------------------------------------------------------------------ the objective
def test_objective_parsing(tmp_path):
    assert tuning.parse_objective(None).names == tuning.FRONT
    assert tuning.parse_objective("torque_tv_rate").size == 1
    with pytest.raises(ConfigError, match="unknown metric bogus"):
        tuning.parse_objective("bogus")
    f = tmp_path / "obj.py"
    f.write_text("def good(m):\n    return m['max_abs_torque'][0]\n"
                 "def text(m):\n    return 'small'\n")
    assert tuning.parse_objective(f"{f}:good").values({"max_abs_torque": [3.0]}) == (3.0,)
    with pytest.raises(ConfigError, match="defines no function 'absent'"):
        tuning.parse_objective(f"{f}:absent")
    with pytest.raises(ConfigError, match="returned str"):
        tuning.parse_objective(f"{f}:text").values({})


@pytest.mark.parametrize("args, words", [
    (["--budget", "0"], "--budget: must be >= 1 (got 0)"),
    (["--seed", "-1"], "--seed: must be >= 0 (got -1)"),
    (["--objective", "nope"], "--objective: unknown metric nope"),
    (["--objective", "{file}:absent"], "defines no function 'absent'"),
    (["--objective", "{file}:text"], "returned str"),
])
def test_tune_bad_input_is_one_line_and_writes_nothing(tmp_path, args, words):
    f = tmp_path / "obj.py"
    f.write_text("def text(m):\n    return 'small'\n")
    out = tmp_path / "tune.json"
    args = [a.replace("{file}", str(f)) for a in args]
    res = CliRunner().invoke(main, ["tune", "paper", "-c", "ctc", "--set", "sim.horizon=0.05",
                                    "--out", str(out), *args])
    assert res.exit_code == 2, res.output
    errors = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and words in errors[0], res.stderr
    assert not out.exists() and res.stdout == ""


def test_tune_command_writes_toml_and_the_trials(tmp_path):
    """A short tune: TOML on stdout (the letter's law's tuned gains commented out: it keeps
    its printed gains), every trial and the fronts in --out."""
    import tomllib

    out = tmp_path / "tune.json"
    res = CliRunner().invoke(main, ["tune", "paper", "-c", "ctc", "-c", "ftnhc-ppc", "--set",
                                    "sim.horizon=1.5", "--budget", "12", "--seed", "2",
                                    "--out", str(out)])
    assert res.exit_code == 0, res.stderr
    table = tomllib.loads(res.stdout)
    assert set(table["controllers"]) == {"ctc"}
    assert "# [controllers.ftnhc-ppc]" in res.stdout
    doc = json.loads(out.read_text())
    assert doc["budget"] == 12 and doc["seed"] == 2
    for name in ("ctc", "ftnhc-ppc"):
        law = doc["laws"][name]
        assert len(law["trials"]) == 12 and len(law["best_so_far"]) == 12
        assert law["feasible"] == sum(t["feasible"] for t in law["trials"])
    assert table["controllers"]["ctc"] == doc["laws"]["ctc"]["gains"]


# ------------------------------------------------------------------ fronts
def test_hypervolume_and_front():
    assert fronts.hypervolume([(-2.0, 1.0)], (0.0, 3.0)) == pytest.approx(4.0)
    # two points: the union of their rectangles (2 x 1 and 1 x 2), the overlap (1) once
    assert fronts.hypervolume([(-2.0, 2.0), (-1.0, 1.0)], (0.0, 3.0)) == pytest.approx(3.0)
    assert fronts.hypervolume([(0.5, 1.0)], (0.0, 3.0)) == 0.0        # beyond the reference
    trials = [{"feasible": True, "error": e, "peak": [p], "number": i, "values": {}}
              for i, (e, p) in enumerate([(1e-4, 50), (1e-5, 80), (2e-4, 60), (1e-6, 100)])]
    for t in trials:
        t["violations"] = {"funnel": 0.0, "cap": 1.0 if t["peak"][0] > 80 else 0.0}
    trials.append({"feasible": False, "error": 1e-9, "peak": [1.0], "number": 9, "values": {},
                   "violations": {"funnel": 0.5, "cap": 0.0}})       # left the funnel
    trials.append({"feasible": True, "error": 1e-9, "peak": [400.0], "number": 10,
                   "values": {}, "violations": {"funnel": 0.0, "cap": 0.0}})  # beyond 3 x cap
    # the cap's violation (a point-phase trial above the cap) does not keep a trial off it
    assert [t["number"] for t in fronts.front(trials, [80.0])] == [0, 1, 3]
    curve = fronts.best_so_far([{**t, "within_cap": t["peak"][0] <= 80} for t in trials])
    assert curve == [1e-4, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5]
    assert math.isclose(fronts.best_so_far([{"feasible": False}])[0] or 0, 0)


def test_the_best_so_far_curve_marks_what_is_shipped():
    """The curve leaves out a trial the step check refused; the shipped trial is marked at
    the evaluation that found it (the old curve showed the refused one as the best, and
    nothing said which point was shipped); a law that keeps its gains ships nothing."""
    def t(number, error, feasible=True, step=False):
        return {"number": number, "error": error, "feasible": feasible and not step,
                "within_cap": True, "violations": {"step": 1.0 if step else 0.0}}
    trials = [t(0, 5e-4), t(1, 1e-4, step=True), t(2, 3e-4), t(3, 2e-4, feasible=False)]
    law = {"trials": trials, "best": 2}
    assert fronts.best_so_far(trials) == [5e-4, 5e-4, 3e-4, 3e-4]
    assert fronts.shipped(law) == {"evaluation": 3, "error": 3e-4}
    assert fronts.shipped({**law, "best": None}) is None


# ------------------------------------------------------------------ labels
def test_ctc_design_rule_meets_the_accuracy_not_the_funnel_on_the_nominal_arm():
    """The rule's nominal error stays within rho_T from T_s on (its formula), but the run
    with its gains on the nominal, undisturbed arm leaves the funnel before T_s (0.72 s):
    the docs no longer say the rule meets the letter's specification there."""
    import numpy as np
    from conftest import nominal_scenario

    from manipctl import simulate
    from manipctl.controllers import ctc
    from manipctl.controllers.design import setting
    from manipctl.paper.compare import with_gains

    sc = nominal_scenario()
    rule = ctc.design_rule(sc)
    st = setting(sc)
    omega = np.sqrt(rule["kp"])
    t = st.T_s + np.linspace(0.0, 10.0 / omega, 500)
    formula = np.abs(ctc.critically_damped_error(st.e0[:, None], st.de0[:, None], omega, t))
    assert formula.max() <= st.rho_T * 1.001
    r = simulate(with_gains(sc, "ctc", **rule), "ctc")
    assert r.status == "left_funnel" and r.event["time"] < st.T_s
    assert abs(r.event["time"] - 0.72) < 0.01
    assert "leaves the funnel at t = 0.72 s" in " ".join(ctc.__doc__.split())


def test_hinf_chen_is_a_related_family_baseline_and_atntsm_one_family_with_ntsm():
    chen = controllers.get("hinf-chen1994")
    assert not chen.stand_in_for and "asymptotic" in chen.title
    assert "related-family baseline" in chen.title
    assert controllers.get("atntsm").family == "ntsm-feng2002"
    from manipctl.paper.checks import stand_ins

    assert set(stand_ins()) >= {"ftnhc", "atntsm"} and "hinf-chen1994" not in stand_ins()


def test_compare_takes_the_tuning_results_into_the_report(tmp_path):
    """`compare --tuning FILE`: the report gets the tuning section (every law's counts,
    hypervolume, tuned point) and the fronts figure; a file that is not a tuning results
    file is one line, exit 2."""
    tuned, small = tmp_path / "tune.json", tmp_path / "fronts.json"
    res = CliRunner().invoke(main, ["tune", "paper", "-c", "ctc", "--set", "sim.horizon=1.2",
                                    "--budget", "8", "--out", str(tuned), "--fronts",
                                    str(small)])
    assert res.exit_code == 0, res.stderr
    # --fronts: no trials, the same section and figure data (what `make run` ships)
    full, compact = fronts.read(tuned), fronts.read(small)
    assert "trials" not in compact["laws"]["ctc"] and len(full["laws"]["ctc"]["trials"]) == 8
    assert fronts.section(compact, None) == fronts.section(full, None)
    assert compact["laws"]["ctc"]["front"] == full["laws"]["ctc"]["front"]
    out = tmp_path / "cmp"
    res = CliRunner().invoke(main, ["compare", "paper", "-c", "ctc,ftnhc-ppc", "--no-gamma",
                                    "--no-robustness", "--set", "sim.horizon=1.2",
                                    "--tuning", str(tuned), "--out", str(out)])
    assert res.exit_code == 0, res.output
    text = (out / "report.md").read_text()
    assert "Tuning: each law's trade-off front" in text and "hypervolume" in text
    assert (out / "figures" / "tuning_fronts.png").is_file()
    bad = tmp_path / "bad.json"
    bad.write_text('{"laws": 3}')
    res = CliRunner().invoke(main, ["compare", "paper", "-c", "ctc", "--tuning", str(bad),
                                    "--out", str(tmp_path / "no")])
    assert res.exit_code == 2 and "not a tuning results file" in res.output
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("module", ["optuna", "cmaes"])
def test_tune_without_optuna_is_one_line_naming_the_extra(monkeypatch, tmp_path, module):
    import importlib

    real = importlib.import_module

    def hide(name, *args):
        if name.partition(".")[0] == module:
            raise ModuleNotFoundError(f"No module named '{module}'", name=module)
        return real(name, *args)

    monkeypatch.setattr(extras.importlib, "import_module", hide)
    out = tmp_path / "t.json"
    res = CliRunner().invoke(main, ["tune", "paper", "-c", "ctc", "--set", "sim.horizon=0.05",
                                    "--out", str(out)])
    assert res.exit_code == 2
    errors = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and extras.install_hint("tune") in errors[0], res.stderr
    assert not out.exists()


def test_the_result_does_not_depend_on_jobs():
    sc = load("paper", ["sim.horizon=0.3"])
    one = tuning.tune(sc, ["ctc", "ppc-br2014"], budget=6, seed=4, jobs=1)
    two = tuning.tune(sc, ["ctc", "ppc-br2014"], budget=6, seed=4, jobs=2)
    for a, b in zip(one, two, strict=True):
        assert a.controller == b.controller
        assert [t.values for t in a.trials] == [t.values for t in b.trials]
        assert [t.objectives for t in a.trials] == [t.objectives for t in b.trials]
        assert a.values == b.values and a.origin == b.origin
