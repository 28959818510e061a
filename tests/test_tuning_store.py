"""Tuning through the batch engine and the study store: a batch of trials is the runs one at
a time (to rounding), NSGA-II asks whole generations (the same trials as asked one by one),
CMA-ES its generations; every trial stored as it is told, an interrupted tune resumed without a run
repeated and with the same result, a store of another tune refused in one line, the trials
read by load_study and a stored trial replayed alone."""

from __future__ import annotations

import math

import pytest
from click.testing import CliRunner

from manipctl import load_study
from manipctl.cli import main
from manipctl.errors import ConfigError
from manipctl.paper import trials, tuning
from manipctl.scenario import load


@pytest.fixture(scope="module")
def short():
    return load("paper", ["sim.horizon=0.3"])


def _close(a, b) -> bool:
    if isinstance(a, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9,
                                                                 abs_tol=1e-12)
    return a == b


def test_a_batch_of_trials_is_the_runs_one_at_a_time(short, monkeypatch):
    """The lanes of the batch engine give the metrics of ``simulate`` (to 1e-9), the invalid
    point keeps its place, and no run went through ``simulate``."""
    printed = short.gains("ftnhc-ppc").values()
    points = [printed, {**printed, "k0": 0.9}, {**printed, "k0": 2.0, "k2": 3.0}]
    alone = tuning.evaluate(short, "ftnhc-ppc", points)

    def refused(*args, **kwargs):
        raise AssertionError("a batched trial ran through simulate")

    monkeypatch.setattr(tuning, "simulate", refused)
    lanes = tuning.evaluate(short, "ftnhc-ppc", points, lanes=8)
    assert lanes[1]["status"] == alone[1]["status"] == "invalid"
    for a, b in ((lanes[0], alone[0]), (lanes[2], alone[2])):
        for key in ("status", "max_abs_error_after_Ts", "max_abs_torque", "torque_tv_rate",
                    "first_violation_time", "horizon_reached", "chattering"):
            assert _close(a[key], b[key]), key
    assert lanes[0]["max_abs_torque"] != lanes[2]["max_abs_torque"]   # the gains reached it


def _toy(sizes):
    def evaluator(scenario, name, points):
        sizes.append(len(points))
        return [{"status": "ok" if p["kp"] >= 20 else "left_funnel", "horizon_reached": True,
                 "final_time": 10.0, "first_violation_time": None if p["kp"] >= 20 else 0.5,
                 "max_abs_error_after_Ts": [1.0 / p["kp"] + 1e-5 * p["kd"]],
                 "max_abs_torque": [p["kp"] + p["kd"]], "chattering": False} for p in points]
    return evaluator


def test_nsga_and_cma_ask_whole_generations(paper):
    """NSGA-II's generations asked at once give the trials NSGA-II asks one by one (a
    generation is bred from the previous one, complete, either way). CMA-ES's generation
    asked at once is drawn from the same distribution (updated once a generation is told),
    but not with the same draws: Optuna's sampler, asked again before the generation's
    first trial is told, rebuilds its optimizer from the told generation and spends a draw
    of its seed on that. So a tune is reproducible for one batch setting (the store and the
    results file record it)."""
    sizes, one = [], []
    batched = tuning.search(paper, "ctc", [300.0], budget=80, evaluator=_toy(sizes))
    single = tuning.search(paper, "ctc", [300.0], budget=80, evaluator=_toy(one), batch=1)
    assert sizes == [8, 6, 6, 6, 1] + [6] * 8 + [5] and one == [1] * 80
    # a generation of 6 with the 2 starting points first (the front: a third of 80), then
    # CMA-ES's generations (6 for 2 parameters)
    front = [t.values for t in batched.trials if t.phase == "front"]
    assert front == [t.values for t in single.trials if t.phase == "front"]
    assert len(front) == 27
    again = tuning.search(paper, "ctc", [300.0], budget=80, evaluator=_toy([]))
    assert [t.values for t in again.trials] == [t.values for t in batched.trials]


def _counting(monkeypatch) -> list:
    """The trials' runs counted (not the letter's reference run, which sets the cap)."""
    runs, real = [], tuning.simulate

    def counted(scenario, law, **kwargs):
        if not isinstance(law, str):
            runs.append(1)
        return real(scenario, law, **kwargs)

    monkeypatch.setattr(tuning, "simulate", counted)
    return runs


class _Killed(Exception):
    pass


def _killed_after_three(scenario, store) -> None:
    """A tune into ``store`` killed right after its third trial was stored."""
    def stopping(name, number, trial, metrics):
        store.record(name, number, trial, metrics)
        if number == 2:
            raise _Killed
    with pytest.raises(_Killed):
        _tune(scenario, record=stopping)


