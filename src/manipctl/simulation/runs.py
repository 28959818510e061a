"""``simulate``: one run of any law on any plant engine, prepared once and handed to its
driver: the compiled or interpreted loop (``simulation.loop.run``) or MuJoCo
(``simulation.mujoco``: MuJoCo itself is imported only when a scenario asks for it).

Layer: simulation (imports ``engine``, ``result``, ``scenario`` and the drivers beside it).
Used by ``simulation.convergence``, the facade and the layers above.
"""

from __future__ import annotations

from collections.abc import Callable

from .. import engine
from ..result import SimulationResult
from ..scenario import Scenario
from . import mujoco
from .inputs import KernelInputs, check_arguments, inputs_for
from .loop import run


def simulate(scenario: Scenario, controller=None, *, refine: int = 1,
             dt: float | None = None, record_every: int | None = None,
             progress: Callable[[float], None] | None = None, chunks: int = 40,
             on_compile: engine.OnCompile | None = None,
             inputs: KernelInputs | None = None) -> SimulationResult:
    """Simulate ``scenario`` with ``controller`` (default: the scenario's): a name, a
    ``Controller`` or a configured controller.

    ``refine`` divides every step (nested grids for convergence checks); ``record_every``
    defaults to the scenario's times ``refine`` so that refined runs record the same
    instants. ``progress`` receives the fraction done after each chunk of steps;
    ``on_compile`` is called with the engine around a first compilation (default: one line
    on stderr); ``inputs`` are the run's, when the caller prepared them already
    (``inputs_for`` of the same arguments). ``plant.engine = "mujoco"`` runs MuJoCo's own
    integrator instead (``simulation.mujoco``). A run too long or too big for this machine
    is refused before anything is allocated (``scenario.budget``); an argument of the wrong
    type is a TypeError, out of its range a ValueError.
    """
    check_arguments("simulate", scenario, refine=refine, dt=dt, record_every=record_every,
                    chunks=chunks, progress=progress)
    if inputs is not None and (controller is not None or refine != 1 or dt is not None
                               or record_every is not None):
        raise TypeError("simulate: inputs= were prepared with their own controller, refine, "
                        "dt and record_every: give those to inputs_for, not here")
    if scenario.plant.engine == "mujoco":
        return mujoco.simulate(scenario, controller, refine=refine, dt=dt,
                               record_every=record_every, progress=progress,
                               on_compile=on_compile, inputs=inputs)
    if inputs is None:
        inputs = inputs_for(scenario, controller, refine=refine, dt=dt,
                            record_every=record_every,
                            every_key="sim.record_every" if record_every is None
                            else "record_every")
    return run(scenario, inputs, progress=progress, chunks=chunks, on_compile=on_compile)
