"""The Panda under both engines, and what makes them differ (docs/mujoco.md).

    python docs/mujoco/engines.py        # writes docs/mujoco/panda_engines.png, prints tables

The letter's law on panda.toml at 500 Hz (ZOH) with rho_T = 0.02 rad, 10 s:

A  manipctl's compiled loop: RK4 at dt = 0.5 ms, no damping (the reference here);
D  the same at dt = 2 ms (MuJoCo's step);
B  MuJoCo as it compiles the URDF (plant.engine = "mujoco"): semi-implicit Euler at 2 ms,
   joint damping 0.003 N m s/rad, joint limits, signals held over each 2 ms step;
C  B without the damping;  E  B with MuJoCo's RK4;  F  E without the damping.

Each gap is max |q - q_A| over the common instants (every 2 ms). The same with the
sampled-data limit of panda.toml's own rho_T = 0.005 rad is printed after.
"""

from __future__ import annotations

import time
from pathlib import Path

import mujoco
import numpy as np

import manipctl
from manipctl import io, style
from manipctl.simulation.mujoco import MujocoPlant
from manipctl.simulation.policy import Policy
from manipctl.simulation.sampled import drive

HERE = Path(__file__).parent
RK4 = int(mujoco.mjtIntegrator.mjINT_RK4)


def no_damping(model):
    model.dof_damping[:] = 0.0


def rk4(model):
    model.opt.integrator = RK4


def in_mujoco(scenario, *edits):
    """The scenario on MuJoCo, its native model edited by ``edits`` first."""
    s = scenario.with_overrides(['plant.engine="mujoco"'])
    plant = MujocoPlant(s)
    for edit in edits:
        edit(plant.arm.model)
    start = time.perf_counter()
    drive(plant, Policy(s, inputs=plant.inputs))
    return plant.result("mujoco"), time.perf_counter() - start


def compiled(scenario, *overrides):
    start = time.perf_counter()
    r = manipctl.simulate(scenario.with_overrides(list(overrides)) if overrides else scenario)
    return r, time.perf_counter() - start


def gap(r, ref) -> np.ndarray:
    at = np.searchsorted(ref.t, r.t)
    return np.abs(r.q - ref.q[np.minimum(at, ref.t.size - 1)])


def table(runs: dict) -> str:
    ref = runs["A"][0]
    lines = ["| run | status | max \\|x1\\| after T_s (rad) | joint | peak \\|tau\\| (N m) | "
             "final eta | max \\|q - q_A\\| (rad) | wall (s) |",
             "|---|---|---|---|---|---|---|---|"]
    for key, (r, wall, label) in runs.items():
        m = r.metrics
        late = m["max_abs_error_after_Ts"]
        worst = int(np.argmax(late))
        event = f" at {r.event['time']:.3f} s, joint {r.event['joint']}" if r.event else ""
        lines.append(f"| {key}: {label} | {r.status}{event} | {late[worst]:.4g} | {worst + 1} "
                     f"| {max(m['max_abs_torque']):.3g} | {max(m['final_adaptive_gain']):.0f} "
                     f"| {gap(r, ref).max():.2g} | {wall:.2f} |")
    return "\n".join(lines)


def figure(runs: dict):
    import matplotlib.pyplot as plt

    a, b = runs["A"][0], runs["B"][0]
    with style.style():
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True)
        for joint, colour in ((3, "#0072B2"), (6, "#D55E00")):
            top.plot(a.t, a.e[:, joint], color=colour, label=f"joint {joint + 1}, compiled")
            top.plot(b.t, b.e[:, joint], color=colour, ls="--", lw=0.9,
                     label=f"joint {joint + 1}, MuJoCo")
        top.plot(a.t, a.rho[:, 0], color="black", lw=0.7, label="funnel ±rho")
        top.plot(a.t, -a.rho[:, 0], color="black", lw=0.7)
        top.set_ylim(-0.025, 0.042)
        top.set_ylabel("x1 = q - q_d (rad)")
        top.set_title("Panda, the letter's law at 500 Hz: compiled loop (RK4) and MuJoCo")
        top.legend(ncol=3, loc="upper right")
        for key, colour in (("B", "#0072B2"), ("C", "#009E73"), ("E", "#CC79A7"),
                            ("F", "#E69F00")):
            r, _, label = runs[key]
            bottom.semilogy(r.t[1:], gap(r, a).max(axis=1)[1:], color=colour, lw=0.8,
                            label=f"{key}: {label}")
        bottom.set_ylabel("max over joints |q - q_A| (rad)")
        bottom.set_xlabel("t (s)")
        bottom.set_ylim(1e-7, 1e-1)
        bottom.legend(loc="upper right", ncol=2)
        fig.tight_layout()
    return fig


def main() -> None:
    base = manipctl.load_scenario("panda", ["control.rate_hz=500", "ppf.rho_T=0.02"])
    runs = {"A": (*compiled(base), "compiled, RK4 0.5 ms"),
            "D": (*compiled(base, "sim.dt=0.002", "sim.record_every=1"),
                  "compiled, RK4 2 ms"),
            "B": (*in_mujoco(base), "MuJoCo as compiled (Euler 2 ms, damping)"),
            "C": (*in_mujoco(base, no_damping), "MuJoCo, Euler, no damping"),
            "E": (*in_mujoco(base, rk4), "MuJoCo, RK4, damping"),
            "F": (*in_mujoco(base, rk4, no_damping), "MuJoCo, RK4, no damping")}
    print(table(runs))
    io.write_figure(HERE / "panda_engines", figure(runs), dpi=150)
    tight = manipctl.load_scenario("panda", ["control.rate_hz=500"])
    print()
    print(table({"A": (*compiled(tight), "compiled, rho_T = 0.005"),
                 "B": (*in_mujoco(tight), "MuJoCo, rho_T = 0.005")}))


if __name__ == "__main__":
    main()
