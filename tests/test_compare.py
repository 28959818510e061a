"""``manipctl compare`` and ``manipctl tune``: every controller on the identical scenario,
failures recorded and never fatal, bad input rejected before anything is written."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from manipctl import controllers
from manipctl.cli import main
from manipctl.paper import tuning
from manipctl.paper.compare import compare
from manipctl.paper.ranking import OUTCOMES, dominates, pareto, ranked, status_text
from manipctl.scenario import load
from manipctl.simulation import simulate

SHORT = ["--set", "sim.horizon=1.5"]


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp") / "run"
    res = CliRunner().invoke(main, ["compare", "paper", "--out", str(out), *SHORT,
                                    "--set", "controllers.ctc.kp=1e12",
                                    "--gammas", "0.4,0.8", "--draws", "2"])
    return res, out


def test_compare_writes_every_controller(compared):
    res, out = compared
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc["controllers"]) == set(controllers.names())
    run_keys = set(simulate(load("paper", ["sim.horizon=0.01"]), "ctc").metrics)
    for entry in doc["controllers"].values():
        assert run_keys <= set(entry)                      # the keys of `run`
        assert entry["outcome"] in OUTCOMES
        assert entry["outcome"] == entry["status"]         # one status
        for key in ("control_energy_transient", "control_energy_steady",
                    "meets_specification", "omega_max", "gains_origin"):
            assert key in entry, key
    assert set(doc["gamma_study"]) == {"gamma=0.4", "gamma=0.8"}
    front = doc["pareto"]
    ranked_names = [k for layer in front["layers"] for k in layer]
    assert sorted(ranked_names + list(front["not_ranked"])) == sorted(controllers.names())
    assert "ctc" in front["not_ranked"]                       # it diverged
    # only the runs that kept the funnel are ranked; the others are listed with their exit
    for k in ranked_names:
        assert doc["controllers"][k]["outcome"] == "ok", k
    for k, why in front["not_ranked"].items():
        if doc["controllers"][k]["outcome"] == "left_funnel":
            assert why.startswith("left the funnel at t ="), (k, why)
    assert len(front["objectives"]) == 4
    rob = doc["robustness"]
    assert set(rob["sampled"]) == set(controllers.names())
    assert rob["montecarlo"]["draws"] == 2
    assert all(v["simulated"] == 2 for v in rob["montecarlo"]["laws"].values())
    # 2 draws do not fill a batch: said in the document and on the command line
    assert rob["montecarlo"]["engine"].startswith("one run at a time: lock-step batches")
    assert f"MC column (printed): {rob['montecarlo']['engine']}" in res.output
    assert len(rob["apriori"]) == 9
    assert rob["long_run"]["dt"] == pytest.approx(1e-4)
    assert rob["long_run_half_step"]["dt"] == pytest.approx(5e-5)
    for run in (rob["long_run"], rob["long_run_half_step"]):   # a run that stopped: before
        assert run["final_time"] == 40.0 or run["status"] != "ok"
    assert sorted(float(r) for r in rob["ladder"]) == [500.0, 1000.0, 2000.0, 5000.0,
                                                       10000.0]
    for name in ("report.md", "report.html", "figures/fig01_tracking_q1.png",
                 "gamma/gamma_effort.png"):
        assert (out / name).is_file(), name


def test_failing_controller_is_reported_not_fatal(compared):
    """ctc with kp = 1e12 blows up: its outcome says so and the others still ran."""
    res, out = compared
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["controllers"]["ctc"]["outcome"] == "diverged"
    assert doc["controllers"]["ftnhc-ppc"]["outcome"] == "ok"
    assert "`ctc` diverged at t = " in (out / "report.md").read_text()
    assert "ctc" in res.output


def test_summary_table_fits_80_columns_with_whole_names(compared):
    """The table on stdout: every line within 80 columns (the runner's width), every
    controller's name whole."""
    res, _ = compared
    lines = res.stdout.splitlines()
    assert lines and max(len(line) for line in lines) <= 80
    rows = {w[1] for w in map(str.split, lines) if len(w) > 1 and (w[0].isdigit()
                                                                  or w[0] == "-")}
    assert set(controllers.names()) <= rows


def test_report_html_is_self_contained(compared):
    _, out = compared
    html = (out / "report.html").read_text()
    assert html.startswith("<!DOCTYPE html>")
    assert html.count("data:image/png;base64,") >= 10
    assert 'src="figures/' not in html and 'src="gamma/' not in html
    md = (out / "report.md").read_text()
    for key in ("funnel", "a-priori", "faster", "effort", "l2", "gamma-z", "gamma-effort",
                "faults", "superior"):
        assert f"Claim '{key}'" in md
    assert "Check 'l2-lemma1'" in md and "Implementation consistency" in md
    departures = md[md.index("Every departure from the sources"):md.index("Where the gains")]
    for law, text in (("hinf-chen1994", "R = f gamma^2 I is this project's rule"),
                      ("ntsm-feng2002", "the boundary layer replaces sgn"),
                      ("ppc-br2014", "applied joint by joint"), ("ctc", "none in the law")):
        assert f"| {law} |" in departures and text in departures, law


def test_report_says_what_the_data_say(compared):
    """No false statement: the letter's peak torque at its own instant (not t = 0), no
    'tuned' for a law that was not, a diverged run said to diverge (never 'left at'), no
    settling time for a run that stopped."""
    _, out = compared
    md = (out / "report.md").read_text()
    doc = json.loads((out / "metrics.json").read_text())
    ref = doc["controllers"]["ftnhc-ppc"]
    t_peak = max(zip(ref["max_abs_torque"], ref["peak_torque_time"], strict=True))[1]
    assert t_peak > 0.3 and f"at t = {t_peak:.4g} s" in md
    assert "occurs at t = 0" not in md
    gains = md[md.index("## Controllers and gains"):md.index("## How to read")]
    for line in gains.splitlines():
        if line.startswith(("| ftnhc-ppc-guarded", "| ftnhc-ppc |", "| ftnhc |")):
            assert "tuned" not in line, line
    assert "`ctc` diverged at t =" in md and "ctc (left at" not in md
    assert doc["controllers"]["ctc"]["settling_time"] == [None, None]
    assert "n/a (diverged" in md


def test_compare_both_models(tmp_path):
    """One folder per model; with --timeseries each holds every run, read back by label
    (``load_run``) equal to the run simulated alone."""
    from manipctl.output import load_run

    out = tmp_path / "both"
    res = CliRunner().invoke(main, ["compare", "--out", str(out), "--controller",
                                    "ftnhc-ppc,ctc", "--models", "printed,lagrange",
                                    "--no-gamma", "--no-figures", "--draws", "2",
                                    "--timeseries", *SHORT])
    assert res.exit_code == 0, res.output
    for model in ("printed", "lagrange"):
        doc = json.loads((out / model / "metrics.json").read_text())
        assert doc["plant"]["model"] == model
        assert set(doc["controllers"]) == {"ftnhc-ppc", "ctc"}
        run = load_run(out / model, "ctc")
        assert run.metrics == doc["controllers"]["ctc"] and run.scenario.plant.model == model
        alone = simulate(load("paper", [*SHORT[1::2], f'plant.model="{model}"']), "ctc")
        assert run.stored["t"].size == alone.t.size + 1         # then the horizon's row
        assert (run.joints("q", 2)[:-1] == alone.q).all()
    assert "Where the plant models differ" in (out / "report.md").read_text()


@pytest.mark.parametrize("args,needle", [
    (["--controller", "ftnhc-ppc,nonsense"], "unknown controller 'nonsense'"),
    (["--gammas", "0.4,-1"], "--gammas"),
    (["--set", "controllers.hinf-chen1994.r_fraction=5"],
     "controllers.hinf-chen1994.r_fraction: must lie in (0, 1)"),
    (["--set", "controllers.ppc-br2014.rho2_0=0.2"],
     "controllers.ppc-br2014.rho2_0: must exceed the initial velocity error"),
    (["--draws", "-1"], "--draws"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, args, needle):
    out = tmp_path / "bad"
    res = CliRunner().invoke(main, ["compare", "--out", str(out), *args])
    assert res.exit_code == 2
    assert needle in res.output and res.output.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize("args,needle", [
    (["--set", "controllers.ppc-br2014.rho2_0=0.2", "-c", "ppc-br2014"],
     "controllers.ppc-br2014.rho2_0: must exceed the initial velocity error"),
    (["--set", "controllers.hinf-chen1994.r_fraction=0", "-c", "hinf-chen1994"],
     "controllers.hinf-chen1994.r_fraction: must lie in (0, 1)"),
    (["--jobs", "0"], "--jobs: must be >= 1"),
])
def test_tune_bad_input_is_one_line_and_writes_nothing(tmp_path, args, needle):
    from importlib import resources

    path = tmp_path / "paper.toml"
    text = (resources.files("manipctl") / "scenarios" / "paper.toml").read_text()
    path.write_text(text)
    res = CliRunner().invoke(main, ["tune", str(path), *args, "--write", str(path),
                                    "--out", str(tmp_path / "tune.json")])
    assert res.exit_code == 2
    assert needle in res.output and res.output.count("\n") == 1
    assert path.read_text() == text and not (tmp_path / "tune.json").exists()


def test_study_survives_a_raising_controller(monkeypatch):
    """An exception inside one controller's run becomes outcome 'error'."""
    import manipctl.paper.compare as cmp

    real = cmp.simulate

    def flaky(sc, law, **kw):
        if law.name == "ctc":
            raise RuntimeError("boom")
        return real(sc, law, **kw)

    monkeypatch.setattr(cmp, "simulate", flaky)
    entries = compare(load("paper", ["sim.horizon=0.2"]), ["ftnhc-ppc", "ctc"])
    assert [e.outcome for e in entries] == ["ok", "error"]
    assert "boom" in entries[1].message
    assert ranked(entries)[-1].label == "ctc"


def test_one_status_everywhere():
    """A law without a barrier that leaves the funnel: status "left_funnel" in the run, the
    comparison and its text (time and joint), and it runs on to the horizon."""
    sc = load("paper", ["sim.horizon=0.5"])
    r = simulate(sc, "ctc")
    assert r.status == "left_funnel" and r.horizon_reached
    (e,) = compare(sc, ["ctc"])
    assert e.outcome == "left_funnel"
    assert status_text(e.document()) == (f"left the funnel at t = {r.event['time']:.4g} s "
                                         f"(joint {r.event['joint']})")
    stopped = {"status": "left_funnel", "horizon_reached": False,
               "event": {"time": 0.5, "joint": 2}}
    assert status_text(stopped) == "left the funnel at t = 0.5 s (joint 2); stopped there"
    assert status_text({"status": "diverged", "event": {"time": 0.7683, "joint": 1}}) == \
        "diverged at t = 0.7683 s (joint 1)"


def test_pareto_layers():
    """Layer 1 holds exactly the laws no other law dominates; a dominated law is never on
    it; runs that diverged are not ranked."""
    def doc(*values, outcome="ok"):
        keys = ("max_abs_error_after_Ts", "max_abs_torque", "torque_tv_rate", "omega_max")
        return {"outcome": outcome, "horizon_reached": outcome != "diverged",
                **dict(zip(keys, values, strict=True))}

    docs = {"a": doc(1e-4, 70.0, 100.0, 1e4), "b": doc(1e-2, 20.0, 30.0, 5.0),
            "c": doc(2e-2, 30.0, 40.0, 6.0), "d": doc(1e-4, 70.0, 100.0, 2e4),
            "e": doc(1e-5, 10.0, 10.0, 1.0, outcome="diverged")}
    layers, rest = pareto(docs)
    assert layers == [["a", "b"], ["c", "d"]] and rest == ["e"]
    assert dominates((1, 1, 1, 1), (1, 2, 1, 1)) and not dominates((1, 1, 1, 1), (1, 1, 1, 1))


def test_pareto_layers_rank_funnel_keepers_once_per_family():
    """A run that left the funnel is listed apart with its exit time, however good its
    numbers; a second law of one family (atntsm beside ntsm-feng2002) is counted once."""
    from manipctl.paper.ranking import why_not_ranked

    def doc(err, outcome="ok", family=None, exit_time=None):
        return {"outcome": outcome, "horizon_reached": True, "family": family,
                "event": {"time": exit_time, "joint": 1} if exit_time else None,
                "max_abs_error_after_Ts": err, "max_abs_torque": 50.0,
                "torque_tv_rate": 10.0, "omega_max": 5.0}

    docs = {"ntsm-feng2002": doc(1e-4, family="ntsm-feng2002"),
            "atntsm": doc(1e-5, family="ntsm-feng2002"),
            "ctc": doc(1e-9, outcome="left_funnel", exit_time=0.722),
            "ftnhc-ppc": doc(2e-4)}
    layers, rest = pareto(docs)
    assert layers == [["ntsm-feng2002"], ["ftnhc-ppc"]]
    assert set(rest) == {"atntsm", "ctc"}
    assert why_not_ranked("ctc", docs) == "left the funnel at t = 0.722 s (joint 1)"
    assert why_not_ranked("atntsm", docs) == ("kept the funnel; counted with ntsm-feng2002, "
                                              "the same law family")

def test_update_sections_keeps_everything_else():
    text = ("# head\n[control]\ncontroller = \"x\"\n\n[controllers.ctc]    # old\nkp = 1.0\n"
            "kd = 2.0\n\n# the step\n[sim]\ndt = 1e-4\n")
    new = tuning.update_sections(text, {"ctc": "[controllers.ctc]\nkp = 3.0\nkd = 4.0\n",
                                        "atntsm": "[controllers.atntsm]\nk = 1.0\n"})
    assert "kp = 3.0" in new and "kp = 1.0" not in new
    assert "# head" in new and "# the step\n[sim]" in new
    assert new.index("[controllers.atntsm]") < new.index("[sim]")
    import tomllib

    table = tomllib.loads(new)
    assert table["controllers"]["ctc"] == {"kp": 3.0, "kd": 4.0}


def test_shipped_gains_meet_the_objective(paper):
    """The tuned gains in paper.toml meet the tuning's constraints: the funnel kept for the
    whole run, no chattering, and the peak-torque cap of ftnhc-ppc."""
    ref = simulate(paper, "ftnhc-ppc").metrics["max_abs_torque"]
    capped = tuning.Objective(("max_abs_error_after_Ts",))
    for c in controllers.BUILTIN:
        if not c.gains_origin.startswith("tuned"):
            continue
        m = simulate(paper, c.name).metrics
        t = tuning.judge(0, {}, m, ref, capped, paper.sim.horizon)
        assert t.feasible and t.within_cap, (c.name, t.violations)


def test_gains_defaults_are_the_shipped_gains(paper):
    """Each gains class's defaults equal the [controllers.<name>] section of paper.toml
    (`manipctl controllers` prints the defaults), but for a law whose paper.toml gains are
    its design rule's."""
    for c in controllers.BUILTIN:
        if c.design_rule is not None and paper.gains(c.name) == c.make_gains(
                c.design_rule(paper)):
            continue
        assert paper.gains(c.name) == c.gains(), c.name


def test_controllers_command_lists_sources_and_gains():
    res = CliRunner().invoke(main, ["controllers"])
    assert res.exit_code == 0
    for name in controllers.names():
        assert name in res.output
    for text in ("Feng", "Chen", "Bechlioulis", "Spong", "stand-in", "phi=0.000325"):
        assert text in res.output


def test_tune_prints_toml_and_edits_in_place(tmp_path):
    """`manipctl tune`: stdout is valid TOML (the chosen [controllers.ctc] section, prose in
    comments; progress on stderr); with --write the file, reached through a symbolic link,
    is edited in place: comments, the link and the file's mode kept, the choice the best
    feasible trial within the cap."""
    import os
    import stat
    import tomllib
    from importlib import resources

    real = tmp_path / "real.toml"
    real.write_text((resources.files("manipctl") / "scenarios" / "paper.toml").read_text())
    real.chmod(0o640)
    link = tmp_path / "paper.toml"
    link.symlink_to(real)
    res = CliRunner().invoke(
        main, ["tune", str(link), "--controller", "ctc", "--set", "sim.horizon=1.5",
               "--budget", "12", "--write", str(link), "--out", str(tmp_path / "tune.json")])
    assert res.exit_code == 0, res.stderr
    table = tomllib.loads(res.stdout)
    assert set(table) == {"controllers"} and set(table["controllers"]) == {"ctc"}
    assert "objective" in res.stderr
    doc = json.loads((tmp_path / "tune.json").read_text())
    result = doc["laws"]["ctc"]
    chosen = result["gains"]
    assert table["controllers"]["ctc"] == chosen
    assert len(result["trials"]) == 12
    fit = [t for t in result["trials"] if t["feasible"] and t["within_cap"]]
    if fit:
        assert min(t["error"] for t in fit) == next(t["error"] for t in fit
                                                    if t["values"] == chosen)
    assert link.is_symlink() and stat.S_IMODE(os.stat(real).st_mode) == 0o640
    sc = load(str(link))
    assert sc.gains("ctc").kp == chosen["kp"] and sc.gains("ctc").kd == chosen["kd"]
    assert "# q_d = (sin 1.5 t, 1.5 cos t)" in real.read_text()       # comments kept
    assert f"[controllers.ctc]    # {result['origin']}" in real.read_text()


def test_tune_keeps_the_scenarios_gains_when_nothing_is_feasible(monkeypatch):
    """With a torque cap no trial meets, the law keeps the scenario's gains and its origin
    says so."""
    import manipctl.paper.tuning as tn

    real = tn.reference_cap
    monkeypatch.setattr(tn, "reference_cap",
                        lambda sc, on_compile=None: ([1e-3, 1e-3], real(sc, on_compile)[1]))
    sc = load("paper", ["sim.horizon=0.3"])
    (t,) = tn.tune(sc, ["ctc"], budget=3, jobs=1,
                   objective=tn.Objective(("max_abs_error_after_Ts",)))
    assert t.origin.startswith("kept: none of 3 trials feasible within the cap (TPE seed 0)")
    assert t.gains == sc.gains("ctc") and t.best is None


def test_compare_without_the_letters_law(tmp_path):
    """The claims need ftnhc-ppc; without it the report says so instead of failing."""
    out = tmp_path / "no-ref"
    res = CliRunner().invoke(main, ["compare", "--out", str(out), "--controller", "ctc",
                                    "--no-gamma", "--no-figures", "--models",
                                    "printed,lagrange", "--set", "sim.horizon=0.5"])
    assert res.exit_code == 0, res.output
    assert "No claim is checked" in (out / "report.md").read_text()


def test_gamma_study_reuses_the_run_at_the_scenarios_gamma(monkeypatch):
    """gamma = the scenario's (0.8, the letter's) is the comparison's ftnhc-ppc run: reused,
    not simulated again; every entry's convergence check lands in metrics.json, variants
    included."""

    import manipctl.paper.compare as cmp
    from manipctl.metrics import worst_joint

    real, calls = cmp.simulate, []

    def counted(sc, law, **kw):
        calls.append((law.name, law.gains.gamma if law.name == "ftnhc-ppc" else None))
        return real(sc, law, **kw)

    monkeypatch.setattr(cmp, "simulate", counted)
    sc = load("paper", ["sim.horizon=0.2"])
    study = cmp.run_study(sc, ["ftnhc-ppc"], (0.4, 0.8), check_convergence=True, robust=False)
    # then the gamma study over the longer horizon ('l2') and the run without faults
    # ('faults': the fault sensitivity's denominator)
    assert calls == [("ftnhc-ppc", 0.8), ("ftnhc-ppc", 0.4), ("ntsm-feng2002", None),
                     ("ftnhc-ppc", 0.4), ("ftnhc-ppc", 0.8), ("ftnhc-ppc", 0.8)]
    assert [e.scenario.sim.horizon for e in study.gamma_long] == [cmp.L2_HORIZON] * 2
    assert set(study.faultless) == {"ftnhc-ppc"} and len(study.faultless["ftnhc-ppc"]) == 2
    (mine,), (g04, g08) = study.entries, study.gammas
    assert g08.label == "gamma=0.8" and g08.result is mine.result
    assert g04.result is not mine.result
    assert g08.scenario.gains("ftnhc-ppc").gamma == 0.8
    doc = study.document()
    assert doc["gamma_study"]["gamma=0.8"]["convergence"] == \
        doc["controllers"]["ftnhc-ppc"]["convergence"]
    assert all("convergence" in v for v in doc["variants"].values()) and doc["variants"]
    with pytest.raises(ValueError, match="missing"):
        worst_joint([1.0], missing="zero")
