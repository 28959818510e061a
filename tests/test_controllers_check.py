"""``manipctl controllers --law FILE --check``: one line a check (it loads, its needs, its
search space, a bounds-checked run, a finite command) and exit status 2 when one fails."""

from __future__ import annotations

import textwrap

import pytest
from click.testing import CliRunner

from manipctl.cli import main

pytestmark = pytest.mark.usefixtures("registry_as_it_was")

HEAD = textwrap.dedent('''
    from dataclasses import dataclass

    import numpy as np

    from manipctl.lawkit import Controller, Gains, Range, Space, kernel


    @dataclass(frozen=True)
    class PdGains(Gains):
        kp: float = 400.0
        kd: float = 40.0
''')

PD = HEAD + textwrap.dedent('''
    G = PdGains.layout()

    def {name}(g, inp, s, out, work):
        out.tau[:] = inp.G0 - g[G.kp, 0] * (inp.q - inp.qd) - g[G.kd, 0] * (inp.dq - inp.dqd)
        {extra}

    LAW = Controller(name="{name}", law={name}, gains=PdGains, needs={needs},
                     space=Space(ranges={{"kp": Range(1.0, 1e4, log=True),
                                          "kd": Range(1.0, 400.0, log=True)}}),
                     title="PD + G0")
''')

COMPILED = HEAD + textwrap.dedent('''
    @kernel
    def {name}(g, inp, s, out, work):
        n = inp.q.size
        for i in range(n):
            out.tau[i] = -400.0 * (inp.q[i] - inp.qd[i]) - 40.0 * (inp.dq[i] - inp.dqd[i])
        if inp.t > 0.05:
            out.tau[n] = 1.0

    LAW = Controller(name="{name}", law={name}, gains=PdGains, title="x")
''')


def check(tmp_path, text, name="law"):
    path = tmp_path / f"{name}.py"
    path.write_text(text)
    res = CliRunner().invoke(main, ["controllers", "--law", str(path), "--check",
                                    "--scenario", "paper"])
    return path, res.exit_code, [ln for ln in res.output.splitlines()
                                 if not ln.startswith("manipctl: compil")]


def test_a_good_law_passes_every_check(tmp_path):
    path, code, lines = check(tmp_path, PD.format(name="pd_ok", extra="",
                                                  needs='("gravity",)'))
    assert code == 0, lines
    assert lines == [
        f"{path}: load: ok (defines pd_ok)",
        "pd_ok: needs: ok (declares gravity, reads nothing else)",
        "pd_ok: search space: ok (2 gains searched, 0 fixed)",
        "pd_ok: run: ok (1 s of 'paper' (Python: numpy checks each index): status "
        "left_funnel)",
        "pd_ok: finite: ok (the command is finite throughout)",
    ]


def test_an_undeclared_read_fails_the_load_in_one_line(tmp_path):
    path, code, lines = check(tmp_path, PD.format(name="pd_needs", extra="", needs="()"))
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"{path}: load: FAILED: ") and "needs" in lines[0]


def test_a_nan_command_fails_the_finite_check(tmp_path):
    _, code, lines = check(tmp_path, PD.format(
        name="pd_nan", extra="out.tau[0] = np.nan if inp.t > 0.2 else out.tau[0]",
        needs='("gravity",)'))
    assert code == 2, lines
    assert lines[-1].startswith("pd_nan: finite: FAILED: "), lines
    assert "0.2" in lines[-1]


def test_a_raise_fails_the_run_naming_the_file(tmp_path):
    path, code, lines = check(tmp_path, PD.format(
        name="pd_raise", extra="1 / 0 if inp.t > 0.1 else None", needs='("gravity",)'))
    assert code == 2, lines
    assert lines[-1].startswith(f"pd_raise: run: FAILED: {path}:"), lines
    assert "ZeroDivisionError" in lines[-1]


def test_a_compiled_law_s_bad_index_fails_the_bounds_checked_run(tmp_path):
    path, code, lines = check(tmp_path, COMPILED.format(name="oob_check"))
    assert code == 2, lines
    assert "oob_check: search space: ok (none declared" in "\n".join(lines)
    assert lines[-1].startswith(f"oob_check: run: FAILED: {path}:"), lines
    assert "indexes out of bounds in the step from t = 0.05" in lines[-1]
    assert "out.tau[n] = 1.0" in lines[-1]


def test_check_needs_a_law_file():
    res = CliRunner().invoke(main, ["controllers", "--check"])
    assert res.exit_code == 2 and res.output.startswith("error: --check: give the law file")
