"""--resume runs the law file and the trajectory table stored with the study, not the files
as they are now: an edited law or a deleted table does not change (or stop) the study."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from click.testing import CliRunner

import manipctl
from manipctl.cli import main
from manipctl.studies.store import VOLATILE

pytestmark = pytest.mark.usefixtures("registry_as_it_was")


ENV = dict(os.environ, PYTHONPATH=str(Path(manipctl.__file__).parents[1]))

LAW = textwrap.dedent('''
    from dataclasses import dataclass

    from manipctl.lawkit import Controller, Gains

    @dataclass(frozen=True)
    class PdGains(Gains):
        kp: float = 400.0
        kd: float = 40.0

    G = PdGains.layout()

    def pd_resume(g, inp, s, out, work):
        out.tau[:] = inp.G0 - g[G.kp, 0] * (inp.q - inp.qd) - g[G.kd, 0] * (inp.dq - inp.dqd)

    PD = Controller(name="pd-resume", law=pd_resume, gains=PdGains, needs=("gravity",),
                    title="PD + G0 (Python)")
''')

SCENARIO = """
name = "resume-copies"
[initial]
q = [0.05, 1.0]
dq = [0.0, 0.0]
[[reference]]
type = "table"
file = "traj.csv"
[ppf]
rho_T = 0.2
[sim]
horizon = 0.2
dt = 1e-3
"""


def frame(path):
    return manipctl.load_study(path).drop(columns=list(VOLATILE))


def test_resume_runs_the_stored_law_and_table_not_the_files_now(tmp_path):
    law, scenario, csv = tmp_path / "law.py", tmp_path / "s.toml", tmp_path / "traj.csv"
    law.write_text(LAW)
    scenario.write_text(SCENARIO)
    csv.write_text("t,q1,q2\n" + "\n".join(f"{0.1 * k},{0.05 * k},{1 - 0.02 * k}"
                                           for k in range(6)) + "\n")
    out = tmp_path / "study"
    args = ["study", "sweep", str(scenario), "--grid", "initial.q.0=0.05,0.1,0.15",
            "-c", "pd-resume", "--law", str(law), "--jobs", "1", "--no-figures",
            "--out", str(out)]
    # fresh processes, as a user runs them (this one may hold other laws)
    first = subprocess.run([sys.executable, "-m", "manipctl", *args], capture_output=True,
                           text=True, env=ENV)
    assert first.returncode == 0, first.stderr
    whole = frame(out)
    assert len(whole) == 3 and set(whole["status"]) == {"ok"}
    with sqlite3.connect(out / "results.sqlite") as db:    # as an interruption leaves it
        db.execute("DELETE FROM runs WHERE run >= 1")
        db.execute("DELETE FROM trajectories WHERE run >= 1")
    law.write_text(LAW.replace("kp: float = 400.0", "kp: float = 4.0"))   # edited since
    csv.unlink()                                                          # and deleted
    # a fresh process (this one has the first law loaded already)
    resumed = subprocess.run([sys.executable, "-m", "manipctl", *args, "--resume"],
                             capture_output=True, text=True, env=ENV)
    assert resumed.returncode == 0, resumed.stderr
    assert "3 runs: 2 computed, 1 already stored" in resumed.stderr
    assert frame(out).equals(whole)


@pytest.mark.parametrize("change", [["--grid", "initial.q.0=0.05,0.1"], ["--seed", "3"]])
def test_resume_with_other_arguments_is_refused_before_writing(tmp_path, change):
    law, scenario, csv = tmp_path / "law.py", tmp_path / "s.toml", tmp_path / "traj.csv"
    law.write_text(LAW)
    scenario.write_text(SCENARIO)
    csv.write_text("t,q1,q2\n" + "\n".join(f"{0.1 * k},{0.05 * k},{1.0}" for k in range(6))
                   + "\n")
    out = tmp_path / "study"
    args = ["study", "sweep", str(scenario), "--grid", "initial.q.0=0.05", "-c",
            "pd-resume", "--law", str(law), "--jobs", "1", "--no-figures", "--out", str(out)]
    assert CliRunner().invoke(main, args).exit_code == 0
    before = (out / "results.sqlite").read_bytes()
    swapped = list(args)
    if change[0] == "--grid":
        swapped[swapped.index("--grid") + 1] = change[1]
    else:
        swapped += change
    res = CliRunner().invoke(main, [*swapped, "--resume"])
    assert res.exit_code == 2 and "was started with a different study" in res.output
    assert (out / "results.sqlite").read_bytes() == before
