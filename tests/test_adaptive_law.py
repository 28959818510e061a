"""State blocks of their own size, the "regressor" need, and the adaptive Slotine-Li law
(examples/laws/slotine_li_adaptive.py) on the paper scenario.

The excitation of the convergence test is the paper's own reference, q_d = (sin 1.5 t,
1.5 cos t): two frequencies, enough for the two-link arm's four parameters (J1, J2, m1,
m2), started on the reference so that the estimate is driven by the model error alone."""

from __future__ import annotations

import dataclasses
import textwrap
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from click.testing import CliRunner

import manipctl
from manipctl import controllers, figures
from manipctl.cli import main
from manipctl.controllers import plugins
from manipctl.errors import ConfigError
from manipctl.lawkit import Controller, Gains, kernel
from manipctl.plants import access
from manipctl.plants.kinds import kind_of
from manipctl.scenario import load

LAW = Path(__file__).parent.parent / "examples" / "laws" / "slotine_li_adaptive.py"
#: the paper's arm started on its reference (q_d(0), q_d'(0))
ON_REFERENCE = ("initial.q=[0.0, 1.5]", "initial.dq=[1.5, 0.0]")
UNDISTURBED = ("disturbance=[]", "faults.effectiveness=[]", "faults.additive=[]")


@pytest.fixture(scope="module")
def slotine_li():
    (law,) = controllers.load_laws(LAW)
    return law


@dataclasses.dataclass(frozen=True)
class NoGains(Gains):
    pass


@kernel
def _zero(g, inp, s, out, work):
    for i in range(inp.q.size):
        out.tau[i] = 0.0


def _law(**kw):
    return Controller(name="blocks", law=_zero, gains=NoGains, title="x", **kw)


# ---------------------------------------------------------------------- the blocks
@pytest.mark.parametrize("block, rule", [
    (("theta_hat", 0), "size 0: a block holds at least one value"),
    (("theta_hat", -3), "size -3: a block holds at least one value"),
    (("theta_hat", 2.5), "size 2.5"),
    (("theta_hat", True), "size True"),
    (("theta_hat", "params"), "size 'params'"),
    ((3, 4), "state block (3, 4): a name, or (name, size)")])
def test_a_block_of_no_value_is_one_line_naming_the_law(block, rule):
    with pytest.raises(ConfigError) as err:
        _law(state=("eta", block))
    assert str(err.value).startswith("controller 'blocks': ") and rule in str(err.value)
    assert "\n" not in str(err.value)


def test_theta0_starts_a_parameters_block_only():
    with pytest.raises(ConfigError, match="'theta0' for a block of size 'parameters'"):
        _law(state=("eta",), initial_state=("theta0",))
    with pytest.raises(ConfigError, match="a name appears twice"):
        _law(state=("eta", ("eta", 2)))


def test_blocks_side_by_side():
    law = _law(state=("eta", ("z", 3), ("theta_hat", "parameters")),
               initial_state=(1.0, 2.0, "theta0"))
    assert law.state == ("eta", "z", "theta_hat")
    assert law.state_size(2, 4) == 2 + 3 + 4
    assert law.blocks(2, 4) == {"eta": slice(0, 2), "z": slice(2, 5),
                                "theta_hat": slice(5, 9)}
    assert law.parameters_of_width(2, 9) == 4
    s0 = law.state_at_start(2, 4, np.arange(4.0))
    assert np.array_equal(s0, [1, 1, 2, 2, 2, 0, 1, 2, 3])
    with pytest.raises(ConfigError, match="parameter count is needed"):
        law.state_size(2)


def test_a_zero_block_in_a_law_file_is_exit_2(tmp_path):
    path = tmp_path / "zero_block.py"
    path.write_text(textwrap.dedent('''
        from dataclasses import dataclass
        from manipctl.lawkit import Controller, Gains, kernel

        @dataclass(frozen=True)
        class G(Gains):
            pass

        @kernel
        def law(g, inp, s, out, work):
            for i in range(inp.q.size):
                out.tau[i] = 0.0

        LAW = Controller(name="zero-block", law=law, gains=G, title="x",
                         state=(("theta_hat", 0),))
    '''))
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["run", "paper", "--law", str(path), "--out", str(out)])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1, res.output
    assert "controller 'zero-block': state block 'theta_hat': size 0" in lines[0]
    assert not out.exists()


