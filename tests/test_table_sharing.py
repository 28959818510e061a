"""A trajectory table's kernel signal table is made once per process and shared, never
copied: every run of a study reads the same array (issue 21, class 6: each run of a study
copied the 0.3-0.5 GB table of a 150 MB CSV, 0.4 s and its memory a run). In exchange the
kernels must never write a signal table: the compiled loop, the lock-step batch engine and
the policy are run here on shared tables whose bytes are compared before and after."""

from __future__ import annotations

import collections
import hashlib
import json

import numba
import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl import simulate
from manipctl.cli import main
from manipctl.kernels import signals as ks
from manipctl.scenario import components, load, scenario, trajectories
from manipctl.simulation import batch
from manipctl.studies import builders
from manipctl.studies.spec import simulate_runs

SCENARIO = """
name = "table-sharing"
[initial]
q = [0.05, 1.0]
dq = [0.0, 0.0]
[[reference]]
type = "table"
file = "traj.npz"
[[disturbance]]
type = "sine"
amplitude = 0.5
omega = 3.0
[ppf]
rho_T = 0.2
[control]
controller = "ctc"
[sim]
horizon = 0.05
dt = 1e-3
[montecarlo.vary]
"initial.q" = { dist = "normal", mean = [0.05, 1.0], std = 0.001 }
"""


