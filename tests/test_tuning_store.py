"""Tuning through the batch engine and the study store: a batch of trials is the runs one at
a time (to rounding), NSGA-II asks whole generations (the same trials as asked one by one),
TPE its batch; every trial stored as it is told, an interrupted tune resumed without a run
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


def test_nsga_asks_whole_generations_and_tpe_its_batch(paper):
    """NSGA-II's generations asked at once give the trials NSGA-II asks one by one (a
    generation is bred from the previous one, complete, either way); TPE asks BATCH at a
    time (its constant liar spreads the batch)."""
    sizes, one = [], []
    batched = tuning.search(paper, "ctc", [300.0], budget=80, evaluator=_toy(sizes))
    single = tuning.search(paper, "ctc", [300.0], budget=80, evaluator=_toy(one), batch=1)
    assert sizes == [12, 10, 10, 8, 20, 20] and one == [1] * 80
    # a generation of 10 with the 2 starting points first, then TPE's batches
    front = [t.values for t in batched.trials if t.phase == "front"]
    assert front == [t.values for t in single.trials if t.phase == "front"]
    assert len(front) == 40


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


def _tune(scenario, store=None, record=None, **kwargs):
    return tuning.tune(scenario, ["ctc"], budget=8, seed=3, jobs=1,
                       stored=store.stored() if store else None,
                       record=record or (store.record if store else None), **kwargs)


def test_an_interrupted_tune_resumes_without_a_run_repeated(short, tmp_path, monkeypatch):
    spec = trials.spec_of(short, ["ctc"], 8, 3, "default", None)
    (whole,) = _tune(short)
    runs = _counting(monkeypatch)

    with trials.TrialStore(tmp_path / "t", spec) as store:
        _killed_after_three(short, store)
    assert len(runs) == 4            # the first batch of the front (2), then 2 of the next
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
    assert rows["fast-tsm-yu2005"][4] == "none within the cap"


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
