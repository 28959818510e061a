"""The simulation drivers: one closed loop from a scenario to its result, in every form.

- ``inputs``: a scenario and a law turned, once per run, into the loop's arrays (``prepare``)
- ``loop``: the compiled loop of the law's engine, or its source interpreted for a Python
  law (``run``), and the result of a run (``result_of``)
- ``bounds``: a user's compiled law's first run, bounds-checked (its own entry compiled with
  numba's bounds checks)
- ``interrupt``: Ctrl-C while a compiled loop runs (a law that loops for ever included)
- ``runs``: ``simulate``, the dispatch to the loop or to MuJoCo
- ``convergence``: the step-halving check
- ``policy``: the law as a stateful ``tau = policy(t, q, dq)`` for loops manipctl does not own
- ``sampled``: plants stepped between the samples of a policy (or an agent)
- ``mujoco``: MuJoCo as the plant, in its own integrator (the ``mujoco`` extra)
- ``batch``: many runs of one shape in lock-step (``simulate_many``)
- ``cuda``: many runs as CUDA threads, one per run (``cuda.simulate_many_cuda``, the ``gpu``
  extra; imported by its users, not re-exported: numba-cuda is optional)

This facade re-exports what the layers above use; the submodules import each other, never
this facade.

Layer: simulation, above the results (imports ``engine``, ``result``, ``scenario``,
``controllers``, ``plants``, the foundation modules and ``kernels``). Used by ``studies``,
``verification``, ``envs``, ``paper``, ``cli`` and the package's facade.
"""

from ..scenario.budget import MAX_STEPS, Budget, available_memory, check_budget, grid_steps
from .batch import compile_all, simulate_many
from .convergence import ConvergenceReport, convergence_check
from .inputs import KernelInputs, check_arguments, inputs_for, prepare, time_grid
from .loop import STATUS, law_arguments, python_loop, result_of, run
from .policy import LeftFunnel, Policy
from .runs import simulate

__all__ = ["MAX_STEPS", "STATUS", "Budget", "ConvergenceReport", "KernelInputs", "LeftFunnel",
           "Policy", "available_memory", "check_arguments", "check_budget", "compile_all",
           "convergence_check", "grid_steps", "inputs_for", "law_arguments",
           "prepare", "python_loop", "result_of", "run", "simulate", "simulate_many",
           "time_grid"]
