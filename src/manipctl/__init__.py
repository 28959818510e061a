"""manipctl: robust trajectory-tracking control of robot manipulators.

    >>> import manipctl
    >>> scenario = manipctl.load_scenario("paper", ["plant.model=lagrange"])
    >>> result = manipctl.simulate(scenario)
    >>> result.metrics["max_abs_error_after_Ts"], result.to_pandas()
    >>> (law,) = manipctl.load_laws("examples/laws/ctc_user.py")
    >>> manipctl.simulate(scenario, law(kp=25.0))
    >>> tau = manipctl.policy(scenario, rate_hz=1000)(0.0, q, dq)   # the law in any loop
"""

from .controllers import Controller, load_laws, register
from .errors import ConfigError, ManipctlError, ModelError
from .output import load_run
from .result import SimulationResult
from .scenario import Scenario
from .scenario import load as load_scenario
from .simulation import convergence_check, simulate
from .simulation.policy import policy
from .studies.store import load_study

__version__ = "0.1.0"

__all__ = ["ConfigError", "Controller", "ManipctlError", "ModelError", "Scenario",
           "SimulationResult", "convergence_check", "load_laws", "load_run", "load_scenario",
           "load_study", "policy", "register", "simulate"]
