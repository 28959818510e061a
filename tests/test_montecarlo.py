"""Monte Carlo studies: distributions, seeds, identical stores serially / on processes /
on Dask, interruption and resume, retries of dead workers, bad input."""

import contextlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl.cli import main
from manipctl.errors import ConfigError
from manipctl.scenario import montecarlo as distributions
from manipctl.studies import builders, seeds, study
from manipctl.studies.store import VOLATILE, Store

SHORT = ["sim.horizon=1.5"]


def frame(path):
    return manipctl.load_study(path).drop(columns=list(VOLATILE))


def same_store(a, b):
    fa, fb = frame(a), frame(b)
    assert fa.equals(fb)
    with Store(a) as sa, Store(b) as sb:
        ta, tb = sa.trajectories(), sb.trajectories()
    assert ta.keys() == tb.keys()
    assert all(ta[k].tobytes() == tb[k].tobytes() for k in ta)


# ---------------------------------------------------------------------- draws
def test_seeds_depend_on_study_seed_and_draw_only():
    assert len({seeds.run_seed(5, k) for k in range(200)}) == 200
    assert seeds.run_seed(5, 3) != seeds.run_seed(6, 3)
    a = seeds.generator(5, 3).uniform(size=4)
    assert np.array_equal(a, np.random.default_rng(np.random.SeedSequence([5, 3])).uniform(
        size=4))


def test_distributions_draw_within_their_support_and_moments():
    rng = np.random.default_rng(0)
    u = distributions.parse_one("x", {"dist": "uniform", "low": [0.9, 0.4], "high": [1.1, 0.6]})
    s = distributions.parse_one("m", {"dist": "scale", "low": 0.8, "high": 1.2})
    g = distributions.parse_one("g", {"dist": "normal", "mean": 2.0, "std": 0.5})
    xs = np.array([u.draw(rng, [1.0, 0.5]) for _ in range(4000)])
    assert np.all((xs >= [0.9, 0.4]) & (xs <= [1.1, 0.6]))
    np.testing.assert_allclose(xs.mean(axis=0), [1.0, 0.5], atol=4 * 0.2 / np.sqrt(12 * 4000))
    ms = np.array([s.draw(rng, 1.5) for _ in range(4000)])
    assert ms.min() >= 1.2 and ms.max() <= 1.8
    gs = np.array([g.draw(rng, None) for _ in range(4000)])
    assert abs(gs.mean() - 2.0) < 4 * 0.5 / np.sqrt(4000)
    assert abs(gs.std() - 0.5) < 0.05


@pytest.mark.parametrize("table, match", [
    ({"dist": "uniform", "low": 2.0, "high": 1.0}, "low < high"),
    ({"dist": "normal", "mean": 1.0, "std": -1.0}, "std: must be > 0"),
    ({"dist": "scale", "low": -0.5, "high": 1.0}, "scale factor"),
    ({"dist": "beta", "low": 0.0, "high": 1.0}, "unknown distribution"),
    ({"dist": "uniform", "low": 0.0}, "needs 'high'"),
    ({"dist": "uniform", "low": 0.0, "high": 1.0, "mode": 2}, "unknown parameter"),
])
def test_invalid_distributions_are_one_line_errors(table, match):
    with pytest.raises(ConfigError, match=match):
        distributions.parse_one("plant.actual.m2", table)


def test_draws_are_applied_to_the_scenario_and_recorded():
    spec = builders.montecarlo("paper", SHORT, runs=4, seed=11)
    sc, params, seed = spec.build(2)
    assert seed == seeds.run_seed(11, 2) and sc.control.seed == seed
    assert sc.plant.actual.m2 == params["plant.actual.m2"]
    assert list(sc.initial.q) == params["initial.q"]
    assert sc.faults.additive[0].start == params["faults.additive.0.start"]
    assert sc.disturbance[2].omega == params["disturbance.2.omega"]
    assert sc.plant.nominal.m2 == 1.2                     # the nominal model is not drawn
    again, params2, _ = spec.build(2)
    assert params2 == params and again == sc


