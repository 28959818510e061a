"""The two-link arm of Section IV (Feng, Yu and Man's benchmark), eq. (26).

Parameter vector: r1, r2, J1, J2, m1, m2, g.  Point masses at the link tips, rotor
inertias on the joints, q1 measured from the horizontal in a vertical plane. Header:
[kind, 2, form], form PRINTED or LAGRANGE.

``printed`` is eq. (26) exactly as the letter prints it. It is not an Euler-Lagrange model:
h12 lacks m2 r2^2, the velocity terms are not C(q, q') q' of any Christoffel-consistent C,
and g1 uses cos(q2), so G is not the gradient of a potential (docs/reading/letter.md, section 5).
``lagrange`` is the Euler-Lagrange consistent arm with the same parameters.

The kernels and the ``KIND`` record of the plant kind "twolink" (its builder, with Table I,
is ``plants.twolink``). Imports ``manipctl.kernels.jit`` and the protocol only; used by
``plants.twolink``, ``plants.kinds`` and the tests of the arm.
"""

import numpy as np

from ...kernels.jit import kernel
from .kind import PlantKind

R1, R2, J1, J2, M1, M2, GRAVITY = range(7)
H_FORM = 2                   # header column of the form
PRINTED, LAGRANGE = 0, 1


@kernel
def _trig(q):
    """cos q1, cos q2, sin q2, cos(q1 + q2): all that the model needs of q."""
    s1, c1 = np.sin(q[0]), np.cos(q[0])
    s2, c2 = np.sin(q[1]), np.cos(q[1])
    return c1, c2, s2, c1 * c2 - s1 * s2


@kernel
def _mass(p, printed, c2, out):
    r1, r2, m2 = p[R1], p[R2], p[M2]
    m2r1r2 = m2 * r1 * r2
    m2r2r2 = m2 * r2 * r2
    out[0, 0] = (p[M1] + m2) * r1 * r1 + m2r2r2 + 2.0 * m2r1r2 * c2 + p[J1]
    h12 = m2r1r2 * c2 if printed else m2r1r2 * c2 + m2r2r2
    out[0, 1] = h12
    out[1, 0] = h12
    out[1, 1] = m2r2r2 + p[J2]


@kernel
def _gravity(p, printed, c1, c2, c12, out):
    """G(q); printed: g1 uses cos(q2) where the Euler-Lagrange arm has cos(q1)."""
    r1, r2, m2, g = p[R1], p[R2], p[M2], p[GRAVITY]
    g2 = g * m2 * r2 * c12
    out[0] = g * (p[M1] + m2) * r1 * (c2 if printed else c1) + g2
    out[1] = g2


@kernel
def _add_velocity_terms(p, printed, s2, v, out):
    """out += C(q, q') q'."""
    h = p[M2] * p[R1] * p[R2] * s2
    if printed:
        out[0] += -h * v[0] * (v[0] + 2.0 * v[1])
        out[1] += h * v[1] * v[1]
    else:
        out[0] += -h * v[1] * (2.0 * v[0] + v[1])
        out[1] += h * v[0] * v[0]


@kernel
def _printed(plant):
    return plant.header[H_FORM] == PRINTED


@kernel
def mass_matrix(plant, q, out):
    _mass(plant.params, _printed(plant), np.cos(q[1]), out)


@kernel
def gravity(plant, q, out):
    c1, c2, _, c12 = _trig(q)
    _gravity(plant.params, _printed(plant), c1, c2, c12, out)


@kernel
def coriolis_matrix(plant, q, v, out):
    """C(q, q') with C q' the velocity terms of the model.

    lagrange: the Christoffel factorization, H' - 2C skew-symmetric.
    printed: the print gives only the vector C q'; this diagonal factorization
    C = diag(-c12 (q1' + 2 q2'), c12 q2') reproduces it and is not skew-consistent.
    """
    p = plant.params
    h = p[M2] * p[R1] * p[R2] * np.sin(q[1])
    if _printed(plant):
        out[0, 0] = -h * (v[0] + 2.0 * v[1])
        out[0, 1] = 0.0
        out[1, 0] = 0.0
        out[1, 1] = h * v[1]
    else:
        out[0, 0] = -h * v[1]
        out[0, 1] = -h * (v[0] + v[1])
        out[1, 0] = h * v[0]
        out[1, 1] = 0.0


@kernel
def bias(plant, q, v, out):
    """C(q, q') q' + G(q)."""
    printed = _printed(plant)
    c1, c2, s2, c12 = _trig(q)
    _gravity(plant.params, printed, c1, c2, c12, out)
    _add_velocity_terms(plant.params, printed, s2, v, out)


