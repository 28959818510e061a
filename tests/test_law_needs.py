"""A law that reads a nominal term it does not declare (``needs``): refused when it is loaded,
in one line naming the file, the line and the entry to add; a read the check cannot see gets
NaN (the run diverges at once), never the zeros of a term the loop did not compute."""

from __future__ import annotations

import inspect
import textwrap
from dataclasses import dataclass

import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl import controllers
from manipctl.cli import main
from manipctl.controllers import plugins
from manipctl.errors import ConfigError
from manipctl.lawkit import Controller, Gains

pytestmark = pytest.mark.usefixtures("registry_as_it_was")


HEAD = textwrap.dedent('''
    from dataclasses import dataclass

    from manipctl.lawkit import Controller, Gains, kernel

    @dataclass(frozen=True)
    class NoGains(Gains):
        pass

''')

#: (body, declared needs, the field read, the line of the read, the needs to add)
CASES = {
    "helper": ('''
        def bias(inp, i):
            return inp.G0[i]

        @kernel
        def law(g, inp, s, out, work):
            for i in range(inp.q.size):
                out.tau[i] = bias(inp, i)
        ''', (), "G0", 3, ("gravity",)),
    "getattr": ('''
        @kernel
        def law(g, inp, s, out, work):
            c = inp.C0
            for i in range(inp.q.size):
                out.tau[i] = c[i, 0] + getattr(inp, "G0")[i]
        ''', ("coriolis",), "G0", 6, ("coriolis", "gravity")),
    "index": ('''
        def law(g, x, s, out, work):
            out.tau[:] = x[10] @ x.dq
        ''', ("gravity",), "C0", 3, ("gravity", "coriolis")),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_law_file_reading_an_undeclared_term_is_refused_when_loaded(tmp_path, case):
    body, needs, field, line, add = CASES[case]
    path = tmp_path / f"reads_{case}.py"
    text = HEAD + textwrap.dedent(body) + (
        f"\nLAW = Controller(name='reads-{case}', law=law, gains=NoGains, title='x', "
        f"needs={needs!r})\n")
    path.write_text(text)
    read_at = HEAD.count("\n") + line
    assert (field if case != "index" else "x[10]") in text.splitlines()[read_at - 1]
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["run", "paper", "--law", str(path), "--out", str(out),
                                    "--set", "sim.horizon=0.01"])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1, res.output
    assert lines[0] == (f"error: {path}:{read_at}: the law 'reads-{case}' reads inp.{field} "
                        f"without declaring it (the loop computes it only for a law that "
                        f"needs it): add needs={add!r} to its Controller")
    assert not out.exists()


@dataclass(frozen=True)
class _NoGains(Gains):
    pass


def _reads_c0(g, inp, s, out, work):
    out.tau[:] = inp.C0 @ inp.dq


def test_a_law_made_in_a_session_is_checked_too(paper):
    law = Controller(name="session-c0", law=_reads_c0, gains=_NoGains, title="x")
    with pytest.raises(ConfigError) as err:
        manipctl.simulate(paper.with_overrides(["sim.horizon=0.01"]), law)
    line = inspect.getsourcelines(_reads_c0)[1] + 1
    assert str(err.value).startswith(f"{__file__}:{line}: the law 'session-c0' reads inp.C0")
    assert "add needs=('coriolis',)" in str(err.value)
    declared = Controller(name="session-c0-ok", law=_reads_c0, gains=_NoGains, title="x",
                          needs=("coriolis",))
    r = manipctl.simulate(paper.with_overrides(["sim.horizon=0.01"]), declared)
    assert r.status == "ok"


def _reads_g0_unseen(g, inp, s, out, work):
    out.tau[:] = getattr(inp, "G" + "0")          # a name the check cannot read


def test_a_read_the_check_cannot_see_gets_nan_not_zeros(paper):
    """The run diverges at its first step instead of running with G0 = 0 (status ok)."""
    law = Controller(name="unseen-g0", law=_reads_g0_unseen, gains=_NoGains, title="x")
    assert plugins.undeclared_needs(law) == []
    r = manipctl.simulate(paper.with_overrides(["sim.horizon=0.01"]), law)
    assert r.status == "diverged" and r.event["time"] <= 1e-4 + 1e-12
    policy = manipctl.policy(paper, law)
    assert not np.all(np.isfinite(policy(0.0, np.zeros(2), np.zeros(2))))
    declared = Controller(name="unseen-g0-ok", law=_reads_g0_unseen, gains=_NoGains,
                          title="x", needs=("gravity",))
    assert manipctl.simulate(paper.with_overrides(["sim.horizon=0.01"]),
                             declared).status != "diverged"


def test_a_gain_named_g0_is_not_the_laws_input(tmp_path):
    """``G.G0`` with ``G`` the module's gains layout is a gain, not inp.G0; the same name
    bound to the input inside the law is."""
    text = HEAD.replace("    pass", "    G0: float = 3.0") + textwrap.dedent('''
        G = NoGains.layout()

        @kernel
        def law(g, inp, s, out, work):
            for i in range(inp.q.size):
                out.tau[i] = g[G.G0, 0] * (inp.qd[i] - inp.q[i])

        def shadowing(g, inp, s, out, work):
            G = inp
            out.tau[:] = G.G0

        LAW = Controller(name="gain-g0", law=law, gains=NoGains, title="x")
        SHADOW = Controller(name="gain-g0-shadow", law=shadowing, gains=NoGains, title="x")
    ''')
    path = tmp_path / "gain_g0.py"
    path.write_text(text)
    module = plugins.module_from_file(path)
    assert plugins.undeclared_needs(module.LAW) == []
    line = text.splitlines().index("    out.tau[:] = G.G0") + 1
    assert plugins.undeclared_needs(module.SHADOW) == [(line, "G0")]


def test_every_shipped_law_declares_what_it_reads():
    from pathlib import Path

    examples = Path(__file__).resolve().parents[1] / "examples" / "laws"
    laws = [*controllers.BUILTIN]
    for path in sorted(examples.glob("*.py")):
        laws += controllers.load_laws(str(path))
    for law in laws:
        assert plugins.undeclared_needs(law) == [], law.name