def test_a_regressor_on_a_kind_without_one_is_exit_2(tmp_path, monkeypatch):
    """Every shipped kind has a regressor: a kind of one's own without one (here the
    two-link kind with its regressor taken away) refuses the law in one line."""
    original = access.kind_of

    def bare(model):
        kind = original(model)
        return dataclasses.replace(kind, regressor=None, parameters=None,
                                   parameter_names=None)

    monkeypatch.setattr(access, "kind_of", bare)
    out = tmp_path / "never"
    res = CliRunner().invoke(main, ["run", "paper", "--law", str(LAW), "--out", str(out)])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2 and len(lines) == 1, res.output
    assert ("controller 'slotine-li': needs a regressor, and the plant kind 'twolink'"
            in lines[0])
    assert not out.exists()


def test_the_regressor_buffer_is_declared(tmp_path):
    """work.y is n x 0 for a law without needs=("regressor",): using it, or calling the
    regressor, without declaring it is one line naming the line and the need."""
    text = LAW.read_text().replace('needs=("regressor",), ', "")
    path = tmp_path / "undeclared.py"
    path.write_text(text.replace('name="slotine-li"', 'name="slotine-li-undeclared"'))
    with pytest.raises(ConfigError) as err:
        controllers.load_laws(path)
    line = text.splitlines().index(
        "    y = work.y                                           # n x p, filled by the "
        "regressor") + 1
    assert f"undeclared.py:{line}: the law 'slotine-li-undeclared' uses work.y" in str(err.value)
    assert "add needs=('regressor',)" in str(err.value)
    assert plugins.undeclared_needs(_law()) == []


# ---------------------------------------------------------------------- the law
def test_theta_hat_is_shown_everywhere(slotine_li):
    """theta_hat has the arm's parameter count (4), starts at the nominal theta0, and the
    result, its time series, its metrics, its figure and the policy show it so."""
    sc = load("paper", ["sim.horizon=0.5"])
    r = manipctl.simulate(sc, slotine_li)
    theta0 = access.nominal_parameters(sc.models()[1])
    block = r.state_blocks["theta_hat"]
    assert block.shape == (r.t.size, 4)
    assert np.array_equal(block[0], theta0) and not np.array_equal(block[-1], theta0)
    assert np.array_equal(r.state_blocks["theta_hat"], r.state)
    cols = r.to_pandas().columns
    assert {f"theta_hat_{j}" for j in range(1, 5)} <= set(cols)
    assert "theta_hat_5" not in cols
    # the time series' last row is the state at the horizon, the whole block
    last = r.to_pandas().iloc[-1]
    assert [last[f"theta_hat_{j}"] for j in range(1, 5)] == r.final_state[4:8].tolist()
    # the metrics' state at the end is that at the horizon too (the loop's final state),
    # not the last record row
    assert r.metrics["law_state_at_end"]["theta_hat"] == r.final_state[4:8].tolist()
    assert r.metrics["law_state_at_end"]["theta_hat"] != block[-1].tolist()
    fig = figures.law_series([r], "state", "theta_hat")
    shown = [ax for ax in fig.axes if ax.axison]
    assert [ax.get_ylabel().split(" ")[-1] for ax in shown] == ["(J1)", "(J2)", "(m1)", "(m2)"]
    plt.close(fig)
    pol = manipctl.policy(sc, slotine_li, rate_hz=1000.0)
    pol(0.0, sc.initial.q, sc.initial.dq)
    assert pol.state_blocks["theta_hat"].shape == (4,)
    assert np.array_equal(pol.state_blocks["theta_hat"], theta0)


