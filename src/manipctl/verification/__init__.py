"""Independent implementations that the compiled closed loop is checked against.

reference   the two-link closed loop written again in plain numpy (no numba)
pyloop      a plain Python RK4 loop over any plant and controller (Pinocchio or MuJoCo plant)
crosscheck  the compiled chain plant against MuJoCo: one-step accelerations and trajectories

Layer: ``manipctl.verification``, beside ``studies`` and ``envs`` (independent of both), above
the simulation layer. Used by the ``crosscheck`` command, the tests and the benchmarks; nothing
else of manipctl imports it.
"""
