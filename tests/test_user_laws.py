"""Laws that live outside the package: a user's file (--law), an entry point, a Python
session; compiled or pure Python. They run wherever a built-in runs, and bad ones are one
line naming the file and the rule."""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl import controllers, engine
from manipctl.cli import main
from manipctl.controllers import plugins
from manipctl.errors import ConfigError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "laws"
CTC_USER = str(EXAMPLES / "ctc_user.py")
PD = str(EXAMPLES / "pd_gravity.py")
PD_PYTHON = str(EXAMPLES / "pd_gravity_python.py")

#: a file of several test laws: one engine for all of them (compiled once)
LAWS = textwrap.dedent('''
    from dataclasses import dataclass

    import numpy as np

    from manipctl.lawkit import Controller, Gains, computed_torque, kernel

    @dataclass(frozen=True)
    class Kp(Gains):
        kp: float = 16.0

    G = Kp.layout()

    @kernel
    def blows_up(g, inp, s, out, work):
        for i in range(inp.q.size):
            out.tau[i] = np.nan if inp.t > 0.25 and i == 1 else 0.0

    @kernel
    def integral(g, inp, s, out, work):
        """Computed torque plus an integral of the error: a state of its own, recorded."""
        r = work.v[0]
        for i in range(inp.q.size):
            e = inp.q[i] - inp.qd[i]
            out.ds[i] = e                                    # s = int e dt
            out.signals[0, i] = 10.0 * s[i]
            r[i] = (inp.ddqd[i] - 8.0 * (inp.dq[i] - inp.dqd[i]) - g[G.kp, 0] * e
                    - 10.0 * s[i])
        computed_torque(inp, r, out.tau)

    @kernel
    def clock(g, inp, s, out, work):              # s' = 1 from s(0) = 2: s(t) = 2 + t
        for i in range(inp.q.size):
            out.tau[i] = 0.0
            out.ds[i] = 1.0

    NAN = Controller(name="blows-up", law=blows_up, gains=Kp, title="NaN after 0.25 s")
    CLOCK = Controller(name="clock", law=clock, gains=Kp, title="a clock", state=("c",),
                       initial_state=(2.0,))
    INTEGRAL = Controller(name="ctc-integral", law=integral, gains=Kp, title="CTC + I",
                          state=("ei",), signals=("i_term",))
''')


@pytest.fixture(scope="module")
def law_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("laws") / "my_laws.py"
    path.write_text(LAWS)
    return path


def one_line(result, *needles):
    """The error is one line (besides a first compilation's progress lines, if any)."""
    lines = [ln for ln in result.output.splitlines()
             if ln.strip() and not ln.startswith(("manipctl: compil",))]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


def test_ctc_written_as_a_user_law_reproduces_the_builtin(paper):
    """examples/laws/ctc_user.py on the paper scenario (10 s) against the built-in ctc."""
    (law,) = controllers.load_laws(CTC_USER)
    mine = manipctl.simulate(paper, law)
    builtin = manipctl.simulate(paper, "ctc")
    assert mine.steps_done == builtin.steps_done == builtin.steps
    assert np.abs(mine.q - builtin.q).max() < 1e-12
    assert np.abs(mine.tau - builtin.tau).max() < 1e-9
    assert mine.metrics["status"] == builtin.metrics["status"]


def test_the_pure_python_twin_agrees_with_the_compiled_law(paper):
    """The interpreted loop (a law without @kernel) is the compiled loop's own source."""
    (compiled,) = controllers.load_laws(PD)
    (python,) = controllers.load_laws(PD_PYTHON)
    sc = paper.with_overrides(["sim.horizon=0.1"])
    a, b = manipctl.simulate(sc, compiled), manipctl.simulate(sc, python)
    assert (a.loop, b.loop) == ("compiled", "python")
    assert np.abs(a.q - b.q).max() < 1e-9 and a.t.size == b.t.size
    assert b.metrics["loop"] == "python"
    # needs=("gravity",): the law got the nominal G0(q) of the plant at the measured state
    from manipctl import plants
    from manipctl.plants import dynamics

    nominal = plants.build(sc.plant)[1]
    g = a.gains
    for k in range(0, a.t.size, 97):
        want = dynamics.gravity(nominal, a.q[k]) - g.kp * a.e[k] - g.kd * a.de[k]
        assert np.allclose(a.tau[k], want, rtol=1e-13, atol=1e-11)


