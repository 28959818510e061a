"""The loop a user lives in, end to end, in fresh processes: what each command costs in wall
time, printed beside the targets.

    python benchmarks/bench_turnaround.py [--edits 3] [--repeats 5]

(a) a fresh cache to the first paper result: ``manipctl run paper`` with empty
    ``MANIPCTL_CACHE_DIR`` and ``NUMBA_CACHE_DIR`` (import, compile, the run, ten figures);
(b) an edit of a law file to its first result: ``manipctl run paper --law FILE`` after each
    of ``--edits`` edits of a copy of ``examples/laws/ctc_user.py`` (a changed gain, then
    a changed line of code), the rest cached by (a); the median;
(c) a second process: ``manipctl run paper`` with everything cached, ``--repeats`` times;
    the median.

Each is the wall time of the whole process (``subprocess.run``), as a user waits for it.
The caches live in a temporary folder, removed at the end; nothing of the user's cache is
read or written. Compile times are part of (a) and (b) by design: they are what a user
waits for there.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"a": 45.0, "b": 10.0, "c": 2.5}


def timed(cmd: list[str], env: dict, cwd: Path) -> float:
    start = time.perf_counter()
    subprocess.run(cmd, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.PIPE)
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--edits", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    exe = [sys.executable, "-m", "manipctl"]
    work = Path(tempfile.mkdtemp(prefix="manipctl-turnaround-"))
    env = {**os.environ, "MANIPCTL_CACHE_DIR": str(work / "cache"),
           "NUMBA_CACHE_DIR": str(work / "numba")}
    try:
        a = timed([*exe, "run", "paper", "--out", str(work / "a")], env, work)
        law = work / "my_law.py"
        source = (ROOT / "examples" / "laws" / "ctc_user.py").read_text()
        edits = []
        for i in range(args.edits):
            # a changed default gain and a changed line of code: the file's content is new
            text = source.replace("kp: PerJoint = 16.0", f"kp: PerJoint = {16.0 + i + 1}")
            assert text != source, "examples/laws/ctc_user.py: the gain to edit moved"
            text += f"\n\ndef _helper_{i}():\n    return {i}\n"
            law.write_text(text)
            edits.append(timed([*exe, "run", "paper", "--law", str(law), "--out",
                                str(work / f"b{i}")], env, work))
        again = [timed([*exe, "run", "paper", "--out", str(work / f"c{i}")], env, work)
                 for i in range(args.repeats)]
    finally:
        shutil.rmtree(work, ignore_errors=True)
    b, c = statistics.median(edits), statistics.median(again)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}")
    rows = [("a", "fresh cache -> first `run paper` result", a, ""),
            ("b", "edited law file -> first `run paper --law` result", b,
             f"median of {len(edits)}: " + ", ".join(f"{x:.1f}" for x in edits)),
            ("c", "second `run paper` process (all cached)", c,
             f"median of {len(again)}: " + ", ".join(f"{x:.2f}" for x in again))]
    for key, what, seconds, note in rows:
        target = TARGETS[key]
        verdict = "within" if seconds <= target else "OVER"
        print(f"({key}) {what}: {seconds:6.2f} s  (target {target:g} s: {verdict}, "
              f"{seconds / target:.2f}x)  {note}")


if __name__ == "__main__":
    main()