def _tune(scenario, store=None, record=None, budget=8, **kwargs):
    return tuning.tune(scenario, ["ctc"], budget=budget, seed=3, jobs=1,
                       stored=store.stored() if store else None,
                       record=record or (store.record if store else None), **kwargs)


def test_an_interrupted_tune_resumes_without_a_run_repeated(short, tmp_path, monkeypatch):
    spec = trials.spec_of(short, ["ctc"], 8, 3, "default", None)
    (whole,) = _tune(short)
    runs = _counting(monkeypatch)

    with trials.TrialStore(tmp_path / "t", spec) as store:
        _killed_after_three(short, store)
    assert len(runs) == 3            # the first batch: the front's 3 (the 2 starting points)
    runs.clear()
    with trials.TrialStore(tmp_path / "t", spec) as store:
        assert store.resumed and sorted(store.stored()["ctc"]) == [0, 1, 2]
        (resumed,) = _tune(short, store)
    assert len(runs) == 5            # only the trials not stored
    assert [t.values for t in resumed.trials] == [t.values for t in whole.trials]
    assert [t.objectives for t in resumed.trials] == [t.objectives for t in whole.trials]
    assert resumed.values == whole.values and resumed.origin == whole.origin
    runs.clear()
    with trials.TrialStore(tmp_path / "t", spec) as store:
        _tune(short, store)
    assert runs == []                # everything stored: nothing runs


def test_a_tune_interrupted_in_its_cma_phase_resumes_to_the_same_result(short, tmp_path,
                                                                       monkeypatch):
    """CMA-ES keeps its state in the trials it asked: a resume that tells the stored trials
    again rebuilds it, and the search goes on as if never stopped."""
    budget = 33                      # a first phase of 11 trials: CMA-ES closes in
    spec = trials.spec_of(short, ["ctc"], budget, 3, "default", None)
    (whole,) = _tune(short, budget=budget)
    assert whole.sampler == "NSGA-II front + CMA-ES"
    with trials.TrialStore(tmp_path / "t", spec) as store:
        def stopping(name, number, trial, metrics):
            store.record(name, number, trial, metrics)
            if number == 14:         # inside CMA-ES's first generation (trials 11-16)
                raise _Killed
        with pytest.raises(_Killed):
            _tune(short, record=stopping, budget=budget)
    runs = _counting(monkeypatch)
    with trials.TrialStore(tmp_path / "t", spec) as store:
        (resumed,) = _tune(short, store, budget=budget)
    assert len(runs) == budget - 15  # only the trials not stored
    assert [t.values for t in resumed.trials] == [t.values for t in whole.trials]
    assert resumed.values == whole.values and resumed.origin == whole.origin


def test_a_store_of_another_tune_is_one_line(short, tmp_path):
    spec = trials.spec_of(short, ["ctc"], 8, 3, "default", None)
    with trials.TrialStore(tmp_path / "t", spec):
        pass
    with pytest.raises(ConfigError, match=r"holds another tune's trials \(differs in seed\)"):
        trials.TrialStore(tmp_path / "t", {**spec, "seed": 4})
    # a stored trial whose gains the search does not ask: the store is not this search's
    log = tuning.Log({0: ({"kp": 1.0, "kd": 1.0}, {})})
    with pytest.raises(ConfigError, match="the stored trial 0 of ctc has gains"):
        tuning.search(short, "ctc", [300.0], budget=4, log=log)


def test_tune_store_on_the_command_line(tmp_path, monkeypatch):
    """--store keeps every trial (load_study reads them, replay reruns one identically);
    the same command again runs nothing; another tune's store is one line, exit 2."""
    folder = tmp_path / "store"
    args = ["tune", "paper", "-c", "ctc", "--set", "sim.horizon=0.3", "--budget", "6",
            "--seed", "1", "--no-batch", "--jobs", "1", "--store", str(folder)]
    first = CliRunner().invoke(main, args)
    assert first.exit_code == 0, first.stderr
    frame = load_study(folder)
    assert len(frame) == 6 and list(frame["draw"]) == list(range(6))
    assert set(frame["controller"]) == {"ctc"} and "params.kp" in frame
    assert "tuning.feasible" in frame and "max_abs_torque_1" in frame
    again = trials.replay(folder, 4)
    assert again["identical"], again["differences"]
    assert again["gains"] == frame.loc[4, ["params.kp", "params.kd"]].rename(
        lambda k: k.split(".")[1]).to_dict()
    runs = _counting(monkeypatch)
    second = CliRunner().invoke(main, args)
    assert second.exit_code == 0, second.stderr
    said = " ".join(second.stderr.split())
    assert "resuming" in said and "(6 trials stored)" in said
    assert runs == [] and second.stdout == first.stdout.replace(
        first.stdout.splitlines()[0], second.stdout.splitlines()[0])
    other = CliRunner().invoke(main, [*args[:-6], "2", *args[-5:]])
    errors = [line for line in other.stderr.splitlines() if line.startswith("error:")]
    assert other.exit_code == 2 and len(errors) == 1
    assert "differs in seed" in " ".join(other.stderr.split()), other.stderr
    assert len(load_study(folder)) == 6                  # nothing written into it