def test_a_configured_law_and_its_own_state_and_signals(paper, law_file):
    """simulate(scenario, Law(kp=...)) with a state block and a recorded signal: the state
    is integrated (s = int e dt), recorded, and the signal is the law's own."""
    laws = {c.name: c for c in controllers.load_laws(str(law_file))}
    law = laws["ctc-integral"]
    sc = paper.with_overrides(["sim.horizon=0.5"])
    r = manipctl.simulate(sc, law(kp=25.0))
    assert r.gains.kp == 25.0 and r.controller == "ctc-integral"
    ei = r.state_blocks["ei"]
    integral = np.concatenate([[0.0], np.cumsum((r.e[:-1] + r.e[1:]) / 2 * np.diff(r.t)[:, None],
                                                axis=0)[:, 0]])
    assert np.abs(ei[:, 0] - integral).max() < 1e-6
    assert np.allclose(r.law_signals["i_term"], 10.0 * ei)
    assert {"ei_1", "i_term_2"} <= set(r.columns())
    other = manipctl.simulate(sc, law(kp=4.0))
    assert not np.allclose(other.q, r.q)
    with pytest.raises(ConfigError, match="controllers.ctc-integral.kq: unknown key"):
        law(kq=1.0)


def test_a_law_that_produces_nan_is_reported_as_diverged(paper, law_file):
    (nan,) = [c for c in controllers.load_laws(str(law_file)) if c.name == "blows-up"]
    r = manipctl.simulate(paper.with_overrides(["sim.horizon=1.0"]), nan)
    assert r.status == "diverged"
    assert 0.25 <= r.event["time"] < 0.26 and r.event["joint"] == 2
    assert r.metrics["status"] == "diverged" and np.all(np.isfinite(r.q))


def test_each_law_of_a_file_has_its_own_entry_and_shares_the_loop(law_file, paper):
    """Each law of a file compiles into an entry of its own, which the loop of the arm's
    kind calls (the same loop as the built-in laws'); a copy of the file elsewhere is the
    same module (content-addressed), an edited one another."""
    laws = controllers.load_laws(str(law_file))
    actual = paper.models()[0]
    entries = {engine.law_part(c).module.__name__ for c in laws}
    loops = {engine.for_controller(c, actual).module.__name__
             for c in [*laws, controllers.get("ctc")]}
    assert len(entries) == len(laws) and len(loops) == 1
    copy = law_file.parent / "copy" / "same.py"
    copy.parent.mkdir(exist_ok=True)
    copy.write_text(law_file.read_text())
    assert plugins.module_from_file(copy) is plugins.module_from_file(law_file)
    edited = law_file.parent / "edited.py"
    edited.write_text(law_file.read_text().replace("ctc-integral", "ctc-integral-2")
                      .replace("blows-up", "blows-up-2").replace('"clock"', '"clock-4"'))
    assert plugins.module_from_file(edited) is not plugins.module_from_file(law_file)


def test_a_picked_law_compiles_without_its_broken_neighbour(tmp_path, paper):
    path = tmp_path / "neighbours.py"
    path.write_text(LAWS.replace('"blows-up"', '"wip"').replace('"ctc-integral"', '"done"')
                    .replace('"clock"', '"clock-2"')
                    .replace("out.tau[i] = np.nan if inp.t > 0.25 and i == 1 else 0.0",
                             "out.tau[i] = inp.typo[i]"))
    (law,) = controllers.load_laws(f"{path}:INTEGRAL")
    r = manipctl.simulate(paper.with_overrides(["sim.horizon=0.05"]), law)
    assert r.horizon_reached


def test_a_state_starts_from_its_initial_value_and_is_held_between_samples(paper,
                                                                            law_file):
    """initial_state sets s(0); under sampled-data control the state advances by forward
    Euler at each sample and is held in between, like the command: the record shows
    s(t) = s(t_k) on [t_k, t_k+1)."""
    (law,) = [c for c in controllers.load_laws(str(law_file)) if c.name == "clock"]
    sc = paper.with_overrides(["sim.horizon=0.01", "disturbance=[]"])
    cont = manipctl.simulate(sc, law)
    assert np.allclose(cont.state_blocks["c"][:, 0], 2.0 + cont.t, atol=1e-12)
    sampled = manipctl.simulate(sc.with_overrides(["control.rate_hz=1000"]), law)
    held = 2.0 + np.floor(sampled.t / 1e-3 + 1e-9) * 1e-3
    assert np.allclose(sampled.state_blocks["c"][:, 0], held, atol=1e-12)
    assert sampled.state_blocks["c"][0, 0] == 2.0


