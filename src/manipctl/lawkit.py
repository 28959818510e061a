"""Everything a control law needs, for laws written outside manipctl.

A law is one Python file (``manipctl run paper --law my_law.py``)::

    from dataclasses import dataclass
    from manipctl.lawkit import Controller, Gains, PerJoint, computed_torque, errors, \\
        kernel, positive, require

    @dataclass(frozen=True)
    class PdGains(Gains):
        kp: PerJoint = 100.0
        kd: PerJoint = 20.0

        def __post_init__(self):
            require(positive(self.kp), "kp", "must be > 0", self.kp)

    G = PdGains.layout()                # the row of each gain in the packed array

    @kernel
    def pd_gravity(g, inp, s, out, work):
        for i in range(inp.q.size):
            out.tau[i] = (inp.G0[i] - g[G.kp, i] * (inp.q[i] - inp.qd[i])
                          - g[G.kd, i] * (inp.dq[i] - inp.dqd[i]))

    PD = Controller(name="pd-gravity", law=pd_gravity, gains=PdGains,
                    title="PD with gravity compensation", needs=("gravity",))

The protocol ``law(g, inp, s, out, work)``:

g      the gains, float64 (n_fields x n): ``g[G.field, i]`` is the field's value on joint i
inp    a ``LawInput`` (``manipctl.kernels.bundles``): t, q, dq, qd, dqd, ddqd, rho, drho,
       H0, b0 (= C0 q' + G0), C0, G0 when the controller ``needs`` them, and model (the
       nominal plant, for the functions below)
s      the law's own state (``Controller.state`` blocks, of n values or of their own
       size; read only)
out    a ``LawOutput``: write tau (n), ds (the time derivative of s) and signals (k x n,
       the ``Controller.signals`` it records)
work   a ``Scratch``: v (``Controller.scratch`` x n), m (n x n), and y (n x p, for a law
       that ``needs`` "regressor"), free for the law

The law must allocate nothing (numba compiles it into the RK4 stage, without reference
counting: write into ``out`` and ``work`` element by element), and must write all of
``out.tau``, ``out.ds`` and ``out.signals`` at every call (the buffers are reused). Under
sampled-data control it is called once per sample on the measured state and its state
advances by forward Euler over the sample period. A plain Python function with the same
signature (numpy arrays in, no ``@kernel``) runs too, in the interpreted loop: for
prototyping, about 4000 times slower (2 ms per RK4 step on the two-link arm).

Building blocks: ``power(x, p)`` (x^p, x >= 0), ``sig(x, p)`` (|x|^p sgn x), ``sat``,
``switch`` (sgn, boundary layer or arctan), ``errors(inp, x1, x2)``,
``computed_torque(inp, r, tau)`` (tau = H0 r + C0 q' + G0); the funnel itself is
``inp.rho`` and ``inp.drho``.

The nominal model at any state (``plants.access``; every plant kind, into the caller's
arrays): ``mass_matrix_at(inp.model, q, out)`` (H0), ``coriolis_at(inp.model, q, dq, out)``
(C0), ``gravity_at(inp.model, q, out)`` (G0), ``velocity_terms_at(inp.model, q, dq, v, out,
work.m)`` (C0(q, q') v + G0(q)), ``regressor(inp.model, q, dq, v, a, work.y)`` (Y, n x p,
with Y theta0 = H0 a + C0(q, q') v + G0) and ``theta0(inp.model, out)`` (theta0, p).

``kernel`` is the decorator of the package's own laws and building blocks
(``manipctl.kernels.jit.kernel``): inlined into the loop's RK4 stage, numpy's error model (a
division by zero gives inf or NaN, which the loop reports as divergence, instead of raising
inside compiled code); a law outside the package is not cached on its own (its engine is).

Imports: ``config``, ``controllers.base``, ``controllers.space``, ``plants.access`` and
``kernels`` only (this module is a facade: it defines nothing). Used by law files
(``examples/laws``, a user's ``--law FILE.py``).
"""

from .config import Invalid, require
from .controllers.base import Configured, Controller, Gains, PerJoint, nonnegative, positive
from .controllers.space import Range, Ratio, Space
from .kernels.blocks import computed_torque, errors, power, sat, sig, switch
from .kernels.bundles import LawInput, LawOutput, Scratch
from .kernels.jit import kernel
from .plants.access import coriolis_matrix as coriolis_at
from .plants.access import gravity as gravity_at
from .plants.access import mass_matrix as mass_matrix_at
from .plants.access import parameters as theta0
from .plants.access import regressor
from .plants.access import velocity_terms as velocity_terms_at

__all__ = ["Configured", "Controller", "Gains", "Invalid", "LawInput", "LawOutput",
           "PerJoint", "Range", "Ratio", "Scratch", "Space", "computed_torque", "coriolis_at",
           "errors", "gravity_at", "kernel", "mass_matrix_at", "nonnegative", "positive",
           "power", "regressor", "require", "sat", "sig", "switch", "theta0",
           "velocity_terms_at"]
