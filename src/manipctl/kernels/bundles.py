"""The named bundles that the compiled kernels take.

Each bundle is a ``namedtuple`` of arrays (and a few scalars), which numba compiles as a
struct: a kernel receives a handful of named things instead of dozens of positional
arrays, and ``bundle.field`` costs nothing at run time. The caller (``manipctl.simulation``)
allocates every array once; the kernels allocate nothing.

The plant and the law protocol
------------------------------
``Plant``      header (int64: kind, n, kind-specific), params (float64), ws (float64 2-D
               workspace, owned by one parameter vector)
``LawInput``   what the closed loop hands a control law at one evaluation (see below)
``LawOutput``  what the law writes: tau (n), ds (the time derivative of its state, m) and
               signals (k x n, the per-joint signals it records, e.g. the letter's xi)
``Scratch``    free work arrays for the law: v (rows x n), m (n x n) and y (n x p, the
               regressor's: p the arm's parameter count for a law that ``needs``
               "regressor", else n x 0)

``LawInput`` fields, each per joint (length n) unless stated:
    t              time (s, a scalar)
    q, dq          the measured joint positions and velocities
    qd, dqd, ddqd  the reference q_d, q_d' and q_d''
    rho, drho      the funnel rho(t) and its time derivative rho'(t)
    H0             the nominal inertia H0(q) (n x n)
    b0             the nominal C0(q, q') q' + G0(q)
    C0             the nominal Coriolis matrix C0(q, q') (n x n): filled only for a law that
                   declares it needs it (``Controller.needs``), else left as it was
    G0             the nominal gravity G0(q): the same
    model          the nominal plant itself (a ``Plant``), for the dynamics and the
                   regressor at a state of the law's choice (``manipctl.lawkit``:
                   ``model_mass_matrix(inp.model, q, out)``, ``regressor(...)``, ...)

The closed loop
---------------
``Law``        the law a run uses: kind (its position in the engine's list), gains
               (float64 n_fields x n, the gains dataclass packed row by row), uses_funnel
               (bool: the law is undefined outside the funnel, the run stops there),
               needs (int bits: NEEDS_CORIOLIS, NEEDS_GRAVITY, NEEDS_REGRESSOR)
``Signals``    the signal tables of the reference, the disturbance, the effectiveness L(t)
               and the additive fault, and the funnel table (``signals``, ``funnel``)
``Schedule``   the step grid, its per-step flags, the sampled-data settings
``Carry``      everything a run carries from one call to the next (chunked runs)
``Record``     the record array and how often a step is recorded; the current step's row
               (built at every step), the run's metric accumulator and its constants
               (``online``: the metrics count every step, whatever the record keeps)
"""

from collections import namedtuple

Plant = namedtuple("Plant", ["header", "params", "ws"])
Plants = namedtuple("Plants", ["actual", "nominal"])

LawInput = namedtuple("LawInput", ["t", "q", "dq", "qd", "dqd", "ddqd", "rho", "drho",
                                   "H0", "b0", "C0", "G0", "model"])
LawOutput = namedtuple("LawOutput", ["tau", "ds", "signals"])
Scratch = namedtuple("Scratch", ["v", "m", "y"])

Law = namedtuple("Law", ["kind", "gains", "uses_funnel", "needs"])
Signals = namedtuple("Signals", ["reference", "disturbance", "effectiveness", "additive",
                                 "funnel"])
Schedule = namedtuple("Schedule", ["t", "flags", "sample_period", "noise", "quantization",
                                   "delay", "tau_limit"])
Carry = namedtuple("Carry", ["y", "held", "counters", "fcarry"])
Record = namedtuple("Record", ["rows", "every", "row", "metrics", "constants"])

# Controller.needs bits: nominal terms beyond H0 and b0 that the loop computes for a law
NEEDS_CORIOLIS = 1
NEEDS_GRAVITY = 2
#: the regressor: the loop computes nothing, it sizes the law's ``work.y`` (n x p) and
#: refuses a plant kind without one
NEEDS_REGRESSOR = 4
NEEDS = {"coriolis": NEEDS_CORIOLIS, "gravity": NEEDS_GRAVITY, "regressor": NEEDS_REGRESSOR}