def test_run_compare_controllers_and_tune_take_a_law_file(tmp_path):
    runner = CliRunner()
    out = tmp_path / "run"
    res = runner.invoke(main, ["run", "paper", "--law", CTC_USER, "--set", "sim.horizon=0.3",
                               "--no-figures", "--out", str(out)])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "metrics.json").read_text())
    assert list(doc["controllers"]) == ["ctc-user"]
    assert 'controller = "ctc-user"' in (out / "scenario.toml").read_text()
    res = runner.invoke(main, ["controllers", "--law", CTC_USER])
    assert res.exit_code == 0 and "ctc-user" in res.output and "ftnhc-ppc" not in res.output
    assert "kp=16.0" in res.output
    cmp = tmp_path / "cmp"
    res = runner.invoke(main, ["compare", "paper", "--law", CTC_USER, "-c", "ctc,ctc-user",
                               "--no-gamma", "--no-figures", "--set", "sim.horizon=0.3",
                               "--out", str(cmp)])
    assert res.exit_code == 0, res.output
    doc = json.loads((cmp / "metrics.json").read_text())
    assert set(doc["controllers"]) == {"ctc", "ctc-user"}
    assert "ctc-user" in (cmp / "report.md").read_text()
    res = runner.invoke(main, ["tune", "paper", "--law", CTC_USER, "-c", "ctc-user",
                               "--set", "sim.horizon=1.2", "--budget", "6"])
    assert res.exit_code == 0, res.output
    assert "[controllers.ctc-user]" in res.output


def test_a_study_runs_a_law_file_on_worker_processes(tmp_path):
    """The study ships the law's source to its workers (forkserver processes that never
    saw --law), and the store keeps it: the runs equal a serial study's."""
    from manipctl.studies import builders, study

    (law,) = controllers.load_laws(CTC_USER)
    spec = builders.montecarlo("paper", ["sim.horizon=1.2"], runs=4, seed=3,
                               controllers=["ctc-user"])
    assert spec.laws and "def ctc_user" in spec.laws[0]
    a, _ = study.run(spec, tmp_path / "pool", jobs=2, figures=False)
    b, _ = study.run(spec, tmp_path / "serial", jobs=1, figures=False)
    ra, rb = manipctl.load_study(a), manipctl.load_study(b)
    assert list(ra["status"]) == list(rb["status"]) and set(ra["controller"]) == {"ctc-user"}
    assert np.array_equal(ra["max_abs_error_after_Ts_1"], rb["max_abs_error_after_Ts_1"])
    assert ra["max_abs_error_after_Ts_1"].notna().all()


def test_an_installed_package_adds_laws_through_an_entry_point(tmp_path, monkeypatch):
    """A package declaring [manipctl.controllers] fancy = fancy_laws:PD: its law is known
    by name, runs (here a pure-Python one: nothing to compile), and a study's workers
    import it by themselves (nothing to ship)."""
    pkg = tmp_path / "site"
    (pkg / "fancy_laws").mkdir(parents=True)
    (pkg / "fancy_laws" / "__init__.py").write_text(
        Path(PD_PYTHON).read_text().replace('"pd-gravity-python"', '"pd-fancy"'))
    info = pkg / "fancy_laws-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fancy-laws\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[manipctl.controllers]\nfancy = fancy_laws:PD_GRAVITY_PYTHON\n")
    monkeypatch.syspath_prepend(str(pkg))
    monkeypatch.setattr(controllers.catalog, "_entry_points_loaded", False)
    monkeypatch.setattr(controllers.catalog, "_REGISTRY", dict(controllers.catalog._REGISTRY))
    fancy = controllers.get("pd-fancy")
    assert fancy.law.__module__ == "fancy_laws" and plugins.is_installed(fancy)
    r = manipctl.simulate(manipctl.load_scenario("paper", ["sim.horizon=0.02"]), "pd-fancy")
    assert r.horizon_reached and r.loop == "python"
    from manipctl.studies import builders

    assert builders.law_sources(["pd-fancy", "ctc"]) == ()


