"""Ctrl-C stops ``manipctl run`` inside a compiled loop within about a second, a law that
loops for ever included: ``Aborted!``, status 1, nothing written."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import manipctl

LAW = textwrap.dedent('''
    from dataclasses import dataclass

    from manipctl.lawkit import Controller, Gains, kernel


    @dataclass(frozen=True)
    class NoGains(Gains):
        pass


    @kernel
    def spins(g, inp, s, out, work):
        acc = 0.0
        while inp.t > {after} and acc >= 0.0:          # for ever, once t > {after} s
            acc += 1e-300
        for i in range(inp.q.size):
            out.tau[i] = -100.0 * (inp.q[i] - inp.qd[i]) - 20.0 * (inp.dq[i] - inp.dqd[i])


    LAW = Controller(name="spins", law=spins, gains=NoGains, title="x")
    # {nonce}: a new law each time, so that its compilation is announced
''')


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the handlers are Linux's")
def test_ctrl_c_stops_a_law_that_loops_for_ever(tmp_path):
    law = tmp_path / "spins.py"
    law.write_text(LAW.format(after=0.05, nonce=time.time_ns()))
    out = tmp_path / "never"
    env = dict(os.environ, PYTHONPATH=str(Path(manipctl.__file__).parents[1]))
    log = tmp_path / "err.txt"
    with open(log, "w") as err:
        # SIGINT handled whatever this process inherited (a background job ignores it)
        proc = subprocess.Popen([sys.executable, "-m", "manipctl", "run", "paper", "--law",
                                 str(law), "--out", str(out)], env=env, stderr=err,
                                stdout=subprocess.DEVNULL,
                                preexec_fn=lambda: signal.signal(signal.SIGINT,
                                                                 signal.SIG_DFL))
    try:
        deadline = time.time() + 240
        # its first run's entries compiled (a new law: announced), the loop reaches t = 0.05 s
        while "compiled the law 'spins'" not in log.read_text() and time.time() < deadline:
            assert proc.poll() is None, log.read_text()
            time.sleep(0.1)
        time.sleep(3.0)
        assert proc.poll() is None, log.read_text()
        proc.send_signal(signal.SIGINT)
        sent = time.time()
        proc.wait(timeout=10)
        took = time.time() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1 and took < 2.0, (proc.returncode, took)
    assert log.read_text().rstrip().endswith("Aborted!")
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["err.txt",
                                                                                "spins.py"]


GRACEFUL = textwrap.dedent('''
    import time
    import manipctl
    from manipctl.scenario import load
    manipctl.simulate(load("paper", ["sim.horizon=0.01"]))
    print("go", flush=True)
    try:
        for _ in range(1000):
            manipctl.simulate(load("paper", ["sim.horizon=3"]))
    except KeyboardInterrupt:
        print("KeyboardInterrupt", flush=True)
        time.sleep(2.0)          # the alarm, cancelled, must not end the process
        print("alive", flush=True)
''')


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the handlers are Linux's")
def test_ctrl_c_during_compiled_runs_that_return_is_a_keyboard_interrupt(tmp_path):
    """The usual way out stays the usual one: a compiled call that returns within the
    second raises KeyboardInterrupt where the caller can handle it, and nothing ends the
    process after."""
    env = dict(os.environ, PYTHONPATH=str(Path(manipctl.__file__).parents[1]))
    proc = subprocess.Popen([sys.executable, "-c", GRACEFUL], env=env, text=True,
                            stdout=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    assert proc.stdout.readline().strip() == "go"
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert (out.split(), proc.returncode) == (["KeyboardInterrupt", "alive"], 0)
