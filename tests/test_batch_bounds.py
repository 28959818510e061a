"""A user's compiled law run through the lock-step batch engine (``simulate_many``, a study's
``--batch``) gets the single run's protection: its first run in the process is bounds-checked
(``simulation.bounds``), and a bad index is one line naming the law, the statement and the
time; in a study, the rows of its runs say it (issue 21: the batch engine ran the law
unchecked, so a write past ``out.tau`` corrupted the lanes beside it unseen)."""

from __future__ import annotations

import dataclasses
import textwrap

import pytest

import manipctl
from manipctl import controllers, simulation
from manipctl.errors import ConfigError
from manipctl.simulation import bounds, simulate_many
from manipctl.studies import builders
from manipctl.studies.spec import simulate_runs

pytestmark = pytest.mark.usefixtures("registry_as_it_was")

LAW = textwrap.dedent('''
    from dataclasses import dataclass

    from manipctl.lawkit import Controller, Gains, kernel


    @dataclass(frozen=True)
    class NoGains(Gains):
        pass


    @kernel
    def {name}(g, inp, s, out, work):
        n = inp.q.size
        for i in range(n):
            out.tau[i] = -100.0 * (inp.q[i] - inp.qd[i]) - 20.0 * (inp.dq[i] - inp.dqd[i])
        if inp.t > 0.05:
            out.tau[n] = 1.0


    LAW = Controller(name="{name}", law={name}, gains=NoGains, title="x")
''')
BAD_LINE = LAW.splitlines().index("        out.tau[n] = 1.0") + 1
SHORT = ["sim.horizon=0.1", "sim.dt=1e-3"]


def load(tmp_path, name):
    path = tmp_path / f"{name}.py"
    path.write_text(LAW.format(name=name))
    (law,) = controllers.load_laws(str(path))
    return path, law


def test_a_bad_index_in_a_batch_is_one_line_naming_the_law(tmp_path):
    path, law = load(tmp_path, "batch_oob")
    assert bounds.unchecked(law)
    scenarios = [manipctl.load_scenario("paper", [*SHORT, f"initial.q=[{q}, 1.0]"])
                 for q in (0.9, 1.1)]
    with pytest.raises(ConfigError) as err:
        simulate_many(scenarios, "batch_oob", lanes=8)
    line = str(err.value)
    assert "\n" not in line
    assert line.startswith(f"{path}:{BAD_LINE}: the law 'batch_oob' indexes out of bounds "
                           "in the step from t = 0.05"), line
    assert "out.tau[n] = 1.0" in line and bounds.unchecked(law)


def test_a_batched_study_names_the_law_in_its_rows(tmp_path):
    path, _ = load(tmp_path, "study_oob")
    spec = builders.montecarlo("paper", SHORT, runs=2, controllers=["study_oob"])
    spec = dataclasses.replace(spec, batch=8)
    rows = [row for row, _, _ in simulate_runs(spec, [0, 1])]
    for row in rows:
        assert row["status"] == "invalid", row
        assert row["error"].startswith(f"{path}:{BAD_LINE}: the law 'study_oob' indexes out "
                                       "of bounds"), row["error"]


def test_a_serial_batched_study_checks_its_first_real_run(tmp_path, monkeypatch):
    """The study's compile step runs the batch engine two steps (to compile it), which
    passes the law's check: that run checks nothing of a real run, so the law is left
    unchecked, and the first real run in the process (a serial study, ``--jobs 1``, runs
    in the process that compiled) is still the checked one. (The compile run stood in by
    one that does what a passing run does: mark the law checked.)"""
    _, law = load(tmp_path, "serial_oob")
    spec = dataclasses.replace(builders.montecarlo("paper", SHORT, runs=1,
                                                   controllers=["serial_oob"]), batch=8)
    compiled = []

    def compile_run(scenarios, name, **kwargs):
        compiled.append(name)
        bounds.passed(controllers.get(name))

    monkeypatch.setattr(simulation, "simulate_many", compile_run)
    spec.compile_engines()
    assert compiled == ["serial_oob"] and bounds.unchecked(law)