def fingerprint(tables: dict) -> dict:
    """The SHA-256 of each table's bytes (and its shape)."""
    return {key: hashlib.sha256(repr(a.shape).encode() + a.tobytes()).hexdigest()
            for key, a in tables.items()}


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A scenario with a trajectory table of 20 000 samples, its own (a seed no other test
    uses: the process's shared tables hold none like it)."""
    t = np.linspace(0.0, 3.0, 20_000)
    phase = np.random.default_rng(2112).uniform()
    q = np.column_stack([0.05 + 0.3 * np.sin(t + phase) - 0.3 * np.sin(phase),
                         1.0 + 0.2 * np.cos(2 * t) - 0.2])
    np.savez(tmp_path / "traj.npz", t=t, q=q)
    (tmp_path / "s.toml").write_text(SCENARIO)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_runs_of_a_study_share_one_table_made_once(folder, monkeypatch):
    """Four runs of a study (built from its spec, each a new scenario, and run as a worker
    runs them): the trajectory's kernel table is made once, and every run's kernel inputs
    hold that very array, not a copy of it (the old ``signal_tables`` gave each caller its
    own copy: four copies of it here, one a run)."""
    spec = builders.montecarlo("s.toml", runs=4)
    made = collections.Counter()
    handed = []
    real_table, real_tables = components._table, scenario.Scenario.signal_tables

    def counted_table(parts, n, where):
        if any(isinstance(c, components.Table) for c in parts):
            made[where] += 1
        return real_table(parts, n, where)

    def recorded(self, n):
        out = real_tables(self, n)
        handed.append(out["reference"])
        return out

    monkeypatch.setattr(components, "_table", counted_table)
    monkeypatch.setattr(scenario.Scenario, "signal_tables", recorded)
    rows = [row for row, _, _ in simulate_runs(spec, range(4))]
    assert [row["status"] for row in rows] == ["ok"] * 4, rows
    assert sum(made.values()) == 0             # made when the spec loaded the scenario
    shared = handed[0]
    assert shared.shape[0] > 2 * 20_000         # the two joints' segment rows
    assert len(handed) >= 4                     # each run's inputs (and the design rules)
    assert all(a is shared for a in handed), "a run was handed a copy of the table"
    # a study of another table gets its own, once
    t, q = np.linspace(0.0, 3.0, 500), np.full((500, 2), [0.05, 1.0])
    np.savez(folder / "traj.npz", t=t, q=q)
    other = builders.montecarlo("s.toml", runs=2)
    simulate_runs(other, range(2))
    assert made == {"reference": 1}, made
    assert handed[-1] is not shared and handed[-1].shape[0] < shared.shape[0]


def test_storing_a_run_does_not_read_the_study_s_spec_again(folder, monkeypatch):
    """A study stores each run under its study id without parsing the rest of its meta
    (the spec, with the table's samples as base64: 80 MB of JSON for a 150 MB CSV, parsed
    again at every run stored, 0.3-0.5 s a run): the spec's JSON is parsed as often for a
    study of five runs as for one of one."""
    parsed = collections.Counter()
    real = json.loads

    def loads(text, *args, **kwargs):
        if len(text) > 100_000:                     # the spec (640 kB of table here)
            parsed[runs] += 1
        return real(text, *args, **kwargs)

    monkeypatch.setattr(json, "loads", loads)
    for runs in (1, 5):
        res = CliRunner().invoke(main, ["study", "montecarlo", "s.toml", "--runs", str(runs),
                                        "-j", "1", "--batch", "1", "--no-figures", "--out",
                                        f"st{runs}"])
        assert res.exit_code == 0, res.output
    assert parsed[1] == parsed[5] > 0, parsed


def test_the_shared_tables_are_bounded(monkeypatch):
    """The process keeps at most SHARED_TABLES trajectory tables (and about SHARED_BYTES
    beyond the newest): memory does not grow with the number of distinct tables."""
    monkeypatch.setattr(components, "SHARED_TABLES", 2)
    made = []
    for k in range(4):
        t = np.linspace(0.0, 1.0, 50 + k)
        part = components.Table(samples=trajectories.Samples(t, np.sin(t)))
        made.append(components.table((part,), 1, "reference"))
        assert components.table((part,), 1, "reference") is made[-1]      # shared
        assert components.shared_tables() <= 2
    t = np.linspace(0.0, 1.0, 50)
    again = components.Table(samples=trajectories.Samples(t, np.sin(t)))
    rebuilt = components.table((again,), 1, "reference")       # evicted: made again, equal
    assert rebuilt is not made[0] and np.array_equal(rebuilt, made[0])
    monkeypatch.setattr(components, "SHARED_BYTES", 0)
    components.table((components.Table(samples=trajectories.Samples(
        t, np.cos(t))),), 1, "reference")
    assert components.shared_tables() == 1      # only the newest beyond the byte budget


def test_the_fingerprint_sees_one_changed_value():
    """The check below can fail: one value changed in a table changes its fingerprint."""
    tables = load("paper").signal_tables(2)
    before = fingerprint(tables)
    changed = {key: a.copy() for key, a in tables.items()}
    changed["disturbance"][0, ks.A] += 1e-12
    assert fingerprint(changed) != before
    assert fingerprint({k: a.copy() for k, a in tables.items()}) == before


def _table_scenario(rate_hz=None):
    """The paper's arm, disturbance and faults, its reference a trajectory table."""
    t = np.linspace(0.0, 1.5, 600)
    q = np.column_stack([1.0 + 0.2 * np.sin(3 * t), 0.5 + 0.1 * np.cos(2 * t) - 0.1])
    table = load("paper").to_table()
    table["reference"] = [{"type": "table", "samples": trajectories.Samples(t, q)}]
    table["sim"]["horizon"] = 1.2
    if rate_hz:
        table["control"]["rate_hz"] = rate_hz
    return scenario.from_table(table)


def test_the_compiled_loop_does_not_write_the_signal_tables():
    """The paper's scenario (sine disturbance, from 0.8 s and 1 s its faults: a loss of
    effectiveness and an additive torque) with a trajectory table as reference,
    continuous and sampled-data: its four tables, the trajectory's shared by the process,
    are the same bytes after the run."""
    for rate in (None, 1000):
        sc = _table_scenario(rate)
        tables = sc.signal_tables(2)
        # typed as the loop was compiled for: numba types a read-only array apart (a
        # second compilation of the whole loop)
        plain = numba.typeof(np.zeros((1, ks.ROW_WIDTH)))
        assert all(numba.typeof(a) == plain for a in tables.values())
        assert numba.typeof(sc.signal_table("reference", 2)) != plain
        before = fingerprint(tables)
        result = simulate(sc)
        assert result.status == "ok" and result.steps == 12000        # dt = 1e-4
        assert fingerprint(sc.signal_tables(2)) == before
        assert sc.signal_tables(2)["reference"] is tables["reference"]


def test_the_batch_engine_does_not_write_the_signal_tables():
    """simulate_many over the drawn scenarios of a study: each scenario's tables are the
    same bytes after the batch."""
    spec = builders.montecarlo("paper", ["sim.horizon=0.2"], runs=3, seed=5)
    scenarios = [spec.build(k)[0] for k in range(3)]
    before = [fingerprint(sc.signal_tables(2)) for sc in scenarios]
    results = batch.simulate_many(scenarios, lanes=8)
    assert [r.status for r in results] == ["ok"] * 3
    assert [fingerprint(sc.signal_tables(2)) for sc in scenarios] == before


def test_the_policy_does_not_write_the_signal_tables():
    """The law as a policy, called along the reference of a trajectory table: its tables
    are the same bytes after the calls."""
    sc = _table_scenario()
    before = fingerprint(sc.signal_tables(2))
    p = manipctl.policy(sc, rate_hz=1000)
    for k in range(50):
        t = k * 1e-3
        tau = p(t, np.array([1.0 + 0.6 * t, 0.5]), np.array([0.6, 0.0]))
        assert np.all(np.isfinite(tau))
    assert fingerprint(sc.signal_tables(2)) == before


def test_a_python_reader_gets_the_table_read_only():
    """What only reads a table from Python (``signal_table``) cannot write the shared one."""
    sc = _table_scenario()
    view = sc.signal_table("reference", 2)
    assert np.shares_memory(view, sc.signal_tables(2)["reference"])
    with pytest.raises(ValueError, match="read-only"):
        view[0, 0] = 1.0
