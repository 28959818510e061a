"""The kernels of the planar n-link arm with point masses, in closed form.

With its builder ``plants.planar`` this module is the pattern for a plant kind of your own
(docs/plants.md): here the compiled dynamics (the five functions of ``kind.PlantKind``,
taking a ``bundles.Plant``) and the ``KIND`` record, nothing else. Imports
``manipctl.kernels.jit`` and the protocol only; used by ``plants.planar``, ``plants.kinds``
(its entry in the list) and the tests.

The arm: n revolute joints in a vertical plane, q_1 measured from the horizontal and q_i
(i > 1) relative to link i-1; link i has length l_i and a point mass m_i at its tip, and a
rotor of inertia J_i on joint i (the two-link arm of the letter, eq. (26) in its
Euler-Lagrange form, is the case n = 2). With the absolute angles theta = L q (L the lower
triangle of ones), omega = L q', K_ab = l_a l_b M_max(a,b), M_k = sum_{i >= k} m_i, and
c_ab, s_ab = cos, sin (theta_a - theta_b):

    H = L^T B L + diag(J),    B_ab = K_ab c_ab
    C = L^T C_abs L,          C_abs_ab = K_ab s_ab omega_b     (Christoffel: H' - 2C skew)
    C q' = L^T h,             h_a = sum_b K_ab s_ab omega_b^2
    G = L^T g_abs,            g_abs_a = g l_a M_a cos theta_a

L^T X L and L^T v are suffix sums, so each quantity costs O(n^2).

c_ab and s_ab come from the n sines and cosines of theta by the angle-difference formulas.
Parameter vector: g, l_1..l_n, m_1..m_n, J_1..J_n. Workspace (n + 5) x n: rows theta,
omega, M, cos theta, sin theta, then an n x n scratch matrix.
"""

import numpy as np

from ...kernels.jit import kernel, routine
from .kind import PlantKind

GRAVITY = 0
W_THETA, W_OMEGA, W_MASS, W_COS, W_SIN, W_MAT = 0, 1, 2, 3, 4, 5


@kernel
def _angles(plant, q):
    """theta (absolute angles), its cosines and sines, and M (suffix masses) into the
    workspace."""
    n = q.size
    ws, p = plant.ws, plant.params
    acc = 0.0
    for i in range(n):
        acc += q[i]
        ws[W_THETA, i] = acc
        ws[W_COS, i] = np.cos(acc)
        ws[W_SIN, i] = np.sin(acc)
    total = 0.0
    for i in range(n - 1, -1, -1):
        total += p[1 + n + i]
        ws[W_MASS, i] = total


@kernel
def _k(p, ws, n, a, b):
    """K_ab = l_a l_b M_max(a, b)."""
    return p[1 + a] * p[1 + b] * ws[W_MASS, max(a, b)]


@kernel
def _rates(plant, v):
    """omega = L q' (absolute angular rates) into the workspace."""
    acc = 0.0
    for i in range(v.size):
        acc += v[i]
        plant.ws[W_OMEGA, i] = acc


@kernel
def _cos_diff(ws, a, b):
    """cos(theta_a - theta_b)."""
    return ws[W_COS, a] * ws[W_COS, b] + ws[W_SIN, a] * ws[W_SIN, b]


@kernel
def _sin_diff(ws, a, b):
    """sin(theta_a - theta_b)."""
    return ws[W_SIN, a] * ws[W_COS, b] - ws[W_COS, a] * ws[W_SIN, b]


@kernel
def _suffix_sandwich(x, out):
    """out = L^T x L: (L^T x L)_jl = sum_{a >= j, b >= l} x_ab (2-D suffix sums)."""
    n = x.shape[0]
    for j in range(n - 1, -1, -1):
        for col in range(n - 1, -1, -1):
            v = x[j, col]
            if j + 1 < n:
                v += out[j + 1, col]
            if col + 1 < n:
                v += out[j, col + 1]
            if j + 1 < n and col + 1 < n:
                v -= out[j + 1, col + 1]
            out[j, col] = v


@routine
def mass_matrix(plant, q, out):
    n = q.size
    p, ws = plant.params, plant.ws
    _angles(plant, q)
    x = ws[W_MAT:W_MAT + n]
    for a in range(n):
        for b in range(n):
            x[a, b] = _k(p, ws, n, a, b) * _cos_diff(ws, a, b)
    _suffix_sandwich(x, out)
    for j in range(n):
        out[j, j] += p[1 + 2 * n + j]
        for col in range(j):           # the sums run in another order above the diagonal
            out[col, j] = out[j, col]


