"""Any reference trajectory: the ``table`` (C2 spline through samples) and ``quintic``
(minimum-jerk via points) components, their PPOLY rows in the kernel, files relative to
the scenario, replayable scenario.toml, and the bad-input rules."""

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl.cli import main
from manipctl.errors import ConfigError
from manipctl.kernels import signals as ks
from manipctl.scenario import components as comp
from manipctl.scenario import load, trajectories

RNG = np.random.default_rng(3)
T = np.cumsum(RNG.uniform(0.05, 0.3, 30)) - 0.05
T[0] = 0.0
Q = np.column_stack([np.sin(2 * T), np.cos(3 * T) + RNG.normal(0, 0.05, T.size)])
DQ = np.column_stack([2 * np.cos(2 * T), -3 * np.sin(3 * T)])
DDQ = np.column_stack([-4 * np.sin(2 * T), -9 * np.cos(3 * T)])


def kernel_values(rows, t, n=2):
    out, d1, d2 = np.zeros(n), np.zeros(n), np.zeros(n)
    ks.value_and_derivatives(rows, t, t, out, d1, d2)
    return out, d1, d2


def derivative_mismatch(rows, times, n=2, h=1e-6, evaluate=kernel_values):
    """Max over ``times`` of |central difference of q_d - q_d'| and of q_d' - q_d'',
    relative to max(1, |q_d'|) and max(1, |q_d''|): the derivatives are those of the
    values."""
    worst = 0.0
    for t in times:
        (m, dm, _), (_, d, dd), (p, dp, _) = (evaluate(rows, x, n) for x in (t - h, t, t + h))
        worst = max(worst, np.max(np.abs((p - m) / (2 * h) - d)) / max(1, np.abs(d).max()),
                    np.max(np.abs((dp - dm) / (2 * h) - dd)) / max(1, np.abs(dd).max()))
    return worst


def c2_jumps(knots, coeff) -> list[float]:
    """Max jump of the value, slope and curvature at the inner knots (the segment ending
    there evaluated at its end, against the one starting there)."""
    jumps = [0.0, 0.0, 0.0]
    for k in range(1, knots.size):
        h = knots[k] - knots[k - 1]
        for order in range(3):
            for left, right in zip(coeff[:, k - 1], coeff[:, k], strict=True):
                a = np.polyval(np.polyder(left[::-1], order), h)
                b = np.polyval(np.polyder(right[::-1], order), 0.0)
                jumps[order] = max(jumps[order], abs(a - b) / max(1.0, abs(b)))
    return jumps


def table(t=T, *blocks, **fields):
    data = np.hstack(blocks or (Q,))
    return comp.Table(samples=trajectories.Samples(t, data), **fields)


QUINTIC = comp.Quintic(points=((0.0, 1.0), (0.5, -1.0), (0.5, -1.0), (-0.2, 0.3)),
                       durations=(1.0, 0.5, 2.0), start=0.25)


# ---------------------------------------------------------------------- the mathematics
@pytest.mark.parametrize("blocks", [(Q,), (Q, DQ), (Q, DQ, DDQ)], ids=["q", "q-dq", "q-dq-ddq"])
def test_table_derivatives_are_consistent_and_continuous(blocks):
    rows = comp.table((table(T, *blocks),), 2, "reference")
    mid = 0.5 * (T[:-1] + T[1:])
    assert derivative_mismatch(rows, mid) < 1e-6
    assert max(c2_jumps(*trajectories.spline(T, *blocks))) < 1e-9
    for k, tk in enumerate(T):                    # through the samples
        value, slope, curvature = kernel_values(rows, tk)
        np.testing.assert_allclose(value, Q[k], atol=1e-12)
        if len(blocks) > 1:
            np.testing.assert_allclose(slope, DQ[k], atol=1e-10)
        if len(blocks) > 2:
            np.testing.assert_allclose(curvature, DDQ[k], atol=1e-8)


