"""A trajectory table is read and checked once, then carried as arrays: a study's runs do not
parse it again, a run folder and a study keep it as a file beside their scenario (named by
its digest), not inline, and what reads the table gives the exact samples (issue 21, class
6: a 15 MB table made each run of a study take seconds, its compiled loop 0.03 s; a
152 MB CSV wrote a 229 MB scenario.toml)."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from click.testing import CliRunner

from manipctl import config
from manipctl.cli import main
from manipctl.errors import ConfigError, ManipctlError
from manipctl.output import load_run
from manipctl.scenario import load, trajectories
from manipctl.studies import builders
from manipctl.studies.spec import StudySpec

ROWS = 3000
SCENARIO = """
name = "table-cost"
[initial]
q = [0.05, 1.0]
dq = [0.0, 0.0]
[[reference]]
type = "table"
file = "traj.csv"
[ppf]
rho_T = 0.2
[control]
controller = "ctc"
[sim]
horizon = 0.05
dt = 1e-3
[montecarlo.vary]
"initial.q" = { dist = "normal", mean = [0.05, 1.0], std = 0.001 }
"""


def samples(rows=ROWS):
    t = np.linspace(0.0, 3.0, rows)
    return t, np.column_stack([0.05 + 0.3 * np.sin(t), 1.0 + 0.2 * np.cos(2 * t)])


@pytest.fixture
def folder(tmp_path, monkeypatch):
    t, q = samples()
    with (tmp_path / "traj.csv").open("w") as f:
        f.write("t,q1,q2\n")
        for row in np.column_stack([t, q]):
            f.write(",".join(repr(float(x)) for x in row) + "\n")
    (tmp_path / "s.toml").write_text(SCENARIO)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_runs_of_a_study_do_not_parse_the_table_again(folder, monkeypatch):
    """Building a run costs the same for 3000 samples as for none: the table's values are
    not coerced one by one (the old spec deep-copied and coerced every sample per run:
    tens of thousands of calls here), nor read, nor checked again."""
    spec = builders.montecarlo("s.toml", runs=3)
    calls = {"coerce": 0, "read": 0, "samples": 0}
    real_coerce, real_read = config.coerce, trajectories.read
    real_init = trajectories.Samples.__init__

    def coerce(*args, **kwargs):
        calls["coerce"] += 1
        return real_coerce(*args, **kwargs)

    def read(*args, **kwargs):
        calls["read"] += 1
        return real_read(*args, **kwargs)

    def init(self, *args, **kwargs):
        calls["samples"] += 1
        real_init(self, *args, **kwargs)

    monkeypatch.setattr(config, "coerce", coerce)
    monkeypatch.setattr(trajectories, "read", read)
    monkeypatch.setattr(trajectories.Samples, "__init__", init)
    for run in range(3):
        scenario, _, _ = spec.build(run)
        assert scenario.reference[0].samples.t.size == ROWS
    assert calls["read"] == 0 and calls["samples"] == 0, calls
    assert calls["coerce"] < 600, calls            # the scenario's own keys, per run


def test_a_spec_carries_its_table_exactly_and_refuses_a_damaged_one(folder):
    spec = builders.montecarlo("s.toml", runs=2)
    text = spec.to_json()
    binary = ROWS * 3 * 8
    assert len(text) < 1.5 * binary + 20_000       # base64, not lists of numbers
    back = StudySpec.from_json(text)
    got = back.scenario["reference"][0]["samples"]
    t, q = samples()
    assert got.t.tobytes() == trajectories.Samples(*trajectories.read(folder / "traj.csv")
                                                   ).t.tobytes()
    np.testing.assert_allclose(got.values, q, rtol=0, atol=0)
    assert back == spec and back.to_json() == text
    doc = json.loads(text)
    encoded = doc["scenario"]["reference"][0]["samples"]
    encoded["sha256"] = "0" * 64
    with pytest.raises(ManipctlError, match="trajectory table is damaged"):
        StudySpec.from_json(json.dumps(doc))


def test_a_run_folder_keeps_the_table_beside_its_scenario_and_replays_it(folder):
    res = CliRunner().invoke(main, ["run", "s.toml", "--no-figures", "--out", "r"])
    assert res.exit_code == 0, res.output
    text = (folder / "r" / "scenario.toml").read_text()
    assert len(text) < 20_000, len(text)            # not the samples inline
    entry = tomllib.loads(text)["reference"][0]
    copy = folder / "r" / entry["file"]
    assert copy.is_file() and entry["file"].startswith("table-")
    assert entry["source"] == str(folder / "traj.csv")
    (folder / "traj.csv").unlink()                  # the copy is what replays
    run = load_run(folder / "r")
    original = trajectories.Samples(*samples())
    assert run.scenario.reference[0].samples.digest == entry["sha256"]
    np.testing.assert_array_equal(run.scenario.reference[0].samples.values,
                                  np.asarray(original.values))
    # a changed copy is refused in one line, not run as if it were the run's table
    t, q = samples()
    q[5, 0] += 1e-9
    from manipctl import io
    io.write_npz(copy, {"t": t, "samples": q})
    with pytest.raises(ConfigError, match="not the samples this scenario was written with"):
        load(folder / "r" / "scenario.toml")


def test_a_study_keeps_the_table_beside_study_toml(folder):
    res = CliRunner().invoke(main, ["study", "montecarlo", "s.toml", "--runs", "2", "-j", "1",
                                    "--batch", "1", "--no-figures", "--out", "st"])
    assert res.exit_code == 0, res.output
    text = (folder / "st" / "study.toml").read_text()
    assert len(text) < 20_000, len(text)
    entry = tomllib.loads(text)["reference"][0]
    assert (folder / "st" / entry["file"]).is_file()


def test_the_fast_csv_parser_gives_the_exact_parser_s_bits(tmp_path):
    """numpy's parser (the fast path) rounds as Python's float() does: the written floats
    come back bit for bit, comments, blank lines, spaces and CRLF included."""
    rng = np.random.default_rng(7)
    data = rng.normal(size=(200, 4)) * 10.0 ** rng.integers(-12, 12, size=(200, 4))
    data[:, 0] = np.cumsum(rng.uniform(0.001, 1.0, 200))
    lines = ["# planner output", "time, a, b, c", ""]
    lines += [" , ".join(repr(float(x)) for x in row) + ("  # note" if i % 7 == 0 else "")
              for i, row in enumerate(data)]
    path = tmp_path / "x.csv"
    path.write_text("\r\n".join(lines) + "\r\n")
    t, values = trajectories.read(path)
    assert np.column_stack([t, values]).tobytes() == data.tobytes()


def test_a_header_that_names_other_columns_than_the_rows_is_an_error(tmp_path):
    """A first line of names is a header only where it names the rows' columns: one that
    does not (a first row of typos, say) is an error naming the line, not dropped."""
    t, q = samples(10)
    path = tmp_path / "x.csv"
    path.write_text("t,q1\n" + "\n".join(",".join(repr(float(x)) for x in (a, *b))
                                       for a, b in zip(t, q, strict=True)))
    with pytest.raises(trajectories.TableError, match=r"line 2: 3 columns, the header "
                                                      r"\(line 1\) names 2"):
        trajectories.read(path)