# ---------------------------------------------------------------------- execution
def test_serial_processes_and_dask_give_identical_stores(tmp_path):
    from distributed import Client, LocalCluster

    spec = builders.montecarlo("paper", SHORT, runs=6, seed=3)
    study.run(spec, tmp_path / "serial", jobs=1, figures=False)
    study.run(spec, tmp_path / "procs", jobs=2, chunk=1, figures=False)
    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                      dashboard_address=None, host="127.0.0.1") as cluster, \
            Client(cluster.scheduler_address, set_as_default=False) as client:
        study.run(spec, tmp_path / "dask", client=client, chunk=2, figures=False)
    assert len(frame(tmp_path / "serial")) == 6
    same_store(tmp_path / "serial", tmp_path / "procs")
    same_store(tmp_path / "serial", tmp_path / "dask")
    workers = set(manipctl.load_study(tmp_path / "procs")["worker"])
    assert all(not w.endswith(f":{os.getpid()}") for w in workers)   # really other processes


def test_a_worker_that_dies_is_retried(tmp_path):
    """A worker killed from outside (as the kernel's OOM killer would) while the study runs:
    the pool is rebuilt, the lost chunks computed again, and the store is the serial one."""
    spec = builders.montecarlo("paper", ["sim.horizon=4"], runs=4, seed=3)
    out = tmp_path / "procs"
    killed = []

    def kill_a_worker(done, total):
        if done == 1 and not killed:        # a worker that just returned a run is on its next
            with Store(out) as store:
                pid = int(store.rows()[0]["worker"].rsplit(":", 1)[1])
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    study.run(spec, out, jobs=2, chunk=1, figures=False, progress=kill_a_worker)
    assert killed and killed[0] != os.getpid()
    study.run(spec, tmp_path / "serial", jobs=1, figures=False)
    same_store(tmp_path / "serial", out)
    df = manipctl.load_study(out)
    assert df["attempts"].max() == 2 and set(df["status"]) <= {"ok", "left_funnel"}
    assert not any(w.endswith(f":{killed[0]}") for w in df.loc[df["attempts"] == 2, "worker"])


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=str(Path(manipctl.__file__).parents[1]))
    return [sys.executable, "-m", "manipctl", *args], env


def stored_runs(db: Path) -> int:
    """Rows in the store right now (0 while it does not exist yet)."""
    try:
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True,
                                                timeout=0.1)) as con:
            return con.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.Error:
        return 0