def test_the_checks_fail_on_inconsistent_derivatives_and_a_c1_spline():
    rows = comp.table((table(),), 2, "reference")

    def curvature_dropped(rows, t, n):
        value, slope, _ = kernel_values(rows, t, n)
        return value, slope, np.zeros(n)

    assert derivative_mismatch(rows, [0.9], evaluate=curvature_dropped) > 0.1
    # piecewise cubic Hermite through q and q' (C1): the curvature jumps at the samples
    h = np.diff(T)[:, None]
    m = np.diff(Q, axis=0) / h
    hermite = np.zeros((T.size - 1, 2, 6))
    hermite[..., 0], hermite[..., 1] = Q[:-1], DQ[:-1]
    hermite[..., 2] = (3 * m - 2 * DQ[:-1] - DQ[1:]) / h
    hermite[..., 3] = (DQ[:-1] + DQ[1:] - 2 * m) / h**2
    jumps = c2_jumps(T[:-1], hermite.transpose(1, 0, 2))
    assert jumps[1] < 1e-9 and jumps[2] > 0.1


def test_cubic_table_is_scipys_not_a_knot_spline():
    from scipy import interpolate  # the test extra: never skipped
    knots, coeff = trajectories.spline(T, Q)
    scipy = interpolate.CubicSpline(T, Q)
    for t in np.linspace(0, T[-1], 311):
        value, d1, d2 = trajectories.evaluate(knots, coeff, t)
        for got, order in ((value, 0), (d1, 1), (d2, 2)):
            np.testing.assert_allclose(got, scipy(t, order), atol=1e-10)
    # with q' given, q'' at the samples is the slope of the not-a-knot spline of q'
    knots, coeff = trajectories.spline(T, Q, DQ)
    np.testing.assert_allclose(2 * coeff[:, :, 2].T, interpolate.CubicSpline(T, DQ)(T[:-1], 1),
                               atol=1e-10)


def test_quintic_via_points_are_minimum_jerk_rest_to_rest():
    rows = comp.table((QUINTIC,), 2, "reference")
    times = QUINTIC.times()
    np.testing.assert_allclose(times, [0.25, 1.25, 1.75, 3.75])
    for tk, point in zip(times, QUINTIC.points, strict=True):
        value, d1, d2 = kernel_values(rows, tk)
        np.testing.assert_allclose(value, point, atol=1e-12)
        np.testing.assert_allclose(d1, 0.0, atol=1e-12)
        np.testing.assert_allclose(d2, 0.0, atol=1e-10)
    # halfway through a segment: half the way, at the minimum-jerk peak speed 15/8 D/T
    value, d1, d2 = kernel_values(rows, 0.75)
    np.testing.assert_allclose(value, [0.25, 0.0], atol=1e-12)
    np.testing.assert_allclose(d1, np.array([0.5, -2.0]) * 15 / 8, atol=1e-12)
    np.testing.assert_allclose(d2, 0.0, atol=1e-10)
    np.testing.assert_allclose(kernel_values(rows, 1.5)[0], [0.5, -1.0])   # a dwell
    np.testing.assert_allclose(kernel_values(rows, 9.0)[0], [-0.2, 0.3])   # held after
    np.testing.assert_allclose(kernel_values(rows, 0.1)[0], 0.0)     # not yet switched on
    assert derivative_mismatch(rows, np.linspace(0.3, 3.7, 23)) < 1e-6
    assert {0.25, 1.25, 1.75, 3.75} <= set(QUINTIC.breakpoints())


def test_piecewise_rows_share_a_table_with_other_terms():
    """Term rows, the END row, then the segment blocks: sines before and after the
    piecewise terms keep their rows, and the trig tables stop at END."""
    parts = (comp.Sine(amplitude=0.1, omega=3.0), table(), QUINTIC, comp.Constant(value=1.0))
    rows = comp.table(parts, 2, "reference")
    end = int(np.nonzero(rows[:, ks.KIND] == ks.END)[0][0])
    assert end == 8 and rows.shape[0] == end + 1 + 2 * (T.size - 1) + 2 * 4
    expected = sum(comp.evaluate((c,), 2, 1.3) for c in parts)
    np.testing.assert_allclose(kernel_values(rows, 1.3)[0], expected, atol=1e-12)
    trig = np.zeros((rows.shape[0], ks.TRIG_WIDTH))
    ks.trig_exact(rows, 1.0, 1e-3, 1e-3, trig)
    assert np.all(trig[end:] == 0.0) and np.any(trig[:2] != 0.0)


# ---------------------------------------------------------------------- scenario files
def scenario_text(reference: str, horizon=2.0) -> str:
    return f"""
name = "traj"
[initial]
q = [0.05, 1.0]
dq = [0.0, 0.0]
[[reference]]
{reference}
[ppf]
rho_T = 0.2
[control]
controller = "ctc"
[sim]
horizon = {horizon}
dt = 1e-3
"""


