"""A study store under faults, judged by SQLite and not by its size: a kill during a save, a
full disk (a file-size limit; a small tmpfs where mounting is allowed), a reader polling the
store while it is written; a --resume on a foreign store writes nothing."""

import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import manipctl
from manipctl.errors import ConfigError
from manipctl.studies import builders, study
from manipctl.studies.store import VOLATILE, Store, StoreError

ENV = dict(os.environ, PYTHONPATH=str(Path(manipctl.__file__).parents[1]))

# a writer that stores runs FIRST..LAST (skipping those stored) and prints each one
# committed; a checkpoint after every commit (wal_autocheckpoint=1) makes a save mostly a
# checkpoint, which copies the log into the file, page 1 (its header) first
WRITER = """
import sys
import numpy as np
from manipctl.studies.store import Store
path, first, last = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
store = Store(path, create=first == 0 and sys.argv[4] == "new",
              write=first != 0 or sys.argv[4] != "new")
if first == 0 and sys.argv[4] == "new":
    store.set_meta(study="abc", kind="montecarlo")
store.db.execute(f"PRAGMA wal_autocheckpoint={sys.argv[5]}")
done = store.done()
for run in range(first, last):
    if run in done:
        continue
    row = {"run": run, "point": 0, "draw": run, "controller": "c", "seed": run,
           "params": {"x": run}, "status": "ok", "funnel_kept": True,
           "time_to_failure": None, "metrics": {"m": [float(run)]}, "error": None,
           "wall_s": 0.0, "trajectory": np.full((501, 2), float(run))}
    store.add(row)
    print(run, flush=True)
"""


def writer(path, first, last, mode="new", checkpoint=1, **kw):
    return subprocess.Popen([sys.executable, "-c", WRITER, str(path), str(first), str(last),
                             mode, str(checkpoint)], env=ENV, stdout=subprocess.PIPE,
                            text=True, **kw)


def shorter_than_its_header(db: Path) -> bool:
    with open(db, "rb") as fh:
        header = fh.read(100)
        size = os.fstat(fh.fileno()).st_size
    return size < int.from_bytes(header[16:18], "big") * int.from_bytes(header[28:32], "big")


def stored_rows(path) -> list[int]:
    return sorted(manipctl.load_study(path).index)


def test_a_kill_during_a_save_keeps_what_committed_and_resumes(tmp_path):
    """A writer killed (SIGKILL) while it saves runs, the moment its file is seen shorter
    than its header says (inside a checkpoint, which copies the log into the file, its
    header first), after a seeded random number of saves: every time, load_study reads
    exactly the runs that committed, and the next writer continues; in the end each run
    is stored once."""
    rng = np.random.default_rng(21)
    db = tmp_path / "study" / "results.sqlite"
    printed: set[int] = set()
    mode = "new"
    for _ in range(6):
        proc = writer(db, 0, 400, mode)
        for _ in range(int(rng.integers(5, 40))):      # wait for a few commits, then kill
            line = proc.stdout.readline()
            if not line:
                break
            printed.add(int(line))
        deadline = time.time() + 2
        while not shorter_than_its_header(db) and time.time() < deadline:
            pass
        proc.kill()
        rest, _ = proc.communicate()
        printed |= {int(x) for x in rest.split()}
        mode = "resume"
        rows = stored_rows(db)                     # never "truncated": SQLite reads it
        assert set(rows) >= printed and len(set(rows) - printed) <= 1   # (one unprinted)
        assert len(rows) == len(set(rows))
        printed = set(rows)
    proc = writer(db, 0, 400, "resume")
    proc.communicate()
    assert proc.returncode == 0
    assert stored_rows(db) == list(range(400))
    with Store(db) as store:
        traj = store.trajectories()
    assert all(np.all(traj[k] == k) for k in range(400))


def test_a_reader_polling_a_store_being_written_never_gets_an_error(tmp_path):
    db = tmp_path / "study" / "results.sqlite"
    first = writer(db, 0, 1)
    first.communicate()
    proc = writer(db, 1, 300, "resume")
    seen, errors, polls = 0, [], 0
    while proc.poll() is None:
        polls += 1
        try:
            if polls % 50:
                with Store(db) as reader:               # as replay opens it
                    seen = max(seen, reader.count())
            else:
                seen = max(seen, len(manipctl.load_study(db)))
        except StoreError as err:
            errors.append(str(err))
    proc.communicate()
    assert errors == [] and len(manipctl.load_study(db)) == 300 and seen > 1


def _limited(nbytes):
    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a write past it fails (EFBIG)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return limit


