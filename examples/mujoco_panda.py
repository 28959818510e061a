"""The letter's law on the Panda in a plain MuJoCo loop: mj_step at the model's timestep,
the law as a manipctl policy at 500 Hz (no disturbance here: MuJoCo's own damping only)."""

import mujoco
import numpy as np

import manipctl
from manipctl.simulation.mujoco import model

scenario = manipctl.load_scenario("panda", ["control.rate_hz=500", "ppf.rho_T=0.02",
                                            "disturbance=[]", "faults.effectiveness=[]",
                                            "faults.additive=[]"])
policy = manipctl.policy(scenario)
arm = model(scenario)          # the actual arm: its own integrator, damping
model, data = arm.model, arm.data
data.qpos[arm.qpos], data.qvel[arm.dof] = scenario.initial.q, scenario.initial.dq
every = round(policy.period / model.opt.timestep)
worst = np.zeros(7)
for k in range(round(scenario.sim.horizon / model.opt.timestep)):
    q, dq = data.qpos[arm.qpos], data.qvel[arm.dof]
    if k % every == 0:
        data.qfrc_applied[arm.dof] = policy(data.time, q, dq)
    if data.time >= 1.0:                   # T_s: the funnel is rho_T from here on
        worst = np.maximum(worst, np.abs(q - policy.reference(data.time)[0]))
    mujoco.mj_step(model, data)
print(f"max |x1| after T_s: {worst.max():.3g} rad (joint {worst.argmax() + 1}), rho_T = 0.02; "
      f"final eta {policy.state.max():.0f}")