def write_csv(path, t=T, data=Q, header="t,q1,q2"):
    lines = [header] if header else []
    lines += [",".join(repr(float(x)) for x in (tk, *row)) for tk, row in zip(t, data,
                                                                          strict=True)]
    path.write_text("# a planner's output\n" + "\n".join(lines) + "\n")


@pytest.fixture
def folders(tmp_path, monkeypatch):
    scen = tmp_path / "scenarios"
    scen.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    return scen, elsewhere


def test_a_relative_file_is_read_next_to_the_scenario_and_the_written_scenario_replays(
        folders):
    scen, elsewhere = folders
    write_csv(scen / "traj.csv")
    (scen / "s.toml").write_text(scenario_text('type = "table"\nfile = "traj.csv"'))
    s = load(scen / "s.toml")
    ref = s.reference[0]
    assert ref.source == str((scen / "traj.csv").resolve())
    np.testing.assert_array_equal(ref.t, T)
    tables = s.signal_tables(2)["reference"]
    written = elsewhere / "run-scenario.toml"
    written.write_text(s.to_toml())
    (scen / "traj.csv").unlink()                    # the samples travel inline
    replayed = load(written)
    np.testing.assert_array_equal(replayed.signal_tables(2)["reference"], tables)
    r = manipctl.simulate(replayed)
    assert r.status == "ok"
    knots, coeff = trajectories.spline(T, Q)
    expected = np.array([trajectories.evaluate(knots, coeff, t)[0] for t in r.t])
    np.testing.assert_allclose(r.q_ref, expected, atol=1e-12)


def test_npz_tables_with_velocities(folders):
    scen, _ = folders
    np.savez(scen / "traj.npz", t=T, q=Q, dq=DQ)
    (scen / "s.toml").write_text(scenario_text('type = "table"\nfile = "traj.npz"'))
    rows = load(scen / "s.toml").signal_tables(2)["reference"]
    for k in (3, 11):
        value, slope, _ = kernel_values(rows, T[k])
        np.testing.assert_allclose(value, Q[k], atol=1e-12)
        np.testing.assert_allclose(slope, DQ[k], atol=1e-10)


BAD_TABLES = {
    "non-increasing t": (lambda t, q: (np.r_[t[:5], t[4], t[6:]], q),
                         "t must increase strictly (sample 6"),
    "NaN": (lambda t, q: (t, np.where(np.arange(q.size).reshape(q.shape) == 7, np.nan, q)),
            "samples must be finite (sample 4"),
    "three samples": (lambda t, q: (t[:3], q[:3]), "needs at least 4 samples"),
    "wrong columns": (lambda t, q: (t, np.hstack([q, q[:, :1]])),
                      "3 columns after t"),
    "short": (lambda t, q: (t[t < 1.0], q[t < 1.0]), "before the horizon 2 s"),
}


@pytest.mark.parametrize("case", BAD_TABLES, ids=list(BAD_TABLES))
def test_bad_tables_are_one_line_naming_the_file_and_the_rule(folders, case):
    scen, elsewhere = folders
    change, message = BAD_TABLES[case]
    t, q = change(T, Q)
    write_csv(scen / "traj.csv", t, q, header="")
    path = scen / "s.toml"
    path.write_text(scenario_text('type = "table"\nfile = "traj.csv"'))
    with pytest.raises(ConfigError) as err:
        load(path)
    text = str(err.value)
    assert message in text and "reference.0" in text and "traj.csv" in text, text
    out = elsewhere / "out"
    res = CliRunner().invoke(main, ["run", str(path), "--out", str(out), "--no-figures"])
    assert res.exit_code == 2 and message in res.output
    assert len(res.output.strip().splitlines()) == 1 and "Traceback" not in res.output
    assert not out.exists() and os.listdir(elsewhere) == []


