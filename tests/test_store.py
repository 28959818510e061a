"""The SQLite results store: atomic per-run rows, unique (study, run), load_study."""

import sqlite3

import numpy as np
import pytest

import manipctl
from manipctl.errors import ManipctlError
from manipctl.studies.store import Store


def row(run, status="ok", traj=True):
    return {"run": run, "point": 0, "draw": run, "controller": "ftnhc-ppc", "seed": 100 + run,
            "params": {"plant.actual.m2": 1.5 + run, "initial.q": [1.0, 0.5 + run]},
            "status": status, "funnel_kept": status == "ok",
            "time_to_failure": None if status == "ok" else 0.5,
            "metrics": {"max_abs_error_after_Ts": [1e-4 * run, 2e-4], "claims": {"x": True},
                        "l2_gain_ratio": None},
            "error": None, "wall_s": 0.1,
            "trajectory": np.arange(6.0).reshape(3, 2) * run if traj else None}


@pytest.fixture
def store(tmp_path):
    s = Store(tmp_path / "study", create=True)
    s.set_meta(study="abc", kind="montecarlo")
    yield s
    s.close()


def test_rows_are_unique_and_survive_reopening(store, tmp_path):
    assert store.add(row(0)) and store.add(row(2, "left_funnel"))
    assert not store.add(row(0))                       # a second copy is ignored
    assert store.done() == {0, 2}
    store.close()
    with Store(tmp_path / "study") as again:
        assert again.done() == {0, 2}
        rows = again.rows()
        assert [r["run"] for r in rows] == [0, 2]
        assert rows[0]["params"]["initial.q"] == [1.0, 0.5]
        traj = again.trajectories()
        np.testing.assert_array_equal(traj[2], np.arange(6.0).reshape(3, 2) * 2)


def test_store_is_plain_sqlite(store):
    store.add(row(1, "left_funnel"))
    db = sqlite3.connect(store.path)
    (count,) = db.execute("SELECT count(*) FROM runs WHERE status = 'left_funnel'").fetchone()
    (value,) = db.execute("SELECT json_extract(metrics, '$.max_abs_error_after_Ts[0]') "
                          "FROM runs").fetchone()
    assert count == 1 and value == pytest.approx(1e-4)
    with pytest.raises(sqlite3.IntegrityError):        # the key is enforced by the schema
        db.execute("INSERT INTO runs (study, run, point, draw, controller, params, status) "
                   "SELECT study, run, point, draw, controller, params, status FROM runs")


def test_load_study_flattens_params_and_metrics(store, tmp_path):
    for k in range(3):
        store.add(row(k, traj=False))
    df = manipctl.load_study(tmp_path / "study")
    assert list(df.index) == [0, 1, 2]
    assert df.loc[2, "params.initial.q_2"] == 2.5
    assert df.loc[1, "max_abs_error_after_Ts_1"] == pytest.approx(1e-4)
    assert df.loc[1, "claims.x"] == True  # noqa: E712
    assert df["funnel_kept"].tolist() == [True, True, True]


def test_missing_store_is_an_error(tmp_path):
    with pytest.raises(ManipctlError, match="no results store"):
        manipctl.load_study(tmp_path / "nothing")


def test_a_failed_row_is_not_done_and_is_replaced(store):
    failed = row(1, "failed", traj=False) | {"metrics": None, "funnel_kept": None,
                                             "error": "worker process died 3 times"}
    assert store.add(row(0)) and store.add(failed, attempts=3)
    assert store.done() == {0}                         # a failed run is to be run again
    assert store.row(1)["status"] == "failed"
    assert not store.add(row(0, "left_funnel"))        # a computed run is never replaced
    assert store.row(0)["status"] == "ok"
    assert store.add(row(1))                           # the retry replaces the failed row
    assert store.done() == {0, 1}
    again = store.row(1)
    assert again["status"] == "ok" and again["error"] is None and again["attempts"] == 4
    assert again["metrics"]["max_abs_error_after_Ts"] == [1e-4, 2e-4]
    np.testing.assert_array_equal(store.trajectories()[1], np.arange(6.0).reshape(3, 2))
    assert [r["run"] for r in store.rows()] == [0, 1]
    assert store.row(7) is None
