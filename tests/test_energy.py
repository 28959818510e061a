"""Energy balance of the closed loop on the Euler-Lagrange arm: the work done by the applied
torque equals the change of kinetic plus potential energy (no disturbance, no faults)."""

import numpy as np

import manipctl
from manipctl import plants
from manipctl.plants import dynamics
from manipctl.plants.kernels import twolink as ktwolink


def test_work_equals_energy_change(paper):
    s = manipctl.scenario.from_table({**paper.to_table(), "disturbance": [], "faults": {},
                                      "sim": {"horizon": 2.0, "dt": 1e-4}})
    s = s.with_overrides(["plant.model=lagrange"])
    r = manipctl.simulate(s)
    assert r.status == "ok"
    arm, _ = plants.build(s.plant)
    plant = arm.bundle()

    def energy(q, v):
        return 0.5 * v @ dynamics.mass_matrix(arm, q) @ v + ktwolink.potential_energy(plant, q)

    power = np.sum(r.tau * r.dq, axis=1)      # L = 1, tau_bar = 0, d = 0: applied = commanded
    work = np.trapezoid(power, r.t)
    change = energy(r.q[-1], r.dq[-1]) - energy(r.q[0], r.dq[0])
    assert abs(work - change) < 1e-6 * max(1.0, abs(change))