BAD = {
    "syntax": ("def law(:\n", "does not import: SyntaxError", "(line 1)"),
    "raises": ("import numpy\nraise RuntimeError('no robot here')\n",
               "does not import: RuntimeError: no robot here", "(line 2)"),
    "empty": ("X = 1\n", "defines no law"),
    "gains": (LAWS.replace("kp: float = 16.0", "kp: float = 16.0\n\n    def __post_init__(self):"
                           "\n        from manipctl.lawkit import require\n"
                           "        require(self.kp < 10, 'kp', 'must be < 10', self.kp)")
              .replace('"blows-up"', '"bad-gains"'),
              "its default gains fail their own validation", "kp: must be < 10"),
    "clash": (LAWS.replace('name="blows-up"', 'name="ctc"'), "'ctc' clashes with a built-in"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_law_file_is_one_line_naming_the_file(tmp_path, case):
    text, *needles = BAD[case]
    path = tmp_path / f"{case}.py"
    path.write_text(text)
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["run", "paper", "--law", str(path), "--out", str(out)])
    one_line(res, str(path), *needles)
    assert not out.exists()


@pytest.mark.parametrize("spec, needle", [
    ("no/such/law.py", "no such file"), ("README.md", "expected a Python file"),
    (f"{CTC_USER}:nope", "no such law in the file (it defines: ctc-user)")])
def test_a_missing_or_misnamed_law_is_one_line(tmp_path, spec, needle):
    res = CliRunner().invoke(main, ["run", "--law", spec, "--out", str(tmp_path / "x")])
    one_line(res, needle)


def test_several_laws_need_a_pick(tmp_path, law_file):
    res = CliRunner().invoke(main, ["run", "--law", str(law_file), "--out", str(tmp_path / "x")])
    one_line(res, "define 3 laws", "-c NAME")


def test_a_law_that_does_not_compile_names_its_file_and_line(tmp_path):
    """numba's typing error becomes one line: the user's file and line, the first line of
    the reason; --debug adds numba's full message."""
    path = tmp_path / "broken.py"
    path.write_text(LAWS.replace("out.tau[i] = np.nan if inp.t > 0.25 and i == 1 else 0.0",
                                 "out.tau[i] = inp.no_such_field[i]")
                    .replace('"blows-up"', '"broken"').replace('"ctc-integral"', '"ci-2"')
                    .replace('"clock"', '"clock-3"'))
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["run", "--law", f"{path}:NAN", "--out", str(out),
                                    "--set", "sim.horizon=0.01"])
    line = one_line(res, f"{path}:", "does not compile", "no_such_field")
    assert line.split(f"{path}:")[1].split(":")[0].isdigit()
    assert not out.exists()
    res = CliRunner().invoke(main, ["--debug", "run", "--law", f"{path}:NAN", "--out",
                                    str(out), "--set", "sim.horizon=0.01"])
    assert res.exit_code == 2 and "During: " in res.output


WRITES_UNDECLARED = LAWS.replace("out.tau[i] = np.nan if inp.t > 0.25 and i == 1 else 0.0",
                                 "out.tau[i] = 0.0\n        out.ds[i] = 1.0")
ALLOCATES = LAWS.replace("out.tau[i] = np.nan if inp.t > 0.25 and i == 1 else 0.0",
                         "out.tau[i] = (inp.q - inp.qd)[i]")


@pytest.mark.parametrize("text, needles", [
    (WRITES_UNDECLARED, ["fails on the initial state: IndexError",
                         "a state or a signal its Controller does not declare"]),
    (ALLOCATES, ["does not compile", "allocates"]),
])
def test_a_law_that_writes_out_of_bounds_or_allocates_is_one_line(tmp_path, text, needles):
    """numba checks no bounds: the law is tried once in Python first; an allocation is
    named (the compiled loop runs without reference counting)."""
    path = tmp_path / "bad_law.py"
    path.write_text(text.replace('"blows-up"', f'"bad-{len(needles[0])}"')
                    .replace('"ctc-integral"', f'"ci-{len(needles[0])}"')
                    .replace('"clock"', f'"clock-{len(needles[0])}"'))
    res = CliRunner().invoke(main, ["run", "--law", f"{path}:NAN", "--out",
                                    str(tmp_path / "never"), "--set", "sim.horizon=0.01"])
    line = one_line(res, f"{path}:", *needles)
    assert line.split(f"{path}:")[1].split(":")[0].isdigit()


def test_a_python_law_that_raises_is_one_line_with_its_time(tmp_path):
    path = tmp_path / "late.py"
    path.write_text(Path(PD_PYTHON).read_text().replace('"pd-gravity-python"', '"late"')
                    .replace("    out.tau[:] =", "    if inp.t > 0.002:\n"
                                                 "        raise RuntimeError('too late')\n"
                                                 "    out.tau[:] ="))
    res = CliRunner().invoke(main, ["run", "--law", str(path), "--set", "sim.horizon=0.01",
                                    "--out", str(tmp_path / "never")])
    line = one_line(res, f"{path}:", "the law 'late' raised at t = 0.002",
                    "RuntimeError: too late")
    assert re.search(r"late\.py:\d+: ", line)