def test_adaptation_lowers_the_error_after_ts(slotine_li):
    """The paper scenario (disturbance, faults, the mass error of Table I) started on its
    reference: the error after T_s with adaptation (gamma = 5) is below the same law's
    with the adaptation off (gamma = 0) on both joints."""
    sc = load("paper", list(ON_REFERENCE))
    on = manipctl.simulate(sc, slotine_li(gamma=5.0)).metrics["max_abs_error_after_Ts"]
    off = manipctl.simulate(sc, slotine_li(gamma=0.0)).metrics["max_abs_error_after_Ts"]
    assert all(a < 0.7 * b for a, b in zip(on, off, strict=True)), (on, off)


@pytest.mark.parametrize("form", ("lagrange", "printed"))
def test_theta_hat_converges_to_the_actual_arm(slotine_li, form):
    """Undisturbed, started on the reference: theta_hat goes from the nominal (J1, J2, m1,
    m2) = (5, 5, 0.4, 1.2) to within a tenth of its initial distance of the actual (5, 5,
    0.5, 1.5) in 10 s (measured: 0.016 of 0.32, both forms, gamma = 1)."""
    sc = load("paper", [*ON_REFERENCE, *UNDISTURBED, f"plant.model={form}"])
    actual, nominal = sc.models()
    theta = access.nominal_parameters(actual)
    r = manipctl.simulate(sc, slotine_li(gamma=1.0))
    start = np.linalg.norm(access.nominal_parameters(nominal) - theta)
    end = np.linalg.norm(r.state_blocks["theta_hat"][-1] - theta)
    assert end < 0.1 * start, (end, start)
    assert kind_of(actual).name == "twolink"


def test_adaptation_on_the_panda(slotine_li):
    """The Panda scenario (URDF via example-robot-data: payload, link-mass and inertia
    errors, disturbance, faults), theta_hat of 77 values (10 per body and 7 armatures):
    the error after T_s with adaptation is a fifth of the law's without, or less
    (measured: 0.0050 against 0.090 rad, the worst joint)."""
    sc = load("panda", [])
    on = manipctl.simulate(sc, slotine_li(gamma=5.0))
    off = manipctl.simulate(sc, slotine_li(gamma=0.0))
    assert on.state_blocks["theta_hat"].shape[1] == 77
    worst_on = max(on.metrics["max_abs_error_after_Ts"])
    worst_off = max(off.metrics["max_abs_error_after_Ts"])
    assert worst_on < 0.2 * worst_off, (worst_on, worst_off)
    fig = figures.law_series([on, off], "state", "theta_hat")     # too many for a panel each
    (ax,) = [ax for ax in fig.axes if ax.axison]
    assert "(77 values)" in ax.get_ylabel()
    plt.close(fig)


def test_a_regressor_law_runs_one_run_at_a_time(slotine_li, monkeypatch):
    """The batch engine's lanes have no regressor buffer: a study runs such a law run by
    run, and the line says why."""
    from manipctl.engine import engines
    from manipctl.simulation import batch, inputs_for

    sc = load("paper", [])
    assert not batch.batchable(inputs_for(sc, slotine_li))
    assert batch.batchable(inputs_for(sc, "ctc"))
    monkeypatch.setattr(engines.Engine, "needs_compiling", lambda self: False)
    lanes, line = batch.batch_choice(sc, [slotine_li], 10_000, 2)
    assert lanes is None and "'slotine-li' needs the regressor" in line


def test_a_parameters_block_without_the_regressor_runs_one_run_at_a_time(monkeypatch):
    """A state block as long as the arm's parameters, and no regressor need: the batch
    engine's lanes are sized by the joints, so such a law runs run by run (it once raised
    "the arm's parameter count is needed" inside the batch engine), and the line says why."""
    from manipctl.engine import engines
    from manipctl.simulation import batch, inputs_for

    law = _law(state=(("theta_hat", "parameters"),), initial_state=("theta0",))
    sc = load("paper", ["sim.horizon=0.05"])
    assert not batch.batchable(inputs_for(sc, law))
    monkeypatch.setattr(engines.Engine, "needs_compiling", lambda self: False)
    lanes, line = batch.batch_choice(sc, [law], 10_000, 2)
    assert lanes is None and "'blocks' has a state block as long as the arm's" in line
    (result,) = batch.simulate_many([sc], law, lanes=8)        # through simulate
    assert result.status == "ok" and result.state_blocks["theta_hat"].shape[1] == 4
