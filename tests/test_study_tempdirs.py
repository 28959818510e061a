"""A study killed with SIGKILL leaves multiprocessing's temporary folder (its forkserver's
socket) behind, in a folder named for the dead process: the next study removes it, and
leaves nothing of its own."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from test_montecarlo import stored_runs

import manipctl

ARGS = ["study", "montecarlo", "paper", "--runs", "12", "--seed", "4", "--set",
        "sim.horizon=1", "--jobs", "2", "--chunk", "1", "--no-figures"]


def request_cleanup(path: Path) -> None:
    import atexit

    atexit.register(shutil.rmtree, path, True)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forkserver, /proc")
def test_a_killed_studys_temporary_folder_is_removed_by_the_next(tmp_path):
    # short: the forkserver's socket path in it must fit AF_UNIX's 108 bytes
    tmp = Path(tempfile.mkdtemp(dir="/tmp"))
    request_cleanup(tmp)
    env = dict(os.environ, TMPDIR=str(tmp),
               PYTHONPATH=str(Path(manipctl.__file__).parents[1]))
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "manipctl", *ARGS, "--out", str(out), "--resume"]
    log = tmp_path / "killed.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen(cmd, env=env, stdout=fh, stderr=fh, start_new_session=True)
    deadline = time.time() + 120
    while (proc.poll() is None and stored_runs(out / "results.sqlite") < 1
           and time.time() < deadline):
        time.sleep(0.05)
    assert proc.poll() is None, log.read_text()
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    left = [p for p in tmp.rglob("pymp-*")]
    assert left, "the killed study made no temporary folder"
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert list(tmp.iterdir()) == []


def test_a_long_temporary_folder_is_left_to_multiprocessing(tmp_path):
    """Where the named folder would make the socket's path too long for AF_UNIX (108
    bytes), the study runs with multiprocessing's own folder, as before."""
    top = Path(tempfile.mkdtemp(dir="/tmp"))
    request_cleanup(top)
    deep = top / ("x" * (60 - len(str(top))))           # 60 bytes: 92 with the socket
    deep.mkdir()
    env = dict(os.environ, TMPDIR=str(deep),
               PYTHONPATH=str(Path(manipctl.__file__).parents[1]))
    done = subprocess.run([sys.executable, "-m", "manipctl", *ARGS[:4], "2", *ARGS[5:],
                           "--out", str(tmp_path / "s")], env=env, capture_output=True,
                          text=True)
    assert done.returncode == 0, done.stderr
    assert len(manipctl.load_study(tmp_path / "s")) == 2 and list(deep.iterdir()) == []