@pytest.mark.parametrize("where, needle", [
    ("continuous", "raised in the step from t = 0.002 s"),
    ("sampled", "raised in the step from t = 0.003 s"),    # samples at 1 kHz: t = 0.003
])
def test_a_compiled_law_that_raises_is_one_line_naming_the_users_file_and_time(
        tmp_path, where, needle):
    """numba raises the law's exception out of the compiled loop: one line naming the
    user's file (not the cache's copy of it) and line, the step's time and the exception,
    exit status 2, nothing written; continuous control (the law at every RK4 stage) and
    sampled-data control (the law once per sample) alike."""
    path = tmp_path / f"late_{where}.py"
    path.write_text(Path(CTC_USER).read_text().replace('"ctc-user"', f'"late-{where}"')
                    .replace("    r = work.v[0]", "    if inp.t > 0.002:\n"
                                                  "        raise ValueError('too late')\n"
                                                  "    r = work.v[0]"))
    rate = ["--set", "control.rate_hz=1000"] if where == "sampled" else []
    res = CliRunner().invoke(main, ["run", "--law", str(path), "--set", "sim.horizon=0.01",
                                    *rate, "--out", str(tmp_path / "never")])
    line = one_line(res, f"{path}:", f"the law 'late-{where}' {needle}",
                    "ValueError: too late")
    assert re.search(rf"late_{where}\.py:\d+: ", line) and "manipctl_law_" not in line
    assert not (tmp_path / "never").exists()


def test_a_law_clashing_with_one_already_loaded_is_one_line(tmp_path):
    controllers.load_laws(CTC_USER)
    other = tmp_path / "other.py"
    other.write_text(Path(CTC_USER).read_text().replace("kp: PerJoint = 16.0",
                                                        "kp: PerJoint = 17.0"))
    with pytest.raises(ConfigError, match="'ctc-user' clashes with a controller already loaded"):
        controllers.load_laws(str(other))


def test_a_broken_entry_point_is_one_line(tmp_path, monkeypatch):
    pkg = tmp_path / "site"
    pkg.mkdir()
    (pkg / "broken_laws.py").write_text("raise ImportError('no such robot')\n")
    (pkg / "notalaw.py").write_text("X = 3\n")
    info = pkg / "broken-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken\nVersion: 1.0\n")
    monkeypatch.syspath_prepend(str(pkg))
    for value, needle in (("broken_laws:LAW", "does not import: ImportError: no such robot"),
                          ("notalaw:X", "expected a manipctl Controller (got int)")):
        (info / "entry_points.txt").write_text(f"[manipctl.controllers]\nb = {value}\n")
        monkeypatch.setattr(controllers.catalog, "_entry_points_loaded", False)
        monkeypatch.setattr(controllers.catalog, "_REGISTRY", dict(controllers.catalog._REGISTRY))
        with pytest.raises(ConfigError, match=re.escape(needle)):
            controllers.get("anything")


def test_run_takes_one_controller(tmp_path):
    res = CliRunner().invoke(main, ["run", "-c", "ctc,ftnhc", "--out", str(tmp_path / "x")])
    one_line(res, "run takes one controller", "compare runs several")


def test_a_diverged_run_ends_at_the_state_after_the_step_that_blew_up(paper, law_file):
    (nan,) = [c for c in controllers.load_laws(str(law_file)) if c.name == "blows-up"]
    r = manipctl.simulate(paper.with_overrides(["sim.horizon=1.0"]), nan)
    assert r.status == "diverged" and not np.all(np.isfinite(r.final_state))
    assert r.final_time == pytest.approx(r.event["time"] + r.dt, abs=1e-12)


def test_a_compiled_law_that_raises_in_a_policy_is_one_line_with_its_time(tmp_path, paper):
    """The policy's sample (a compiled call from Python) raising in the user's law: one
    ConfigError line naming the user's file and line and the call's time."""
    path = tmp_path / "late_policy.py"
    path.write_text(Path(CTC_USER).read_text().replace('"ctc-user"', '"late-policy"')
                    .replace("    r = work.v[0]", "    if inp.t > 0.002:\n"
                                                  "        raise ValueError('too late')\n"
                                                  "    r = work.v[0]"))
    (law,) = controllers.load_laws(str(path))
    p = manipctl.policy(paper, law, rate_hz=1000)
    q, dq = paper.initial.q, paper.initial.dq
    p(0.001, q, dq)
    with pytest.raises(ConfigError) as err:
        p(0.003, q, dq)
    text = str(err.value)
    assert "\n" not in text and f"{path}:" in text and "manipctl_law_" not in text
    assert "the law 'late-policy' raised at t = 0.003 s: ValueError: too late" in text