@pytest.mark.parametrize("reference, message", [
    ('type = "table"\nfile = "missing.csv"', "reference.0.file: no such file"),
    ('type = "quintic"\npoints = [[0, 1], [1, 0]]\ndurations = [0.0]',
     "reference.0.durations: must be > 0"),
    ('type = "quintic"\npoints = [[0, 1], [1, 0], [0, 0]]\ndurations = [1.0, -2.0]',
     "reference.0.durations: must be > 0"),
    ('type = "quintic"\npoints = [[0, 1], [1, 0]]\ndurations = [1.0, 1.0]',
     "reference.0.durations: expected one per segment (1)"),
    ('type = "quintic"\npoints = [[0, 1, 2], [1, 0, 2]]\ndurations = [1.0]',
     "reference.0.points: expected 1 value, or one per joint (2)"),
    ('type = "table"\nt = [0, 1, 2, 3]\nsamples = [[0, 1], [1, 0], [0, 0], [1, 1]]',
     "before the horizon 5 s"),
])
def test_bad_trajectories(folders, reference, message):
    scen, _ = folders
    (scen / "s.toml").write_text(scenario_text(reference, horizon=5.0))
    with pytest.raises(ConfigError, match=None) as err:
        load(scen / "s.toml")
    assert message in str(err.value)


def test_a_first_row_with_a_typo_is_an_error_not_a_header(folders):
    """Only a first line of names is a header: one of numbers with a typo is a row, named
    with its line and cell (it was dropped as a "header", the table one sample short)."""
    scen, _ = folders
    write_csv(scen / "traj.csv", header="")
    lines = (scen / "traj.csv").read_text().splitlines()
    lines[1] = lines[1].replace(",", ",x", 1)          # "0.0,x0.05..." (line 2: a comment first)
    (scen / "traj.csv").write_text("\n".join(lines) + "\n")
    (scen / "s.toml").write_text(scenario_text('type = "table"\nfile = "traj.csv"'))
    with pytest.raises(ConfigError, match=r"line 2: 'x[-0-9.e]+' is not a number"):
        load(scen / "s.toml")


def test_a_byte_order_mark_without_a_header_keeps_the_first_row(folders):
    """A spreadsheet's UTF-8 BOM before the first row of numbers: the row is a sample (it
    was taken for a header and dropped)."""
    scen, _ = folders
    write_csv(scen / "traj.csv", header="")
    text = (scen / "traj.csv").read_text().replace("# a planner's output\n", "")
    (scen / "traj.csv").write_bytes(b"\xef\xbb\xbf" + text.encode())
    (scen / "s.toml").write_text(scenario_text('type = "table"\nfile = "traj.csv"'))
    np.testing.assert_array_equal(load(scen / "s.toml").reference[0].t, T)


@pytest.mark.parametrize("kind, message", [
    ("loop", "is a loop of symbolic links"),
    ("folder", "is a folder, not a table of samples"),
    ("fifo", "is not a regular file (a FIFO, a device?)"),
])
def test_a_table_file_that_is_no_file_is_one_line(folders, kind, message):
    """A table's file that is a loop of links (was a traceback), a folder or a FIFO (were
    "no such file"; a FIFO read would wait for ever): one line naming it."""
    scen, _ = folders
    target = scen / "traj.csv"
    if kind == "loop":
        os.symlink(scen / "other.csv", target)
        os.symlink(target, scen / "other.csv")
    elif kind == "folder":
        target.mkdir()
    else:
        if not hasattr(os, "mkfifo"):
            pytest.skip("no FIFOs on this system")
        os.mkfifo(target)
    (scen / "s.toml").write_text(scenario_text('type = "table"\nfile = "traj.csv"'))
    with pytest.raises(ConfigError) as err:
        load(scen / "s.toml")
    text = str(err.value)
    assert "\n" not in text and text.startswith("reference.0.file: ") and message in text


# ---------------------------------------------------------------------- the shipped one
@pytest.fixture(scope="module")
def viapoints():
    pytest.importorskip("pinocchio")
    s = load("panda_viapoints")
    return s, manipctl.simulate(s)


def test_panda_viapoints_stays_inside_the_joint_limits_and_keeps_the_funnel(viapoints):
    from manipctl.simulation import prepare

    s, r = viapoints
    limits = prepare(s).actual.position_limits
    assert np.all((r.q_ref > limits[:, 0]) & (r.q_ref < limits[:, 1]))
    assert np.all((r.q > limits[:, 0]) & (r.q < limits[:, 1]))
    assert r.status == "ok" and r.horizon_reached
    m = r.metrics
    assert max(m["max_abs_error_after_Ts"]) < 0.005              # rho_T
    assert np.all(np.array(m["max_abs_torque"]) < prepare(s).actual.effort_limits)
    json.dumps(m)