@kernel
def potential_energy(plant, q):
    """Potential energy of the lagrange arm (zero at q1 = q2 = 0 heights)."""
    p = plant.params
    r1, r2, g = p[R1], p[R2], p[GRAVITY]
    y1 = r1 * np.sin(q[0])
    y2 = y1 + r2 * np.sin(q[0] + q[1])
    return g * (p[M1] * y1 + p[M2] * y2)


@kernel
def mass_matrix_and_bias(plant, q, v, h_out, b_out):
    """H(q) and C(q, q') q' + G(q) together, sharing the trigonometry."""
    p, printed = plant.params, _printed(plant)
    c1, c2, s2, c12 = _trig(q)
    _mass(p, printed, c2, h_out)
    _gravity(p, printed, c1, c2, c12, b_out)
    _add_velocity_terms(p, printed, s2, v, b_out)


@kernel
def pair(a, b, q, v, ha, ba, hb, bb):
    """Two arms (actual and nominal) at one state, sharing the trigonometry; each keeps
    its own form."""
    c1, c2, s2, c12 = _trig(q)
    pa, printed_a = a.params, _printed(a)
    _mass(pa, printed_a, c2, ha)
    _gravity(pa, printed_a, c1, c2, c12, ba)
    _add_velocity_terms(pa, printed_a, s2, v, ba)
    pb, printed_b = b.params, _printed(b)
    _mass(pb, printed_b, c2, hb)
    _gravity(pb, printed_b, c1, c2, c12, bb)
    _add_velocity_terms(pb, printed_b, s2, v, bb)


# ---------------------------------------------------------------------- the regressor
#: theta of both forms: the rotor inertias and the tip masses, the parameters the model is
#: linear in with the lengths r1, r2 and gravity g known (the letter's uncertainty is in
#: the masses); its entries in the parameter vector
THETA = (J1, J2, M1, M2)
THETA_NAMES = ("J1", "J2", "m1", "m2")


@kernel
def regressor(plant, q, dq, v, a, out):
    """Y(q, q', v, a) (2 x 4), Y theta = H(q) a + C(q, q') v + G(q), theta = (J1, J2, m1,
    m2), C the factorization of ``coriolis_matrix`` (lagrange: Christoffel; printed: its
    diagonal one). Closed form: each column is the model's derivative in one parameter."""
    p = plant.params
    r1, r2, g = p[R1], p[R2], p[GRAVITY]
    c1, c2, s2, c12 = _trig(q)
    k = r1 * r2
    out[0, 0] = a[0]
    out[1, 0] = 0.0
    out[0, 1] = 0.0
    out[1, 1] = a[1]
    if _printed(plant):
        out[0, 2] = r1 * r1 * a[0] + g * r1 * c2
        out[1, 2] = 0.0
        out[0, 3] = ((r1 * r1 + r2 * r2 + 2.0 * k * c2) * a[0] + k * c2 * a[1]
                     - k * s2 * (dq[0] + 2.0 * dq[1]) * v[0] + g * r1 * c2 + g * r2 * c12)
        out[1, 3] = k * c2 * a[0] + r2 * r2 * a[1] + k * s2 * dq[1] * v[1] + g * r2 * c12
    else:
        out[0, 2] = r1 * r1 * a[0] + g * r1 * c1
        out[1, 2] = 0.0
        out[0, 3] = ((r1 * r1 + r2 * r2 + 2.0 * k * c2) * a[0] + (k * c2 + r2 * r2) * a[1]
                     - k * s2 * (dq[1] * v[0] + (dq[0] + dq[1]) * v[1])
                     + g * r1 * c1 + g * r2 * c12)
        out[1, 3] = ((k * c2 + r2 * r2) * a[0] + r2 * r2 * a[1] + k * s2 * dq[0] * v[0]
                     + g * r2 * c12)


@kernel
def parameters(plant, out):
    """theta = (J1, J2, m1, m2) of the arm."""
    for j in range(len(THETA)):
        out[j] = plant.params[THETA[j]]


def parameter_names(header) -> tuple[str, ...]:
    """The names of theta (both forms)."""
    return THETA_NAMES


KIND = PlantKind("twolink", mass_matrix=mass_matrix, bias=bias, gravity=gravity,
                 coriolis_matrix=coriolis_matrix, mass_matrix_and_bias=mass_matrix_and_bias,
                 pair=pair, regressor=regressor, parameters=parameters,
                 parameter_names=parameter_names)