def test_the_batch_choice_does_not_depend_on_jobs(short, monkeypatch):
    seen = []

    def choice(scenario, laws, runs, workers, words):
        seen.append(workers)
        return 32, f"lock-step batches of {words[0]} (...; {words[2]} for one run at a time)"

    monkeypatch.setattr(tuning, "batch_choice", choice)
    lanes, line = tuning.batching(short, ["ctc"], 200)
    assert seen == [1] and lanes == tuning.LANES == 24
    assert f"batches of {tuning.BATCH} trials" in line and "--no-batch for one" in line


def test_the_tuned_point_must_be_converged_at_the_step(paper):
    """A candidate that halving dt moves (the discontinuous sgn of ntsm-feng2002, phi = 0,
    chatters at the step's scale) breaks the step constraint: the next candidate is chosen,
    and the refused one is counted infeasible by "step"."""
    sc = load("paper", ["sim.horizon=3.0"])
    good = sc.gains("ntsm-feng2002").values()
    stiff = {**good, "phi": 0.0}
    assert tuning.step_converged(sc, "ntsm-feng2002", good) == ""
    why = tuning.step_converged(sc, "ntsm-feng2002", stiff)
    assert why.startswith("not converged at the step over 3 s: convergence: halving dt")

    def trial(number, values, error):
        return tuning.Trial(number, values, (error, 50.0), {"funnel": 0.0, "cap": 0.0}, "ok",
                            3.0, error, [50.0], True)

    trials_ = [trial(0, good, 2e-4), trial(1, stiff, 1e-4)]
    assert tuning.select(trials_).number == 1               # the smaller error, unchecked
    best, checked = tuning.choose(trials_, lambda v: tuning.step_converged(
        sc, "ntsm-feng2002", v))
    assert best.number == 0 and checked[1].violations["step"] > 0 and not checked[1].feasible
    assert checked[1].message == why
    assert tuning.choose(trials_[1:], lambda v: why) == (None, [checked[1]])


def test_the_step_check_refuses_a_loop_that_chatters_at_the_step():
    """atntsm's best candidate of the shipped 300-evaluation search (epsilon = 3.92e-5):
    halving dt leaves its error where it is but moves its torque's TV rate by multiples
    (its arctan layer is faster than dt resolves: numerical chattering, under the
    chattering threshold). The error-and-state criterion alone passes it; with the TV rate
    the step check refuses it. The shipped gains pass both."""
    from manipctl.paper.compare import with_gains
    from manipctl.simulation import convergence_check

    sc = load("paper", ["sim.horizon=3.0"])
    stiff = {**sc.gains("atntsm").values(), "p": 5, "q": 3, "b": 9.488, "k": 4.841,
             "epsilon": 3.923e-05}
    rep = convergence_check(with_gains(sc, "atntsm", **stiff), "atntsm")
    assert rep.relative_change < tuning.STEP_CHANGE and rep.max_state_difference < tuning.STEP_Q
    assert rep.tv_rate_change > 2.0 and "the torque's TV rate by" in rep.describe()
    assert "TV rate" in tuning.step_converged(sc, "atntsm", stiff)
    assert tuning.step_converged(sc, "atntsm", sc.gains("atntsm").values()) == ""


def test_the_step_check_refuses_a_loop_faster_than_rk4_resolves(paper):
    """atntsm's best candidate once the TV rate was checked (p = 11, q = 7, epsilon =
    4.33e-5): halving dt moves neither its error, its state nor its torque's TV rate enough
    on the paper scenario, yet its arctan layer is faster than RK4 at dt resolves (omega_max
    dt = 3.7; on the nominal arm the recorded s' missed the law's reaching identity inside
    the layer by 0.57 at dt and by 3e-6 at dt/4). The bandwidth refuses it."""
    stiff = {**paper.gains("atntsm").values(), "p": 11, "q": 7, "b": 9.694, "k": 4.055,
             "epsilon": 4.33e-05}
    why = tuning.step_converged(paper, "atntsm", stiff)
    assert why.startswith("not resolved by the step: the closed loop's bandwidth"), why
    assert float(why.split("omega dt = ")[1].split()[0]) > tuning.STEP_RADIUS


