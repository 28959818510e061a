"""Replaying run k of a study alone gives bit-identical metrics."""

from click.testing import CliRunner

import manipctl
from manipctl.cli import main
from manipctl.studies import builders, replay, study


def test_replay_reproduces_every_stored_run_bit_for_bit(tmp_path):
    spec = builders.montecarlo("paper", ["sim.horizon=1.2"], runs=3, seed=21,
                               controllers=["ftnhc-ppc", "ftnhc"])
    directory, _ = study.run(spec, tmp_path / "mc", jobs=2, chunk=1, figures=False)
    df = manipctl.load_study(directory)
    for k in range(spec.n_runs):
        outcome = replay.replay(directory, k)
        assert outcome["identical"], (k, outcome["differences"])
        assert outcome["row"]["seed"] == df.loc[k, "seed"]
        assert outcome["result"].metrics["max_abs_error"] == outcome["row"]["metrics"][
            "max_abs_error"]


def test_replay_cli(tmp_path):
    spec = builders.montecarlo("paper", ["sim.horizon=1.2"], runs=2, seed=4)
    directory, _ = study.run(spec, tmp_path / "mc", jobs=1, figures=False)
    res = CliRunner().invoke(main, ["replay", str(directory), "1", "--out",
                                    str(tmp_path / "run1")])
    assert res.exit_code == 0, res.output
    assert "identical" in res.output and (tmp_path / "run1" / "metrics.json").is_file()
    bad = CliRunner().invoke(main, ["replay", str(directory), "5"])
    assert bad.exit_code == 2 and "runs 0..1" in bad.output
    missing = CliRunner().invoke(main, ["replay", str(tmp_path / "nothing"), "0"])
    assert missing.exit_code == 2


def test_replay_simulates_the_run_once(tmp_path, monkeypatch):
    import manipctl.simulation as simulation

    spec = builders.montecarlo("paper", ["sim.horizon=0.5"], runs=2, seed=8)
    directory, _ = study.run(spec, tmp_path / "mc", jobs=1, figures=False)
    real, calls = simulation.simulate, []

    def counted(*args, **kwargs):
        calls.append(args[1] if len(args) > 1 else kwargs.get("controller"))
        return real(*args, **kwargs)

    monkeypatch.setattr(simulation, "simulate", counted)
    outcome = replay.replay(directory, 1)
    assert calls == [outcome["row"]["controller"]]
    assert outcome["identical"] and outcome["stored"]["run"] == 1
    assert outcome["scenario"].control.seed == outcome["row"]["seed"]
    assert outcome["result"].metrics["max_abs_error"] == outcome["row"]["metrics"][
        "max_abs_error"]
