"""A study worker killed by a signal (a crash in a law, the OOM killer): its runs' rows
and the summary name the signal and the law."""

from __future__ import annotations

import json
import textwrap

import pytest
from click.testing import CliRunner

import manipctl
from manipctl.cli import main

pytestmark = pytest.mark.usefixtures("registry_as_it_was")


LAW = textwrap.dedent('''
    import os
    import signal
    from dataclasses import dataclass

    from manipctl.lawkit import Controller, Gains

    @dataclass(frozen=True)
    class NoGains(Gains):
        pass

    def crashes(g, inp, s, out, work):
        out.tau[:] = 0.0
        if inp.t > 0.005:
            os.kill(os.getpid(), signal.SIGBUS)       # as a compiled law's bad write does

    LAW = Controller(name="crashes", law=crashes, gains=NoGains, title="x")
''')


def test_a_worker_killed_by_a_signal_names_it_and_the_law(tmp_path):
    law = tmp_path / "crashes.py"
    law.write_text(LAW)
    out = tmp_path / "s"
    res = CliRunner().invoke(main, ["study", "sweep", "paper", "--grid",
                                    "initial.q.0=0.1,0.2", "-c", "crashes", "--law",
                                    str(law), "--set", "sim.horizon=0.02", "--jobs", "2",
                                    "--chunk", "1", "--no-figures", "--out", str(out)])
    assert res.exit_code == 0, res.output
    df = manipctl.load_study(out)
    want = ("worker process died 3 times (killed by SIGBUS: bus error), running the law "
            "'crashes'")
    assert list(df["status"]) == ["failed", "failed"] and set(df["error"]) == {want}
    summary = json.loads((out / "summary.json").read_text())["summary"]
    assert all(want in s["first_error"] for s in summary)
    assert "killed by SIGBUS" in res.output and "'crashes'" in res.output