def test_the_step_radius_is_inside_rk4s_stability_region():
    """Every h lambda in the left half-plane with |h lambda| <= STEP_RADIUS is stable for
    classical RK4 (|R(z)| <= 1, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24), and the region ends
    on the real axis just past it (at 2.785)."""
    import numpy as np

    def amplification(z):
        return np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)

    r, theta = np.meshgrid(np.linspace(0.0, tuning.STEP_RADIUS, 400),
                           np.linspace(np.pi / 2, np.pi, 400))
    assert np.all(amplification(r * np.exp(1j * theta)) <= 1 + 1e-12)
    assert amplification(-2.78) < 1 < amplification(-2.79)


def test_make_run_shows_the_shipped_tuning_run_of_the_shipped_gains(paper):
    """`make run` passes the shipped fronts file to compare (the report's fronts figure),
    and that file is the tuning run whose tuned gains paper.toml ships: every law searched
    with the same budget, each tuned law's section equal to its tuned gains, the letter's
    law keeping its printed gains."""
    import re
    from pathlib import Path

    from manipctl import controllers
    from manipctl.paper import fronts

    root = Path(__file__).resolve().parents[1]
    make = (root / "Makefile").read_text()
    shipped = re.search(r"^TUNING := (\S+)$", make, re.MULTILINE).group(1)
    assert re.search(r"^run: .*\n\t.*manipctl compare paper .*--tuning \$\(TUNING\)", make,
                     re.MULTILINE)
    doc = fronts.read(root / shipped)
    assert doc["scenario"] == "paper" and doc["budget"] == tuning.BUDGET
    searched = [n for n in controllers.names() if controllers.get(n).space is not None]
    assert set(searched) <= set(doc["laws"])
    for name in searched:
        law = doc["laws"][name]
        assert law["evaluations"] == tuning.BUDGET and "trials" not in law
        if name == tuning.REFERENCE:
            assert paper.gains(name).values() != law["gains"]      # printed, not tuned
        else:
            assert paper.gains(name).values() == law["gains"], name
            if law["origin"].startswith("tuned"):
                assert controllers.get(name).gains_origin == law["origin"], name
    # the report's row of a law kept by the step check says so (not "none within the cap");
    # no law of the shipped run is (atntsm was before the graded violations): one made so
    kept = {**doc["laws"]["atntsm"], "best": None, "best_trial": None,
            "origin": "kept: the 8 best feasible trials within the cap are not converged at "
                      "the step (NSGA-II front + TPE seed 0)"}
    stepped = {**doc, "laws": {**doc["laws"], "atntsm": kept}}
    rows = {r[0]: r for b in fronts.section(stepped, None) if hasattr(b, "rows")
            for r in b.rows}
    assert rows["atntsm"][4] == "none converged at the step"
    assert rows["ctc"][4] == "none within the cap"


def test_a_resumed_tune_reports_the_search_time_not_the_resume(tmp_path, monkeypatch):
    """The store keeps the search's own wall time: a resume that runs nothing reports the
    first session's time (the old code wrote the resume's few seconds); one that runs
    the missing trials adds its own to the stored time."""
    import json

    folder = tmp_path / "store"
    args = ["tune", "paper", "-c", "ctc", "--set", "sim.horizon=0.3", "--budget", "4",
            "--seed", "2", "--no-batch", "--jobs", "1", "--store", str(folder)]
    first = CliRunner().invoke(main, [*args, "--fronts", str(tmp_path / "a.json")])
    assert first.exit_code == 0, first.stderr
    searched = json.loads((tmp_path / "a.json").read_text())["wall_time_s"]
    clock = iter(range(10**6, 10**7, 1000))          # a resume that "takes" 1000 s a call
    monkeypatch.setattr(trials, "clock", lambda: float(next(clock)))
    again = CliRunner().invoke(main, [*args, "--fronts", str(tmp_path / "b.json")])
    assert again.exit_code == 0, again.stderr
    assert json.loads((tmp_path / "b.json").read_text())["wall_time_s"] == searched
    with trials.TrialStore(folder, trials.spec_of(load("paper", ["sim.horizon=0.3"]),
                                                  ["ctc"], 4, 2, tuning.Objective().text,
                                                  None)) as store:
        assert store.earlier == searched and store.finish() == searched


def test_the_store_adds_the_time_of_a_session_that_ran_trials(short, tmp_path, monkeypatch):
    """An interrupted session's time is kept up to its last stored trial, and the session
    that runs the rest adds its own."""
    spec = trials.spec_of(short, ["ctc"], 8, 3, "default", None)
    ticks = iter(float(k) for k in range(0, 10**6, 10))
    monkeypatch.setattr(trials, "clock", lambda: next(ticks))

    with trials.TrialStore(tmp_path / "t", spec) as store:
        _killed_after_three(short, store)
        kept = store.search_seconds
    assert kept > 0
    with trials.TrialStore(tmp_path / "t", spec) as store:
        assert store.earlier == pytest.approx(kept - 10.0)   # the last record's clock
        _tune(short, store)
        total = store.finish()
    assert total > kept - 10.0