@kernel
def _velocity_terms(plant, q, v, out, add):
    """out (+)= C q' = L^T h."""
    n = q.size
    p, ws = plant.params, plant.ws
    _rates(plant, v)
    total = 0.0
    for a in range(n - 1, -1, -1):
        h = 0.0
        for b in range(n):
            w = ws[W_OMEGA, b]
            h += _k(p, ws, n, a, b) * _sin_diff(ws, a, b) * w * w
        total += h
        out[a] = out[a] + total if add else total


@kernel
def _gravity(plant, q, out, add):
    """out (+)= G = L^T g_abs."""
    n = q.size
    p, ws = plant.params, plant.ws
    total = 0.0
    for a in range(n - 1, -1, -1):
        total += p[GRAVITY] * p[1 + a] * ws[W_MASS, a] * ws[W_COS, a]
        out[a] = out[a] + total if add else total


@routine
def gravity(plant, q, out):
    _angles(plant, q)
    _gravity(plant, q, out, False)


@routine
def bias(plant, q, v, out):
    """C(q, q') q' + G(q)."""
    _angles(plant, q)
    _gravity(plant, q, out, False)
    _velocity_terms(plant, q, v, out, True)


@routine
def coriolis_matrix(plant, q, v, out):
    """C = L^T C_abs L with C_abs_ab = K_ab s_ab omega_b (the Christoffel factorization)."""
    n = q.size
    p, ws = plant.params, plant.ws
    _angles(plant, q)
    _rates(plant, v)
    x = ws[W_MAT:W_MAT + n]
    for a in range(n):
        for b in range(n):
            x[a, b] = _k(p, ws, n, a, b) * _sin_diff(ws, a, b) * ws[W_OMEGA, b]
    _suffix_sandwich(x, out)


@routine
def mass_matrix_and_bias(plant, q, v, h, b):
    mass_matrix(plant, q, h)
    _gravity(plant, q, b, False)              # the angles of mass_matrix's call
    _velocity_terms(plant, q, v, b, True)


# ---------------------------------------------------------------------- the regressor
@routine
def regressor(plant, q, dq, v, a, out):
    """Y(q, q', v, a) (n x 2n), Y theta = H a + C(q, q') v + G, theta = (m_1..m_n,
    J_1..J_n): the arm is linear in its tip masses and rotor inertias, the lengths and g
    known. With alpha = L a, beta = L v, the absolute torques of a unit mass m_i are
    u_k = [k <= i] (sum_{b <= i} l_k l_b (c_kb alpha_b + s_kb omega_b beta_b) + g l_k cos
    theta_k) (K_kb's derivative is l_k l_b [max(k, b) <= i]), and its column is L^T u
    (suffix sums); the column of J_i is a_i on row i. O(n^3), n^2 values."""
    n = q.size
    p, ws = plant.params, plant.ws
    _angles(plant, q)
    _rates(plant, dq)
    alpha = ws[W_MAT]                  # L a in the scratch, L v over theta (read by no one:
    beta = ws[W_THETA]                 # the trig rows hold what the formulas need of it)
    acc_a = 0.0
    acc_v = 0.0
    for b in range(n):
        acc_a += a[b]
        acc_v += v[b]
        alpha[b] = acc_a
        beta[b] = acc_v
    for i in range(n):
        total = 0.0
        for k in range(n - 1, -1, -1):
            if k <= i:
                u = p[GRAVITY] * p[1 + k] * ws[W_COS, k]
                for b in range(i + 1):
                    u += p[1 + k] * p[1 + b] * (_cos_diff(ws, k, b) * alpha[b]
                                                + _sin_diff(ws, k, b) * ws[W_OMEGA, b]
                                                * beta[b])
                total += u
            out[k, i] = total
        for k in range(n):
            out[k, n + i] = a[i] if k == i else 0.0


@kernel
def parameters(plant, out):
    """theta = (m_1..m_n, J_1..J_n): the parameter vector's entries 1 + n .. 1 + 3n."""
    n = plant.header[1]
    for j in range(2 * n):
        out[j] = plant.params[1 + n + j]


def parameter_names(header) -> tuple[str, ...]:
    n = int(header[1])
    return (*(f"m{i + 1}" for i in range(n)), *(f"J{i + 1}" for i in range(n)))


KIND = PlantKind("planar", mass_matrix=mass_matrix, bias=bias, gravity=gravity,
                 coriolis_matrix=coriolis_matrix, mass_matrix_and_bias=mass_matrix_and_bias,
                 regressor=regressor, parameters=parameters, parameter_names=parameter_names)
