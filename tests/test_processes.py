"""processes.split: half of the work in a forked copy, side by side; nothing lost when the
copy fails; serial where a fork would not be safe."""

from __future__ import annotations

import os
import subprocess
import sys
import threading

import pytest

from manipctl import processes

needs_fork = pytest.mark.skipif(not hasattr(os, "fork") or (os.cpu_count() or 1) < 2,
                                reason="splits only where the system forks, on 2+ cores")


def _writer(folder):
    def work(item):
        (folder / f"{item}-{os.getpid()}").write_text("")
    return work


def _done(folder):
    return sorted(p.name.split("-") for p in folder.iterdir())


_SCRIPT = """
import os, sys
from pathlib import Path
from manipctl import processes
folder, fail = Path(sys.argv[1]), sys.argv[2] == "fail"
parent = os.getpid()

def work(item):
    if fail and os.getpid() != parent and item == 4:
        raise RuntimeError("the copy fails on its second item")
    (folder / f"{item}-{os.getpid()}").write_text("")

processes.split(list(range(6)), work)
print(parent)
"""


def _split_in_a_fresh_process(folder, fail: bool) -> int:
    """The split in a process of its own (no thread of the test session running)."""
    out = subprocess.run([sys.executable, "-c", _SCRIPT, str(folder),
                          "fail" if fail else "ok"], capture_output=True, text=True,
                         check=True)
    return int(out.stdout.split()[-1])


@needs_fork
def test_the_second_half_runs_in_a_forked_copy(tmp_path):
    parent = _split_in_a_fresh_process(tmp_path, fail=False)
    pids = {int(i): int(pid) for i, pid in _done(tmp_path)}
    assert sorted(pids) == list(range(6))
    assert {pids[i] for i in range(3)} == {parent}
    assert len({pids[i] for i in range(3, 6)}) == 1 and pids[3] != parent


@needs_fork
def test_what_a_failed_copy_left_is_done_here(tmp_path):
    parent = _split_in_a_fresh_process(tmp_path, fail=True)
    here = {int(i) for i, pid in _done(tmp_path) if int(pid) == parent}
    copy = {int(i) for i, pid in _done(tmp_path) if int(pid) != parent}
    assert copy == {3}, "the copy did its first item, then failed"
    assert here == set(range(6)), "its whole half redone here (the same files, atomically)"


def test_with_another_thread_running_nothing_forks(tmp_path):
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        processes.split(list(range(4)), _writer(tmp_path))
    finally:
        stop.set()
        other.join()
    assert {int(pid) for _, pid in _done(tmp_path)} == {os.getpid()}
