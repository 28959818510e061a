"""Progress (cli.progress.progress): n of m with an ETA that leaves out the start-up; in a
log, plain lines at each twentieth of the count and at the end; on a terminal, a bar drawn
from the first update on; and what the commands show with it."""

import re

import pytest
from click.testing import CliRunner

from manipctl.cli import main, run
from manipctl.cli import progress as cli_progress


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(cli_progress.time, "perf_counter", c)
    return c


@pytest.fixture
def log(monkeypatch):
    """stderr is not a terminal (whatever runs the tests)."""
    monkeypatch.setenv("TTY_COMPATIBLE", "0")
    monkeypatch.delenv("FORCE_COLOR", raising=False)


def lines(capsys) -> list[str]:
    out = capsys.readouterr()
    assert out.out == ""
    return out.err.splitlines()


@pytest.mark.parametrize("total, expected", [(1000, 20), (7, 7), (20, 20), (21, 11),
                                             (1, 1)])
def test_a_log_gets_a_line_each_twentieth_and_at_the_end(capsys, log, clock, total, expected):
    with cli_progress.progress(total, "montecarlo") as p:
        for done in range(total + 1):
            clock.now = done
            p.update(done, total)
    printed = lines(capsys)
    assert len(printed) == expected
    assert printed[-1] == f"manipctl: montecarlo: {total}/{total} runs in {total:.1f} s"
    counts = [int(re.search(r": (\d+)/", ln)[1]) for ln in printed]
    assert counts == sorted(counts) and all(b - a <= -(-total // 20)
                                            for a, b in zip([0, *counts[:-1]], counts, strict=True))


def test_the_eta_leaves_out_the_start_up(capsys, log, clock):
    """50 s before the first run comes back (workers loading compiled code), then a run a
    second: after 11 runs 89 remain, 89 s (not 89 x 60/11 s)."""
    with cli_progress.progress(100, "sweep") as p:
        p.update(0, 100)
        p.note("starting 2 worker processes")
        for done in range(1, 101):
            clock.now = 49.0 + done
            p.update(done)
            if done == 11:
                assert p.eta() == pytest.approx(89.0)
    printed = lines(capsys)
    assert printed[0] == "manipctl: sweep: starting 2 worker processes"
    assert printed[1].startswith("manipctl: sweep: 5/100 runs (5%), 0:00:54 elapsed, ETA "
                                 "0:01:35")
    assert printed[-1] == "manipctl: sweep: 100/100 runs in 149.0 s"


def test_a_resumed_count_starts_where_it_is(capsys, log, clock):
    with cli_progress.progress(1000, "sweep") as p:
        p.update(500, 1000)
        p.update(549)
        p.update(550)
    assert [ln.split(": ")[2].split(" (")[0] for ln in lines(capsys)] == [
        "500/1000 runs", "550/1000 runs"]


def test_notes_and_the_last_line(capsys, log, clock):
    with cli_progress.progress(100_000, "ftnhc-ppc on paper", unit="steps", lines=None) as p:
        p.note("")
        p.update(77_000)                      # a run that stopped early: its last line
    with cli_progress.progress(None, "arm.gif", unit="frames") as p:
        p.note("drawing 10 s of the run")
        clock.now = 3.0
    assert lines(capsys) == ["manipctl: ftnhc-ppc on paper: 77000/100000 steps in 0.0 s",
                             "manipctl: arm.gif: drawing 10 s of the run",
                             "manipctl: arm.gif: done in 3.0 s"]


def test_nothing_more_after_an_error(capsys, log):
    with pytest.raises(KeyboardInterrupt), cli_progress.progress(10, "sweep") as p:
        p.update(3)
        raise KeyboardInterrupt
    assert lines(capsys) == ["manipctl: sweep: 3/10 runs (30%), 0:00:00 elapsed"]


def test_a_terminal_gets_a_bar_from_the_first_update_on(capsys, monkeypatch):
    monkeypatch.setenv("FORCE_COLOR", "1")
    monkeypatch.setenv("COLUMNS", "120")          # room for the whole note
    monkeypatch.delenv("TTY_COMPATIBLE", raising=False)
    with cli_progress.progress(3, "montecarlo") as p:
        assert capsys.readouterr().err == ""          # not drawn yet (a compile bar may be)
        p.note("starting 2 worker processes")
        for done in range(4):
            p.update(done, 3)
    err = capsys.readouterr().err
    assert "3/3 runs" in err and "starting 2 worker processes" in err
    assert "manipctl:" not in err                     # no plain lines


def test_a_short_run_on_a_terminal_shows_nothing(capsys, monkeypatch):
    monkeypatch.setenv("FORCE_COLOR", "1")
    with cli_progress.progress(10, "ftnhc-ppc on paper", lines=None, bar=False) as p:
        p.note("x")
        p.update(10)
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("width", [60, 80, 200])
def test_a_bar_line_keeps_its_clock_and_eta_and_shortens_the_description(width):
    """At 80 columns rich squeezed every column alike ("12… ET… ftnhc-ppc: sampling
    ladder"): the count, the clock and the ETA stay whole, the texts are shortened."""
    import io

    from rich.console import Console

    buf = io.StringIO()
    con = Console(file=buf, width=width, force_terminal=True, color_system=None)
    bar = cli_progress.count_bar(con, auto_refresh=False)
    task = bar.add_task("[printed] compare: the robustness studies of every law", total=100,
                        info="12/100 runs", eta="ETA 0:01:23", phase="",
                        note="ftnhc-ppc: sampling ladder; running hinf-chen1994")
    bar.update(task, completed=12)
    con.print(bar.make_tasks_table(bar.tasks))
    bar.update(task, completed=0, phase="starting 2 worker processes, loading compiled code")
    con.print(bar.make_tasks_table(bar.tasks))
    printed = buf.getvalue().splitlines()
    assert len(printed) == 2
    for line in printed:
        assert len(line) <= width
        assert "12/100 runs 0:00:00 ETA 0:01:23" in line
        assert line.startswith("[printed]")
    assert ("ftnhc-ppc: sampling ladder; running hinf-chen1994" in printed[0]) == (width >= 200)


def test_fit_texts_cuts_the_note_first_and_keeps_a_description():
    d, p, n = cli_progress.fit_texts(40, 20, "a long description", "", "a long note here")
    assert d == "a long descr…" and len(d) + len(n) <= 20 and n.endswith("…")
    assert cli_progress.fit_texts(100, 20, "short", "phase", "note") == ("short", "phase", "note")
    d, p, n = cli_progress.fit_texts(20, 25, "a long description", "x", "y")
    assert len(d) == cli_progress.MIN_DESCRIPTION and (p, n) == ("", "")


# ---------------------------------------------------------------------- commands
def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_a_study_in_a_log_says_what_it_does_from_the_start(tmp_path, log):
    res = invoke("study", "montecarlo", "paper", "--runs", 3, "--set", "sim.horizon=0.3",
                 "--jobs", 1, "--no-figures", "--out", tmp_path / "s")
    assert res.exit_code == 0, res.output
    printed = [ln for ln in res.stderr.splitlines() if ln.startswith("manipctl: montecarlo")]
    assert printed[0] == "manipctl: montecarlo: running the first run"
    assert [ln.split(": ")[2].split(" ")[0] for ln in printed[1:]] == ["1/3", "2/3", "3/3"]
    assert printed[-1].startswith("manipctl: montecarlo: 3/3 runs in ")
    assert "3 runs: 3 computed, 0 already stored" in res.stderr


def test_run_in_a_log_prints_a_line_when_done(tmp_path, log, monkeypatch):
    res = invoke("run", "--set", "sim.horizon=0.5", "--no-figures", "--out", tmp_path / "a")
    assert res.exit_code == 0, res.output
    assert re.search(r"^manipctl: ftnhc-ppc on paper: 5000/5000 steps in \d+\.\d s$",
                     res.stderr, re.M)
    monkeypatch.setattr(run, "PROGRESS_WORK", 1000)       # a long run: every 5 % too
    res = invoke("run", "--set", "sim.horizon=0.5", "--no-figures", "--out", tmp_path / "b")
    steps = [ln for ln in res.stderr.splitlines() if "steps" in ln]
    assert len(steps) == 20 and steps[0].startswith("manipctl: ftnhc-ppc on paper: 250/5000")
    assert steps[-1].startswith("manipctl: ftnhc-ppc on paper: 5000/5000 steps in ")


def test_arm_animate_in_a_log_says_what_it_draws(tmp_path, log):
    run_dir = tmp_path / "ur5"
    res = invoke("run", "ur5", "--set", "sim.horizon=0.2", "--no-figures", "--out", run_dir)
    assert res.exit_code == 0, res.output
    res = invoke("arm", run_dir, "--animate", "--fps", 10)
    assert res.exit_code == 0, res.output
    printed = [ln for ln in res.stderr.splitlines() if ln.startswith("manipctl: arm.gif")]
    # to the time series' last row, the horizon's
    assert printed[0] == "manipctl: arm.gif: drawing t = 0 to 0.2 s at 10 frames per second"
    assert re.fullmatch(r"manipctl: arm\.gif: 1/3 frames \(33%\), 0:00:0\d elapsed "
                        r"\[drawing t = 0 to 0\.2 s at 10 frames per second\]", printed[1])
    assert re.fullmatch(r"manipctl: arm\.gif: 3/3 frames in \d+\.\d s", printed[-1])
    assert f"wrote {run_dir / 'arm.gif'}" in res.stderr and res.stdout == ""


class _Job:
    """What ``compile_status`` is given (``engine.Compilation``'s shape)."""

    title, seconds = "the closed loop of the twolink arm", 25.0
    times = {"loop-twolink": 24.0}

    def estimate_text(self):
        return "about 25 s: a first guess"

    def times_text(self):
        return "the closed loop of the twolink arm 24.0 s"


def test_compiling_is_announced_with_its_estimate_and_never_counted_as_stepping(
        clock, log, capsys, monkeypatch):
    """A count around a first compilation: the compile lines say what and how long it is
    expected to take (a first guess, here), and the count's time leaves the compilation
    out (said apart); with --debug the time of each part follows."""
    monkeypatch.setattr(cli_progress, "DEBUG", False)
    with cli_progress.progress(100, "ftnhc-ppc on paper", unit="steps", lines=None) as shown:
        shown.update(0)
        with cli_progress.compile_status(_Job()):
            clock.now += 25.0
        clock.now += 0.5                  # the stepping itself
        shown.update(100)
    out = lines(capsys)
    assert out[0] == ("manipctl: compiling the closed loop of the twolink arm (once, about "
                      "25 s: a first guess; later runs load it from the cache)")
    assert out[1] == "manipctl: compiled the closed loop of the twolink arm in 25.0 s"
    assert out[2] == ("manipctl: ftnhc-ppc on paper: 100/100 steps in 0.5 s (and 25.0 s "
                      "compiling before)")
    monkeypatch.setattr(cli_progress, "DEBUG", True)
    with cli_progress.compile_status(_Job()):
        clock.now += 24.0
    assert lines(capsys)[1].endswith("in 24.0 s (the closed loop of the twolink arm 24.0 s)")


def test_a_count_without_a_compilation_says_nothing_of_one(clock, log, capsys):
    with cli_progress.progress(10, "runs", lines=None) as shown:
        shown.update(0)
        clock.now += 2.0
        shown.update(10)
    assert lines(capsys) == ["manipctl: runs: 10/10 runs in 2.0 s"]
