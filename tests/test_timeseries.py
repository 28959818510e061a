"""timeseries.npz: compressed, without the columns computed from the others, and read back
by ``load_run`` into exactly the columns of ``SimulationResult.columns()``."""

import zipfile

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl import io
from manipctl.cli import main
from manipctl.errors import ConfigError
from manipctl.output import derived, load_run, stored_columns, write_run, write_timeseries


def same(a: dict, b: dict) -> None:
    """Equal names in the same order, equal arrays bit for bit (NaN included)."""
    assert list(a) == list(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), k


@pytest.fixture(scope="module")
def short():
    """1 s of the paper scenario with the letter's law (its state and signals), with
    performance weights other than 1 (the L2 series must use the scenario's)."""
    sc = manipctl.load_scenario("paper", ["sim.horizon=1.0",
                                          "metrics.performance_weights=[0.3,2.5]"])
    return sc, manipctl.simulate(sc)


def test_a_run_reads_back_bit_for_bit(tmp_path, short):
    sc, result = short
    write_run(tmp_path / "run", sc, [result], figures=False)
    run = load_run(tmp_path / "run")
    same(run.columns, result.columns())
    assert run.metrics["max_abs_torque"] == result.metrics["max_abs_torque"]
    assert run.metrics["final_time"] == result.final_time
    np.testing.assert_array_equal(run.joints("x1")[:-1], result.e)   # then the row at T
    frame = run.frame()
    assert frame.index.name == "t" and list(frame.columns) == list(result.columns())[1:]
    assert run.scenario.sim.horizon == 1.0


def test_the_check_fails_on_other_weights(tmp_path, short):
    """The L2 series are computed from scenario.toml's weights: other weights there give
    other series (so the test above would see weights taken from anywhere else)."""
    sc, result = short
    write_run(tmp_path / "run", sc, [result], figures=False)
    toml = tmp_path / "run" / "scenario.toml"
    toml.write_text(toml.read_text().replace("0.3,", "0.31,"))
    ratio = load_run(tmp_path / "run").columns["l2_ratio"]
    assert not np.array_equal(ratio, result.columns()["l2_ratio"])


def test_the_file_is_deflated_and_stores_no_derived_column(tmp_path, short):
    sc, result = short
    path = write_timeseries(tmp_path, [result])
    with zipfile.ZipFile(path) as zf:
        infos = zf.infolist()
    assert {i.compress_type for i in infos} == {zipfile.ZIP_DEFLATED}
    names = [i.filename.removesuffix(".npy") for i in infos]
    assert names == list(stored_columns(result))
    assert not set(names) & set(derived(2)) and {"x1_1", "x2_2", "l2_ratio"} <= set(derived(2))
    assert {"q_1", "q_ref_2", "tau_1", "w_2", "rho_1", "eta_2", "xi_1"} <= set(names)
    raw = sum(v.nbytes for v in result.columns().values())
    assert path.stat().st_size < 0.7 * raw
    same(dict(np.load(path)), stored_columns(result))         # plain np.load reads it


def test_the_paper_run_at_full_rate(tmp_path, paper_result):
    """10 s at every step: 26 float64 columns of 100,000 values (20.8 MB) were stored; the
    19 stored now deflate to about 11.5 MB (the values exact: most of a float64's bits
    are noise to deflate)."""
    path = write_timeseries(tmp_path, [paper_result])
    assert paper_result.t.size == 100_000
    assert path.stat().st_size < 12.5e6


def test_several_runs_under_their_labels(tmp_path, short):
    sc, result = short
    other = manipctl.simulate(sc, "ctc")
    write_run(tmp_path / "run", sc, [result, other], figures=False)
    for name, r in (("ftnhc-ppc", result), ("ctc", other)):
        run = load_run(tmp_path / "run", name)
        same(run.columns, r.columns())
        assert run.metrics["max_abs_torque"] == r.metrics["max_abs_torque"]
    assert load_run(tmp_path / "run").label == "ftnhc-ppc"       # the first
    with pytest.raises(ConfigError, match=r"'pd' is not in this run \(ftnhc-ppc, ctc\)"):
        load_run(tmp_path / "run", "pd")
    write_timeseries(tmp_path / "cmp", [result, other], labels=["a (x)", "b"])
    assert io.npz_names(tmp_path / "cmp" / "timeseries.npz")[0] == "a (x)/t"
    with pytest.raises(ValueError, match="unique"):
        write_timeseries(tmp_path / "cmp", [result, other], labels=["a", "a"])


def test_an_older_run_with_every_column_still_reads(tmp_path, short):
    sc, result = short
    (tmp_path / "old").mkdir()
    np.savez(tmp_path / "old" / "timeseries.npz", **result.columns())
    same(load_run(tmp_path / "old").columns, result.columns())


def test_what_cannot_be_read_is_one_line(tmp_path):
    with pytest.raises(ConfigError, match="not a run folder .no timeseries.npz."):
        load_run(tmp_path)
    (tmp_path / "timeseries.npz").write_bytes(b"PK\x03\x04 broken")
    with pytest.raises(manipctl.ManipctlError, match="not a readable time series archive"):
        load_run(tmp_path)


def test_run_record_every(tmp_path):
    res = CliRunner().invoke(main, ["run", "--set", "sim.horizon=0.5", "--no-figures",
                                    "--record-every", "10", "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    run = load_run(tmp_path / "r")
    # 500 records, every 10 steps of 1e-4 s, then the state at the horizon
    assert run.stored["t"].size == 501 and run.scenario.sim.record_every == 10
    assert run.stored["t"][-1] == 0.5
    np.testing.assert_allclose(np.diff(run.stored["t"]), 1e-3, rtol=1e-9)
    bad = CliRunner().invoke(main, ["run", "--record-every", "0", "--out",
                                    str(tmp_path / "x")])
    assert bad.exit_code == 2 and bad.output.startswith("error: sim.record_every: must be >= 1")
    assert not (tmp_path / "x").exists()
