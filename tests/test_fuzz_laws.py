"""Property: a user's law file, whatever it does (writes out of bounds, reads an input it did
not declare, produces NaN or inf, raises), ends in a run with a status or in one ConfigError
line, never another exception, a crash or a silent wrong result; and a policy, whatever it
is handed (shapes, dtypes, NaN, inf), returns a finite command of the joints' shape or
raises ValueError (one line naming the argument) or LeftFunnel.

The laws are generated from fragments: plain Python laws (run interpreted, milliseconds a
run) in the random profile, and a few compiled ones (each a compilation of seconds, cached)
as fixed examples. ``make test`` runs the derandomized profile; ``make fuzz`` a long random
one (MANIPCTL_FUZZ_EXAMPLES)."""

from __future__ import annotations

import hashlib
import os
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import manipctl
from manipctl import controllers
from manipctl.errors import ConfigError
from manipctl.scenario import load
from manipctl.simulation.policy import LeftFunnel

pytestmark = pytest.mark.usefixtures("registry_as_it_was")


EXAMPLES = int(os.environ.get("MANIPCTL_FUZZ_EXAMPLES", "40"))
LONG = "MANIPCTL_FUZZ_EXAMPLES" in os.environ
SCENARIO = load("paper", ["sim.horizon=0.01", "sim.dt=1e-3"])
N = 2

INDEX = ("0", "i", "n - 1", "n", "n + 1", "-1", "1000000")
VALUE = ("0.0", "1.0", "np.nan", "np.inf", "-np.inf", "1e300", "inp.q[i] - inp.qd[i]")
#: (fragment, what it does): writes, reads, raises
FRAGMENTS = (
    *((f"out.tau[{i}] = {v}", "write") for i in INDEX for v in VALUE[:4]),
    *((f"out.ds[{i}] = 1.0", "write") for i in INDEX[:5]),
    *((f"out.signals[{r}, {i}] = 0.5", "write") for r in ("0", "1") for i in ("0", "n")),
    *((f"work.v[{r}, {i}] = 2.0", "write") for r in ("0", "8") for i in ("0", "n")),
    ("out.tau[i] = inp.G0[i]", "gravity"), ("out.tau[i] = inp.C0[i, 0]", "coriolis"),
    ("out.tau[i] = inp.H0[i, i] * (inp.qd[i] - inp.q[i])", "read"),
    ("out.tau[i] = inp.b0[i] + inp.rho[i] * inp.drho[i]", "read"),
    ('raise ValueError("the law gave up")', "raise"), ("out.tau[i] = 1.0 / 0.0", "raise"),
    ("out.tau[i] = s[0] * 2.0", "read"),
)


def law_source(fragments, when, needs, state, signals, compiled, name) -> str:
    body = "\n".join(f"            {f}" for f, _ in fragments)
    return textwrap.dedent(f'''
        from dataclasses import dataclass

        import numpy as np

        from manipctl.lawkit import Controller, Gains, kernel


        @dataclass(frozen=True)
        class NoGains(Gains):
            pass


        {"@kernel" if compiled else ""}
        def law(g, inp, s, out, work):
            n = inp.q.size
            for i in range(n):
                out.tau[i] = -50.0 * (inp.q[i] - inp.qd[i]) - 10.0 * (inp.dq[i] - inp.dqd[i])
            for i in range(len(s)):
                out.ds[i] = 0.0
            for r in range(out.signals.shape[0]):
                for i in range(n):
                    out.signals[r, i] = 0.0
            if inp.t > {when}:
                for i in range(n):
        {textwrap.indent(body, "    ")}


        LAW = Controller(name="{name}", law=law, gains=NoGains, title="fuzzed",
                         needs={needs!r}, state={state!r}, signals={signals!r})
    ''')


@st.composite
def laws(draw):
    fragments = draw(st.lists(st.sampled_from(FRAGMENTS), min_size=1, max_size=3))
    return (tuple(fragments), draw(st.sampled_from(("-1.0", "0.0", "0.004"))),
            draw(st.sampled_from(((), ("gravity",), ("coriolis",), ("coriolis", "gravity")))),
            draw(st.sampled_from(((), ("a",)))), draw(st.sampled_from(((), ("e",)))))


def check_law(tmp_path_factory, spec, compiled):
    fragments, when, needs, state, signals = spec
    # named by what it is: the same law is the same file (compiled once, then cached)
    name = "fuzzed-" + hashlib.sha256(repr((spec, compiled)).encode()).hexdigest()[:12]
    path = tmp_path_factory.mktemp("law") / "fuzzed.py"
    path.write_text(law_source(fragments, when, needs, state, signals, compiled, name))
    try:
        (law,) = controllers.load_laws(str(path))
        result = manipctl.simulate(SCENARIO, law)
    except ConfigError as err:
        line = str(err)
        assert "\n" not in line and line, line
        assert str(path) in line or "fuzzed" in line, line
        return "refused", line
    undeclared = {kind for _, kind in fragments if kind in ("gravity", "coriolis")
                  and kind not in needs}
    assert not undeclared, f"read {undeclared} without declaring it, and ran"
    assert result.status in ("ok", "diverged", "left_funnel")
    assert np.all(np.isfinite(result.q)), "a recorded state that is not finite"
    return result.status, None


@settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=not LONG,
          print_blob=True, suppress_health_check=[HealthCheck.too_slow,
                                                  HealthCheck.function_scoped_fixture])
@given(laws())
def test_a_generated_python_law_runs_or_is_one_line(tmp_path_factory, spec):
    check_law(tmp_path_factory, spec, compiled=False)


#: compiled laws (each compiled once, then cached): a far write, a late write one past the
#: end, a NaN, an undeclared read, a raise
COMPILED = [
    (((("out.ds[1000000] = 1.0", "write"),), "0.004", (), (), ()), "refused"),
    (((("out.tau[n] = 1.0", "write"),), "0.004", (), (), ()), "refused"),
    (((("out.signals[1, 0] = 0.5", "write"),), "0.004", (), (), ("e",)), "refused"),
    (((("out.tau[i] = np.nan", "write"),), "0.004", (), ("a",), ()), "diverged"),
    (((("out.tau[i] = inp.G0[i]", "gravity"),), "0.0", ("coriolis",), (), ()), "refused"),
    (((('raise ValueError("the law gave up")', "raise"),), "0.004", (), (), ()), "refused"),
]


@pytest.mark.parametrize("spec, outcome", COMPILED)
def test_a_generated_compiled_law_runs_or_is_one_line(tmp_path_factory, spec, outcome):
    assert check_law(tmp_path_factory, spec, compiled=True)[0] == outcome


# ---------------------------------------------------------------------- the policy
ARRAYS = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=0,
             max_size=4),
    st.lists(st.floats(-3.0, 3.0), min_size=N, max_size=N),
    st.lists(st.integers(-3, 3), min_size=N, max_size=N),
    st.lists(st.booleans(), min_size=N, max_size=N),
    st.lists(st.text(max_size=3), min_size=N, max_size=N),
    st.lists(st.complex_numbers(max_magnitude=3.0), min_size=N, max_size=N),
    st.builds(lambda v, d: np.asarray(v, dtype=d),
              st.lists(st.floats(-3.0, 3.0, width=32), min_size=N, max_size=N),
              st.sampled_from([np.float32, np.float64, np.int16, np.complex64])),
    st.builds(lambda v: np.asarray(v).reshape(N, 1),
              st.lists(st.floats(-3.0, 3.0), min_size=N, max_size=N)),
    st.none(), st.text(max_size=3), st.floats(),
)
TIMES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5),
                  st.booleans(), st.text(max_size=3), st.none(),
                  st.builds(np.float32, st.floats(0.0, 1.0, width=32)))
POLICIES = {}


def a_policy(name):
    if name not in POLICIES:
        POLICIES[name] = manipctl.policy(load("paper"), name, rate_hz=1000)
    return POLICIES[name]


def _real_of_shape(x) -> bool:
    try:
        a = np.asarray(x)
    except (TypeError, ValueError):
        return False
    return a.shape == (N,) and a.dtype.kind in "iuf" and bool(np.all(np.isfinite(a)))


@settings(max_examples=EXAMPLES * 5, deadline=None, database=None, derandomize=not LONG,
          print_blob=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(("ctc", "ftnhc-ppc")), TIMES, ARRAYS, ARRAYS)
def test_a_policy_returns_a_finite_command_or_raises_one_line(name, t, q, dq):
    policy = a_policy(name)
    before = policy.state
    try:
        tau = policy(t, q, dq)
    except LeftFunnel:
        assert name == "ftnhc-ppc"
        np.testing.assert_array_equal(policy.state, before)
        return
    except ValueError as err:
        line = str(err)
        assert "\n" not in line and line.split(":")[0] in ("t", "q", "dq"), line
        np.testing.assert_array_equal(policy.state, before)
        return
    finite_t = (not isinstance(t, bool | str) and t is not None
                and np.isfinite(np.asarray(t, dtype=float)))
    assert finite_t and _real_of_shape(q) and _real_of_shape(dq), "took a bad argument"
    assert tau.shape == (N,) and tau.dtype == np.float64
    if max(np.abs(np.asarray(q, float)).max(), np.abs(np.asarray(dq, float)).max(),
           abs(float(t))) < 1e6:                   # (an arm state of 1e300 may overflow)
        assert np.all(np.isfinite(tau)), tau
