"""A user's compiled law that indexes out of bounds, at any time of its run: its first run
in a process is bounds-checked, and the index is one line naming the law's file and line,
the statement (the array), the index and the time; exit status 2, nothing written. A far
index does not crash the process."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import manipctl
from manipctl import controllers
from manipctl.simulation import bounds

pytestmark = pytest.mark.usefixtures("registry_as_it_was")


ENV = dict(os.environ, PYTHONPATH=str(Path(manipctl.__file__).parents[1]))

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
            out.signals[0, i] = 0.0
        if inp.t > 0.05:
            {bad}


    LAW = Controller(name="{name}", law={name}, gains=NoGains, title="x", signals=("e",))
''')
BAD_LINE = LAW.splitlines().index("        {bad}") + 1


def law_file(tmp_path, name, bad):
    path = tmp_path / f"{name}.py"
    path.write_text(LAW.format(name=name, bad=bad))
    return path


@pytest.mark.parametrize("name, bad, detail", [
    ("signal_row", "out.signals[1, 0] = 1.0", "index 1 is out of bounds for axis 0 with size 1"),
    ("far_write", "out.ds[100000000] = 1.0",
     "index 100000000 is out of bounds for axis 0 with size 0"),
])
def test_an_index_out_of_bounds_late_in_the_run_is_one_line(tmp_path, name, bad, detail):
    """In a fresh process (a far write crashed it: exit 139, nothing said)."""
    path = law_file(tmp_path, name, bad)
    out = tmp_path / "never"
    res = subprocess.run([sys.executable, "-m", "manipctl", "run", "paper", "--law",
                          str(path), "--set", "sim.horizon=0.1", "--out", str(out)],
                         capture_output=True, text=True, env=ENV)
    lines = [ln for ln in res.stderr.splitlines() if not ln.startswith("manipctl: compil")]
    assert res.returncode == 2 and len(lines) == 1, res.stderr
    assert lines[0] == (f"error: {path}:{BAD_LINE}: the law '{name}' indexes out of bounds "
                        f"in the step from t = 0.05 s (at t = 0.05005 s): {bad}: "
                        f"IndexError: {detail}")
    assert not out.exists()


def test_the_first_run_is_checked_and_the_next_ones_run_the_laws_own_entry(tmp_path, paper):
    (law,) = controllers.load_laws(str(law_file(tmp_path, "in_bounds",
                                                "out.signals[0, 1] = 1.0")))
    assert bounds.unchecked(law)
    sc = paper.with_overrides(["sim.horizon=0.1"])
    first = manipctl.simulate(sc, law)
    assert not bounds.unchecked(law)
    second = manipctl.simulate(sc, law)
    assert first.status == second.status == "ok"
    assert (first.q == second.q).all() and (first.law_signals["e"] ==
                                            second.law_signals["e"]).all()
    assert not any(bounds.unchecked(c) for c in controllers.BUILTIN)


def test_a_policy_of_an_unchecked_law_is_bounds_checked(tmp_path, paper):
    (law,) = controllers.load_laws(str(law_file(tmp_path, "policy_oob",
                                                "out.signals[3, 0] = 1.0")))
    policy = manipctl.policy(paper, law)
    q, dq = paper.initial.q, paper.initial.dq
    policy(0.0, q, dq)
    with pytest.raises(manipctl.ConfigError, match=r"policy_oob.py: the law 'policy_oob' "
                                                   r"raised at t = 0.06 s: IndexError"):
        policy(0.06, q, dq)
