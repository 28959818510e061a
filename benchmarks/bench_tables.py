"""What a trajectory table costs a user: a large CSV as the reference of a run and of a study.

    python benchmarks/bench_tables.py [--mb 15] [--runs 4]

Writes a CSV of about ``--mb`` MB (t, q_1, q_2 of the two-link arm, a smooth path sampled
finely) and a scenario that reads it, then, each in a fresh process (as a user waits):

(a) ``manipctl run S --no-figures``: wall time, peak memory, and the bytes the run folder
    holds for the scenario (scenario.toml and any table file beside it);
(b) ``manipctl study montecarlo S --runs N -j 1 --no-figures``: wall time, peak memory,
    and per run (from its store row) the run's wall time beside its compiled loop's
    (``kernel_s``): what the table adds to every run is their difference;
(c) ``manipctl replay STUDY 0``: wall time (the stored table read back).

The numba cache is the caller's (``NUMBA_CACHE_DIR``), warmed by a first short run that is
not timed, so compile time is not part of any number. Everything is written to a temporary
folder, removed at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SCENARIO = """
name = "table-bench"
[initial]
q = [0.05, 1.0]
dq = [0.0, 0.0]
[[reference]]
type = "table"
file = "{file}"
[ppf]
rho_T = 0.2
[control]
controller = "ctc"
[sim]
horizon = {horizon}
dt = 1e-3
[montecarlo.vary]
"initial.q" = {{ dist = "normal", mean = [0.05, 1.0], std = 0.001 }}
"""


def write_table(path: Path, megabytes: float, horizon: float) -> int:
    """A CSV of about ``megabytes`` MB covering [0, horizon + 1] s; returns its rows."""
    rows = max(8, int(megabytes * 1e6 / 60))          # ~60 bytes a row at repr precision
    t = np.linspace(0.0, horizon + 1.0, rows)
    q = np.column_stack([0.05 + 0.3 * np.sin(t), 1.0 + 0.2 * np.cos(2 * t)])
    with path.open("w") as f:
        f.write("t,q1,q2\n")
        np.savetxt(f, np.column_stack([t, q]), delimiter=",", fmt="%.17g")
    return rows


def timed(cmd: list[str], env: dict, cwd: Path) -> tuple[float, float]:
    """(wall s, peak resident MB) of the command in a fresh process."""
    with tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - start
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode:
            err.seek(0)
            raise SystemExit(f"{' '.join(cmd)} failed:\n{err.read().decode()[-2000:]}")
    return wall, usage.ru_maxrss / 1024


def folder_bytes(folder: Path, names=("scenario.toml", "study.toml")) -> int:
    total = 0
    for p in folder.rglob("*"):
        if p.is_file() and (p.name in names or p.suffix in (".npz", ".npy")
                            and p.name != "timeseries.npz"):
            total += p.stat().st_size
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mb", type=float, default=15.0)
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--horizon", type=float, default=2.0)
    args = parser.parse_args()
    env = dict(os.environ)
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1] / "src")
    cli = [sys.executable, "-m", "manipctl"]
    with tempfile.TemporaryDirectory(prefix="bench-tables-") as tmp:
        tmp = Path(tmp)
        warm = tmp / "warm.csv"
        write_table(warm, 0.01, 0.2)
        (tmp / "warm.toml").write_text(SCENARIO.format(file=warm.name, horizon=0.2))
        subprocess.run([*cli, "run", "warm.toml", "--no-figures", "--out", "w"], env=env,
                       cwd=tmp, check=True, stdout=subprocess.DEVNULL)
        csv = tmp / "table.csv"
        rows = write_table(csv, args.mb, args.horizon)
        (tmp / "s.toml").write_text(SCENARIO.format(file=csv.name, horizon=args.horizon))
        print(f"{platform.node()}, {os.cpu_count()} cores (shared: the numbers are those of "
              f"a loaded machine unless it was quiet), Python {platform.python_version()}")
        print(f"table: {csv.stat().st_size / 1e6:.1f} MB CSV, {rows} rows; horizon "
              f"{args.horizon:g} s, dt 1e-3")
        wall, peak = timed([*cli, "run", "s.toml", "--no-figures", "--out", "r"], env, tmp)
        print(f"(a) run:    {wall:7.2f} s wall, peak {peak:7.0f} MB, the scenario in the "
              f"run folder {folder_bytes(tmp / 'r') / 1e6:.2f} MB")
        wall, peak = timed([*cli, "study", "montecarlo", "s.toml", "--runs", str(args.runs),
                            "-j", "1", "--batch", "1", "--no-figures", "--out", "st"], env,
                           tmp)
        db = sqlite3.connect(tmp / "st" / "results.sqlite")
        per_run = _per_run(db)
        db.close()
        print(f"(b) study:  {wall:7.2f} s wall, peak {peak:7.0f} MB, {args.runs} runs, the "
              f"study's table copies {folder_bytes(tmp / 'st') / 1e6:.2f} MB")
        for run, wall_s, kernel_s in per_run:
            print(f"    run {run}: {wall_s:7.3f} s wall, its compiled loop {kernel_s:7.3f} s")
        wall, _ = timed([*cli, "replay", "st", "0"], env, tmp)
        print(f"(c) replay: {wall:7.2f} s wall")


def _per_run(db) -> list[tuple[int, float, float]]:
    """(run, wall_s, kernel_s) of every stored run."""
    cols = [r[1] for r in db.execute("PRAGMA table_info(runs)")]
    out = []
    for record in db.execute("SELECT * FROM runs ORDER BY run"):
        row = dict(zip(cols, record, strict=True))
        wall = row.get("wall_s")
        kernel = row.get("kernel_s")
        if kernel is None and row.get("metrics"):
            kernel = json.loads(row["metrics"]).get("sim_wall_time_s")
        out.append((row["run"], float(wall or float("nan")), float(kernel or float("nan"))))
    return out


if __name__ == "__main__":
    main()
