"""MuJoCo cross-check of a URDF scenario: the same arm, an independent physics engine.

1. One-step accelerations: for states along the compiled run and random states inside the
   joint limits, q'' of the MuJoCo arm (``mj_forward``) against q'' = H^-1 (tau - C q' - G)
   of the compiled chain kernels, for the actual and the nominal arm (agreement to 1e-9).
2. Closed loop: the compiled loop (kernels/loop.py, chain kernels as the arm) against the
   plain-Python loop (``manipctl.pyloop``) with MuJoCo as the arm and Pinocchio as the
   controller's model. Integrators matched: classical RK4 on the same grid, every stage
   evaluated by each engine. Reported: max |q_mujoco - q_compiled| over the horizon.

Layer: ``manipctl.verification``, above ``pyloop``; imports ``plants.dynamics`` (q'' of the
compiled chain kernels), ``plants.mujoco_plant``, ``simulation``, ``verification.pyloop`` and
``errors``. Used by the ``crosscheck`` command.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..plants import dynamics, mujoco_plant
from ..simulation import prepare, simulate
from . import pyloop

ACCELERATION_TOLERANCE = 1e-9        # rad/s^2, relative to max(1, |q''|)
TRAJECTORY_TOLERANCE = 1e-9          # rad (observed ~1e-15: the loop contracts)


@dataclass(frozen=True)
class CrosscheckReport:
    scenario: str
    horizon: float
    steps: int
    dt: float
    acceleration_error: dict            # role -> max relative |q''_mj - q''_chain|
    states_checked: int
    max_position_difference: float      # rad, closed loop
    max_velocity_difference: float      # rad/s
    max_torque_difference: float        # N m, commanded tau_n
    wall_compiled: float
    wall_mujoco_loop: float
    status: str

    @property
    def passed(self) -> bool:
        return (max(self.acceleration_error.values()) <= ACCELERATION_TOLERANCE
                and self.max_position_difference <= TRAJECTORY_TOLERANCE)

    def as_dict(self) -> dict:
        return {
            "scenario": self.scenario, "horizon": self.horizon, "steps": self.steps,
            "dt": self.dt, "one_step_acceleration_error": self.acceleration_error,
            "one_step_states": self.states_checked,
            "one_step_tolerance": ACCELERATION_TOLERANCE,
            "max_position_difference": self.max_position_difference,
            "max_velocity_difference": self.max_velocity_difference,
            "max_torque_difference": self.max_torque_difference,
            "trajectory_tolerance": TRAJECTORY_TOLERANCE,
            "wall_compiled_s": self.wall_compiled, "wall_mujoco_loop_s": self.wall_mujoco_loop,
            "compiled_status": self.status, "passed": self.passed,
        }


def _states(plant, rng, count, along=None):
    lim = np.asarray(plant.position_limits)
    lo = np.maximum(lim[:, 0], -np.pi)
    hi = np.minimum(lim[:, 1], np.pi)
    vmax = np.asarray(plant.velocity_limits)
    emax = np.asarray(plant.effort_limits)
    for _ in range(count):
        yield rng.uniform(lo, hi), rng.uniform(-vmax, vmax), rng.uniform(-emax, emax)
    if along is not None:
        yield from along


def acceleration_errors(actual, nominal, along=None, count=50, seed=0,
                        arms=None) -> tuple[dict, int]:
    """Max over states of |q''_mujoco - q''_chain| / max(1, |q''_chain|_inf), per role
    (``arms``: the MuJoCo arms of the two plants, when already built)."""
    out = {}
    arms = arms or {}
    for role, plant in (("actual", actual), ("nominal", nominal)):
        arm = arms.get(role) or mujoco_plant.build(plant)
        rng = np.random.default_rng(seed)
        worst = 0.0
        checked = 0
        for q, v, tau in _states(plant, rng, count, along):
            ref = dynamics.forward_dynamics(plant, q, v, tau)
            got = arm.acceleration(q, v, tau)
            worst = max(worst, float(np.max(np.abs(got - ref)) / max(1.0, np.max(np.abs(ref)))))
            checked += 1
        out[role] = worst
    return out, checked


def crosscheck(scenario, horizon: float | None = None, states: int = 50) -> CrosscheckReport:
    """Compare the compiled Pinocchio-consistent loop with MuJoCo on ``scenario`` over
    ``horizon`` seconds (default: the scenario's)."""
    if scenario.plant.model != "urdf":
        raise ConfigError("plant.model: the MuJoCo cross-check needs a URDF arm (model = 'urdf')")
    if scenario.control.rate_hz is not None:
        raise ConfigError("control.rate_hz: the cross-check runs continuous control only")
    if isinstance(states, bool) or not isinstance(states, int) or states < 0:
        raise ConfigError(f"--states: must be an integer >= 0 (got {states!r})")
    if horizon is not None:
        from dataclasses import replace

        if not 0 < horizon <= scenario.sim.horizon:
            raise ConfigError(f"--horizon: must lie in (0, {scenario.sim.horizon:g}] s "
                              f"(got {horizon:g})")
        scenario = replace(scenario, sim=replace(scenario.sim, horizon=horizon))
    inputs = prepare(scenario)
    # MuJoCo and Pinocchio first: a missing extra or an arm MuJoCo cannot load fails
    # before any simulating
    arms = {"actual": mujoco_plant.build(inputs.actual),
            "nominal": mujoco_plant.build(inputs.nominal)}
    nominal = pyloop.PinocchioArm(inputs.nominal)
    compiled = simulate(scenario, record_every=1)
    rows = compiled.t.size
    pick = np.linspace(0, rows - 1, min(rows, 20)).astype(int)
    along = [(compiled.q[i], compiled.dq[i], compiled.tau[i]) for i in pick]
    acc, checked = acceleration_errors(inputs.actual, inputs.nominal, along, count=states,
                                       arms=arms)
    arm = arms["actual"]
    pyloop.run(inputs, arm, nominal, steps=2)            # compile the kernels it calls
    mj = pyloop.run(inputs, arm, nominal, steps=compiled.steps_done)
    k = min(rows, mj.t.size)
    return CrosscheckReport(
        scenario=scenario.name, horizon=scenario.sim.horizon, steps=compiled.steps_done,
        dt=compiled.dt, acceleration_error=acc, states_checked=checked,
        max_position_difference=float(np.max(np.abs(mj.q[:k] - compiled.q[:k]))),
        max_velocity_difference=float(np.max(np.abs(mj.dq[:k] - compiled.dq[:k]))),
        max_torque_difference=float(np.max(np.abs(mj.tau[:k] - compiled.tau[:k]))),
        wall_compiled=compiled.wall_time, wall_mujoco_loop=mj.wall_time,
        status=compiled.status)