def test_a_full_disk_keeps_what_committed_and_resumes(tmp_path):
    """A file-size limit (as a full disk does) stops the writer in a checkpoint that could
    not grow the file: the file is shorter than its header, the log holds the runs. With
    the limit lifted, load_study reads every committed run and a writer continues."""
    db = tmp_path / "study" / "results.sqlite"
    proc = writer(db, 0, 2000, preexec_fn=_limited(1_500_000))
    out, _ = proc.communicate()
    committed = [int(x) for x in out.split()]
    assert proc.returncode != 0 and 10 < len(committed) < 2000
    rows = stored_rows(db)
    assert rows == committed
    proc = writer(db, 0, len(committed) + 50, "resume")
    proc.communicate()
    assert proc.returncode == 0 and stored_rows(db) == list(range(len(committed) + 50))


def test_a_truncated_file_without_its_log_is_still_refused(tmp_path):
    db = tmp_path / "study" / "results.sqlite"
    with Store(db, create=True) as s:
        s.set_meta(study="abc", kind="montecarlo")
        for k in range(20):
            s.add({"run": k, "point": 0, "draw": k, "controller": "c", "seed": k,
                   "params": {}, "status": "ok", "funnel_kept": True,
                   "time_to_failure": None, "metrics": {}, "error": None,
                   "trajectory": np.zeros((501, 2))})
    data = db.read_bytes()
    db.write_bytes(data[:len(data) // 2])
    for open_ in (lambda: manipctl.load_study(db), lambda: Store(db, write=True)):
        with pytest.raises(StoreError, match=r"truncated \(\d+ of \d+ bytes\)") as err:
            open_()
        assert "\n" not in str(err.value)
    assert db.read_bytes() == data[:len(data) // 2]


# ---------------------------------------------------------------------- a small tmpfs
SMALL = ["--runs", "100", "--seed", "3", "--set", "sim.horizon=1.5", "--jobs", "1",
         "--no-figures"]
TMPFS = """
set -e
mount -t tmpfs -o size=2m tmpfs "$1"
if "$2" -m manipctl study montecarlo paper $3 --out "$1/mc" 2> "$4/full.log"; then exit 5; fi
mount -o remount,size=64m "$1"
"$2" -c "import manipctl; print(len(manipctl.load_study('$1/mc')))" > "$4/loaded.txt"
"$2" -m manipctl study montecarlo paper $3 --out "$1/mc" --resume 2> "$4/resume.log"
cp "$1/mc/results.sqlite" "$4/resumed.sqlite"
"""


def _can_mount(where: Path) -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(["unshare", "-rm", "sh", "-c",
                            f"mount -t tmpfs -o size=1m tmpfs {where}"],
                           capture_output=True)
    return probe.returncode == 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux namespaces")
def test_a_study_on_a_full_tmpfs_resumes_identical_to_an_uninterrupted_one(tmp_path):
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    if not _can_mount(mnt):
        pytest.skip("mounting a tmpfs is not allowed here (unshare -rm: no user namespace)")
    done = subprocess.run(["unshare", "-rm", "bash", "-c", TMPFS, "tmpfs", str(mnt),
                           sys.executable, " ".join(SMALL), str(tmp_path)],
                          env=ENV, capture_output=True, text=True)
    logs = {p.name: p.read_text() for p in tmp_path.glob("*.log")}
    assert done.returncode == 0, (done.stderr, logs)
    assert "the disk is full" in logs["full.log"]
    loaded = int((tmp_path / "loaded.txt").read_text())
    assert 0 < loaded < 100
    assert f"{100 - loaded} computed, {loaded} already stored" in logs["resume.log"]
    # uninterrupted, in a fresh process too (this one may hold other laws, whose gains a
    # resolved scenario holds)
    whole = subprocess.run([sys.executable, "-m", "manipctl", "study", "montecarlo", "paper",
                            *SMALL, "--out", str(tmp_path / "whole")], env=ENV,
                           capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr
    resumed = manipctl.load_study(tmp_path / "resumed.sqlite").drop(columns=list(VOLATILE))
    whole = manipctl.load_study(tmp_path / "whole").drop(columns=list(VOLATILE))
    assert resumed.equals(whole)


# ---------------------------------------------------------------------- a foreign store
def test_resume_on_a_foreign_store_writes_nothing_into_it(tmp_path):
    spec = builders.montecarlo("paper", ["sim.horizon=0.2"], runs=2, seed=1)
    study.run(spec, tmp_path / "s", jobs=1, figures=False)
    db = tmp_path / "s" / "results.sqlite"
    before = (db.read_bytes(), os.stat(db).st_mtime_ns)
    other = builders.montecarlo("paper", ["sim.horizon=0.2"], runs=3, seed=1)
    with pytest.raises(ConfigError, match="different study"):
        study.run(other, tmp_path / "s", resume=True, jobs=1)
    assert (db.read_bytes(), os.stat(db).st_mtime_ns) == before
    assert sorted(p.name for p in db.parent.iterdir()) == ["results.sqlite", "study.toml",
                                                           "summary.csv", "summary.json"]