def group_members(pgid: int) -> list[str]:
    """The live (not zombie) processes of process group ``pgid``, as command lines: a
    study process started in a new session and everything it starts (forkserver, resource
    tracker, workers) are in that group."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        state, _ppid, pgrp = stat[stat.rindex(")") + 2:].split()[:3]
        if int(pgrp) == pgid and state != "Z":
            found.append(f"{entry.name}: {cmdline[:120]}")
    return found


# one run at a time, as the uninterrupted study it is compared with (the default choice
# depends on which batch engines the cache holds)
KILLED = ["study", "montecarlo", "paper", "--runs", "30", "--seed", "9", "--set",
          "sim.horizon=5", "--jobs", "2", "--chunk", "1", "--no-figures", "--batch", "1"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_killed_study_leaves_no_process_and_resumes_exactly(tmp_path):
    """The study process alone (not its group) gets SIGTERM, SIGKILL and SIGINT at seeded
    random moments, from its start-up (before the store exists) to its end: within 5 s no
    process of it is left, and --resume then completes it with every run exactly once,
    identical to an uninterrupted study."""
    rng = np.random.default_rng(20)
    out = tmp_path / "killed"
    db = out / "results.sqlite"
    cmd, env = _cli(*KILLED, "--out", str(out), "--resume")
    # a moment: once the store holds `after` runs (0: during start-up), then `delay` s
    moments = [(signal.SIGKILL, 0, rng.uniform(0, 3)),
               (signal.SIGTERM, rng.integers(1, 12), rng.uniform(0, 0.3)),
               (signal.SIGKILL, rng.integers(12, 20), rng.uniform(0, 0.3)),
               (signal.SIGINT, rng.integers(20, 30), rng.uniform(0, 0.3))]
    for sig, after, delay in moments:
        with open(tmp_path / f"{sig.name}.log", "w") as log:
            # SIGINT handled in the study whatever this process inherited (a shell starts
            # a background job with SIGINT ignored, and a child inherits that)
            proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=log,
                                    start_new_session=True,
                                    preexec_fn=lambda: signal.signal(signal.SIGINT,
                                                                     signal.SIG_DFL))
            deadline = time.time() + 120
            # mid-run: this process itself has stored a run (the store may already hold
            # `after` runs from the phases before)
            target = max(after, stored_runs(db) + 1) if after else 0
            while proc.poll() is None and stored_runs(db) < target and time.time() < deadline:
                time.sleep(0.01)
            time.sleep(delay)
            stopped_early = proc.poll() is not None
            proc.send_signal(sig)
            proc.wait(timeout=60)
        if after and not stopped_early:     # a handled SIGTERM or SIGINT stops the study
            assert proc.returncode == {signal.SIGTERM: 143, signal.SIGINT: 130,
                                       signal.SIGKILL: -9}[sig]
            if sig != signal.SIGKILL:
                assert "interrupted: the finished runs are stored" in (
                    tmp_path / f"{sig.name}.log").read_text()
        gone = time.time() + 5
        while (left := group_members(proc.pid)) and time.time() < gone:
            time.sleep(0.05)
        if left:
            os.killpg(proc.pid, signal.SIGKILL)       # no leftovers from a failing test
        assert not left, (sig.name, left)
    partial = stored_runs(db)
    resumed = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{30 - partial} computed, {partial} already stored" in resumed.stderr
    spec = builders.montecarlo("paper", ["sim.horizon=5"], runs=30, seed=9)
    study.run(spec, tmp_path / "whole", jobs=1, figures=False)
    same_store(out, tmp_path / "whole")
    assert (out / "summary.csv").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_failed_run_is_retried_on_resume(tmp_path):
    from manipctl.studies import executor

    spec = builders.montecarlo("paper", SHORT, runs=3, seed=5)
    study.run(spec, tmp_path / "whole", jobs=1, figures=False)
    directory = tmp_path / "partial"
    _, store, created = study.open_study(spec, directory, resume=False)
    assert created
    with store:
        assert store.add(executor.failed_row(spec, 1, "dask: KilledWorker: lost"))
        assert store.row(1)["seed"] == seeds.run_seed(5, 1)     # derivable: recorded
        assert store.done() == set()
    _, outcome = study.run(spec, directory, resume=True, jobs=1, figures=False)
    assert outcome["counts"] == {"total": 3, "already": 0, "computed": 3}
    df = manipctl.load_study(directory)
    assert df.loc[1, "status"] != "failed" and df.loc[1, "error"] is None
    assert df.loc[1, "attempts"] == 2
    same_store(directory, tmp_path / "whole")
    _, again = study.run(spec, directory, resume=True, jobs=1, figures=False)
    assert again["counts"] == {"total": 3, "already": 3, "computed": 0}


def test_an_interrupted_creation_leaves_no_study(tmp_path, monkeypatch):
    spec = builders.montecarlo("paper", SHORT, runs=1, seed=1)
    real = study.io.write_text

    def crash(path, text):
        if Path(path).name == "study.toml":
            raise KeyboardInterrupt
        return real(path, text)

    monkeypatch.setattr(study.io, "write_text", crash)
    with pytest.raises(KeyboardInterrupt):
        study.open_study(spec, tmp_path / "s", resume=False)
    assert not (tmp_path / "s").exists() and not list(tmp_path.iterdir())
    monkeypatch.setattr(study.io, "write_text", real)
    directory, store, _ = study.open_study(spec, tmp_path / "s", resume=False)  # a fresh start
    store.close()
    assert sorted(p.name for p in directory.iterdir()) == ["results.sqlite", "study.toml"]


def test_resume_refuses_a_different_study(tmp_path):
    spec = builders.montecarlo("paper", SHORT, runs=2, seed=1)
    study.run(spec, tmp_path / "s", jobs=1, figures=False)
    other = builders.montecarlo("paper", SHORT, runs=3, seed=1)
    with pytest.raises(ConfigError, match="different study"):
        study.run(other, tmp_path / "s", resume=True, jobs=1)
    with pytest.raises(ConfigError, match="a study exists"):
        study.run(spec, tmp_path / "s", jobs=1)


def test_montecarlo_outputs(tmp_path):
    out = tmp_path / "mc"
    res = CliRunner().invoke(main, ["study", "montecarlo", "paper", "--runs", "4", "--set",
                                    "sim.horizon=1.5", "--jobs", "1", "--out", str(out),
                                    "-c", "ftnhc-ppc", "-c", "ftnhc-ppc-guarded"])
    assert res.exit_code == 0, res.output
    for name in ("study.toml", "results.sqlite", "summary.csv", "summary.json",
                 "figures/histograms.png", "figures/envelope-ftnhc-ppc.png"):
        assert (out / name).is_file(), name
    df = manipctl.load_study(out)
    assert len(df) == 8
    # paired draws: both controllers see the same plants
    by = df.groupby("draw")["params.plant.actual.m2"].nunique()
    assert (by == 1).all()
    import json

    summary = json.loads((out / "summary.json").read_text())["summary"]
    assert {s["controller"] for s in summary} == {"ftnhc-ppc", "ftnhc-ppc-guarded"}
    for s in summary:
        kept = df[(df.controller == s["controller"])]["funnel_kept"].mean()
        assert s["funnel_kept_rate"] == pytest.approx(kept)


@pytest.mark.parametrize("args, match", [
    (["--runs", "0"], "--runs"),
    (["--runs", "3", "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the scheduler"),
    (["--runs", "3", "--seed", "-1"], "--seed"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, args, match):
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["study", "montecarlo", "paper", *args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and match in lines[0]
    assert not out.exists()


@pytest.mark.parametrize("line, match", [
    ('"plant.actual.mass" = { dist = "scale", low = 0.9, high = 1.1 }', "plant.actual.mass"),
    ('"plant.actual.r1" = { dist = "uniform", low = 2.0, high = 1.0 }', "low < high"),
    ('"plant.actual.r2" = { dist = "normal", mean = 0.8, std = 0.0 }', "std: must be > 0"),
])
def test_bad_distributions_in_a_scenario_are_bad_input(tmp_path, line, match):
    text = (Path(manipctl.__file__).parent / "scenarios" / "paper.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text + line + "\n")
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["study", "montecarlo", str(bad), "--runs", "2",
                                    "--out", str(out)])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1 and match in lines[0], res.output
    assert not out.exists()


def test_a_summary_without_figures_reads_the_rows_one_at_a_time(tmp_path, monkeypatch):
    """A study's summary is one pass over its stored rows (``Store.each_row``): without
    figures it never holds them all (``Store.rows``), and it says what the rows say."""
    spec = builders.montecarlo("paper", ["sim.horizon=0.3"], runs=5, seed=2,
                               controllers=["ftnhc-ppc", "ctc"])
    directory, out = study.run(spec, tmp_path / "s", jobs=1, figures=False)
    df = manipctl.load_study(directory)
    for entry in out["summary"]:
        mine = df[df.controller == entry["controller"]]
        assert entry["runs"] == entry["simulated"] == len(mine) == 5
        assert entry["funnel_kept"] == int(mine["funnel_kept"].sum())
        worst = mine[["max_abs_torque_1", "max_abs_torque_2"]].max(axis=1)
        assert entry["max_abs_torque_p50"] == pytest.approx(float(np.percentile(worst, 50)))
        assert entry["max_abs_torque_max"] == pytest.approx(float(worst.max()))

    def whole(self):
        raise AssertionError("the summary read every row at once")

    monkeypatch.setattr(Store, "rows", whole)
    with Store(directory) as store:
        again = study.finish(spec, directory, store, figures=False)
    assert again == out["summary"]
