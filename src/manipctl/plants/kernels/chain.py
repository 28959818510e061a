"""Serial revolute chains (URDF arms): recursive Newton-Euler and composite rigid body.

Every quantity is computed in the world frame (Featherstone, "Rigid Body Dynamics
Algorithms", 2008, ch. 5-6, in the ground-frame form that Pinocchio also uses): the joint
motion subspaces S_i = (z_i, o_i x z_i) and the body spatial inertias are expressed at the
world origin, so velocities, accelerations and composite inertias propagate by plain sums.

Spatial vectors are (angular, linear). For a body of mass m with first moment h = m c
(c its centre of mass) and rotational inertia J about the world origin, the spatial inertia
maps a motion x = (w, u) to the force (J w + h x u, m u - h x w) (``spatial``: the products).

Parameter vector ``pf`` (float64)
---------------------------------
    pf[0:3]                     gravity vector in the world frame (m/s^2), e.g. (0, 0, -9.81)
    pf[3 + i*JOINT_WIDTH + ...] block of joint i = 0..n-1 (the parent of joint i is i-1,
                                joint -1 the fixed base at the world origin):
        P_ROT      (9)  rotation of the joint placement relative to the parent joint frame,
                        row-major (Pinocchio's ``model.jointPlacements[i].rotation``)
        P_POS      (3)  translation of the placement, in the parent joint frame
        P_AXIS     (3)  unit joint axis in the joint frame
        P_MASS     (1)  mass of the body moved by the joint (fixed children merged)
        P_COM      (3)  centre of mass in the joint frame
        P_INERTIA  (9)  rotational inertia about the centre of mass, joint frame, row-major
        P_ARMATURE (1)  rotor (reflected) inertia added to H_ii
so the joint frame is  oM_i = oM_{i-1} * placement_i * Rot(axis_i, q_i).

Workspace ``ws`` (float64, shape ``workspace_shape(n)``): rows 0..n-1 per body (frame, S_i,
world inertia, composite inertia, velocity, force), row n the fixed base, row n+1 the cache
key (the q of the last kinematics pass, its validity flag in column CACHE_FLAG).
The public kernels (the ``kind.PlantKind`` protocol, taking a ``bundles.Plant``) are thin
inlined wrappers around ``routine`` functions compiled once.
``mass_matrix`` and ``bias`` share one kinematics pass per q: the second call at the same q
reuses it (a workspace therefore belongs to one parameter vector). ``pair``
serves the closed loop's actual and nominal arms at one state: when they differ only in their
bodies it computes the frames and the RNEA motion once.

The kernels and the ``KIND`` record of the plant kind "serial-chain"; its builder (a URDF
through Pinocchio, packed into ``pf``) is ``plants.urdf``. Imports ``manipctl.kernels.jit``,
``spatial`` and the protocol; used by ``plants.urdf``, ``plants.mujoco_plant`` (the
layout), ``plants.kinds`` and the tests.
"""

import numpy as np

from ...kernels.jit import kernel, routine
from .kind import PlantKind
from .spatial import cross_force_add, cross_motion, dot6, inertia_times, mat3_mul

GRAVITY = 0
HEADER = 3
P_ROT, P_POS, P_AXIS, P_MASS, P_COM, P_INERTIA, P_ARMATURE = 0, 9, 12, 15, 16, 19, 28
JOINT_WIDTH = 29

# workspace columns (per body row)
W_ROT, W_POS, W_S, W_M, W_H, W_J, W_CM, W_CH, W_CJ, W_V, W_F, W_T = (
    0, 9, 12, 18, 19, 22, 28, 29, 32, 38, 44, 50)
# J (symmetric) is stored as xx, yy, zz, xy, xz, yz
WORK_COLS = 72
CACHE_FLAG = WORK_COLS - 1
MAX_JOINTS = CACHE_FLAG - 1


def workspace_shape(n: int) -> tuple[int, int]:
    return (n + 2, WORK_COLS)


def params_size(n: int) -> int:
    return HEADER + n * JOINT_WIDTH


@kernel
def _cached(n, q, ws):
    """True when ws already holds the kinematics pass of this q."""
    key = ws[n + 1]
    if key[CACHE_FLAG] != 1.0:
        return False
    for i in range(n):
        if key[i] != q[i]:
            return False
    return True


@kernel
def _remember(n, q, ws):
    key = ws[n + 1]
    for i in range(n):
        key[i] = q[i]
    key[CACHE_FLAG] = 1.0


@kernel
def _kinematics(pi, pf, q, ws):
    """Joint frames, motion subspaces and world-frame body inertias at q (cached on q)."""
    n = pi[1]
    if _cached(n, q, ws):
        return
    _frames(pi, pf, q, ws)
    _inertias(pi, pf, ws)
    _remember(n, q, ws)


@kernel
def _frames(pi, pf, q, ws):
    """oR_i, o_i and S_i = (z_i, o_i x z_i) of every joint at q."""
    n = pi[1]
    base = ws[n]
    for k in range(12):
        base[k] = 0.0
    base[0] = 1.0
    base[4] = 1.0
    base[8] = 1.0
    for i in range(n):
        b = HEADER + i * JOINT_WIDTH
        par = ws[i - 1] if i > 0 else base
        row = ws[i]
        # M = oR_parent * R_placement  (scratch in W_T..W_T+9)
        mat3_mul(par, W_ROT, pf, b + P_ROT, row, W_T)
        # origin o_i = o_parent + oR_parent t
        for r in range(3):
            s = par[W_POS + r]
            for k in range(3):
                s += par[W_ROT + 3 * r + k] * pf[b + P_POS + k]
            row[W_POS + r] = s
        ax, ay, az = pf[b + P_AXIS], pf[b + P_AXIS + 1], pf[b + P_AXIS + 2]
        sn = np.sin(q[i])
        cs1 = 1.0 - np.cos(q[i])
        # Rodrigues: Rot = I + sin K + (1 - cos) K^2, K = [a]x
        r00 = 1.0 - cs1 * (ay * ay + az * az)
        r11 = 1.0 - cs1 * (ax * ax + az * az)
        r22 = 1.0 - cs1 * (ax * ax + ay * ay)
        r01 = -sn * az + cs1 * ax * ay
        r10 = sn * az + cs1 * ax * ay
        r02 = sn * ay + cs1 * ax * az
        r20 = -sn * ay + cs1 * ax * az
        r12 = -sn * ax + cs1 * ay * az
        r21 = sn * ax + cs1 * ay * az
        for r in range(3):
            m0, m1, m2 = row[W_T + 3 * r], row[W_T + 3 * r + 1], row[W_T + 3 * r + 2]
            row[W_ROT + 3 * r] = m0 * r00 + m1 * r10 + m2 * r20
            row[W_ROT + 3 * r + 1] = m0 * r01 + m1 * r11 + m2 * r21
            row[W_ROT + 3 * r + 2] = m0 * r02 + m1 * r12 + m2 * r22
        # world axis z = oR_i a (= M a), S = (z, o x z)
        zx = row[W_ROT] * ax + row[W_ROT + 1] * ay + row[W_ROT + 2] * az
        zy = row[W_ROT + 3] * ax + row[W_ROT + 4] * ay + row[W_ROT + 5] * az
        zz = row[W_ROT + 6] * ax + row[W_ROT + 7] * ay + row[W_ROT + 8] * az
        ox, oy, oz = row[W_POS], row[W_POS + 1], row[W_POS + 2]
        row[W_S] = zx
        row[W_S + 1] = zy
        row[W_S + 2] = zz
        row[W_S + 3] = oy * zz - oz * zy
        row[W_S + 4] = oz * zx - ox * zz
        row[W_S + 5] = ox * zy - oy * zx


@kernel
def _inertias(pi, pf, ws):
    """World-frame body inertias from the frames: c_w = o + oR c, h = m c_w,
    J = oR Ic oR^T + m (|c_w|^2 1 - c_w c_w^T) (about the world origin)."""
    n = pi[1]
    for i in range(n):
        b = HEADER + i * JOINT_WIDTH
        row = ws[i]
        ox, oy, oz = row[W_POS], row[W_POS + 1], row[W_POS + 2]
        m = pf[b + P_MASS]
        cw0 = ox
        cw1 = oy
        cw2 = oz
        for k in range(3):
            cw0 += row[W_ROT + k] * pf[b + P_COM + k]
            cw1 += row[W_ROT + 3 + k] * pf[b + P_COM + k]
            cw2 += row[W_ROT + 6 + k] * pf[b + P_COM + k]
        row[W_M] = m
        row[W_H] = m * cw0
        row[W_H + 1] = m * cw1
        row[W_H + 2] = m * cw2
        # T = oR Ic (scratch), then J_rc = sum_k T_rk oR_ck
        mat3_mul(row, W_ROT, pf, b + P_INERTIA, row, W_T)
        jxx = 0.0
        jyy = 0.0
        jzz = 0.0
        jxy = 0.0
        jxz = 0.0
        jyz = 0.0
        for k in range(3):
            t0, t1, t2 = row[W_T + k], row[W_T + 3 + k], row[W_T + 6 + k]
            e0, e1, e2 = row[W_ROT + k], row[W_ROT + 3 + k], row[W_ROT + 6 + k]
            jxx += t0 * e0
            jyy += t1 * e1
            jzz += t2 * e2
            jxy += t0 * e1
            jxz += t0 * e2
            jyz += t1 * e2
        c2 = cw0 * cw0 + cw1 * cw1 + cw2 * cw2
        row[W_J] = jxx + m * (c2 - cw0 * cw0)
        row[W_J + 1] = jyy + m * (c2 - cw1 * cw1)
        row[W_J + 2] = jzz + m * (c2 - cw2 * cw2)
        row[W_J + 3] = jxy - m * cw0 * cw1
        row[W_J + 4] = jxz - m * cw0 * cw2
        row[W_J + 5] = jyz - m * cw1 * cw2





@routine
def _mass_matrix(pi, pf, q, ws, out):
    """H(q) by the composite rigid body algorithm: H_ij = S_i . (I^c_j S_j), i <= j."""
    _kinematics(pi, pf, q, ws)
    _crba(pi, pf, ws, out)


@kernel
def _crba(pi, pf, ws, out):
    n = pi[1]
    for k in range(10):
        ws[n, W_CM + k] = 0.0
    for j in range(n - 1, -1, -1):
        row = ws[j]
        nxt = ws[j + 1] if j + 1 < n else ws[n]
        row[W_CM] = row[W_M] + nxt[W_CM]
        for k in range(3):
            row[W_CH + k] = row[W_H + k] + nxt[W_CH + k]
        for k in range(6):
            row[W_CJ + k] = row[W_J + k] + nxt[W_CJ + k]
        inertia_times(row, W_CM, W_CH, W_CJ, row, W_S, row, W_F)
        for i in range(j + 1):
            hij = dot6(ws[i], W_S, row, W_F)
            out[i, j] = hij
            out[j, i] = hij
        out[j, j] += pf[HEADER + j * JOINT_WIDTH + P_ARMATURE]




@kernel
def _rnea(pi, pf, v, ws, out, with_velocity):
    """Inverse dynamics at zero acceleration: C(q, q') q' + G(q) (or G with q' = 0).

    Needs ``_kinematics`` done. Forward: v_i = v_{i-1} + S_i q'_i, a_i = a_{i-1} + v_i x
    S_i q'_i from a_0 = -g; f_i = I_i a_i + v_i x* I_i v_i; backward: tau_i = S_i . sum_k>=i f_k.
    Leaves v_i in the W_V columns and f_i in W_F.
    """
    n = pi[1]
    base = ws[n]
    for k in range(6):
        base[W_V + k] = 0.0           # velocity of the base
        base[W_T + k] = 0.0           # acceleration of the base
    for k in range(3):
        base[W_T + 3 + k] = -pf[GRAVITY + k]
    for i in range(n):
        row = ws[i]
        par = ws[i - 1] if i > 0 else base
        qd = v[i] if with_velocity else 0.0
        for k in range(6):
            row[W_V + k] = par[W_V + k] + row[W_S + k] * qd
        # a_i = a_parent + v_i x (S_i qd): row[W_T] holds a_i
        cross_motion(row, W_V, row, W_S, row, W_T)
        for k in range(6):
            row[W_T + k] = par[W_T + k] + row[W_T + k] * qd
    _rnea_forces(pi, ws, out, with_velocity)


@kernel
def _rnea_forces(pi, ws, out, with_velocity):
    """The force half of ``_rnea`` from the body velocities (W_V) and accelerations (W_T)."""
    n = pi[1]
    base = ws[n]
    for i in range(n):
        row = ws[i]
        inertia_times(row, W_M, W_H, W_J, row, W_T, row, W_F)
        if with_velocity:
            # f += v x* (I v), I v in the scratch W_T + 6
            inertia_times(row, W_M, W_H, W_J, row, W_V, row, W_T + 6)
            cross_force_add(row, W_V, row, W_T + 6, row, W_F, 1.0)
    for k in range(6):
        base[W_T + k] = 0.0           # running sum of the forces
    for i in range(n - 1, -1, -1):
        row = ws[i]
        for k in range(6):
            base[W_T + k] += row[W_F + k]
        out[i] = dot6(row, W_S, base, W_T)


@routine
def _bias(pi, pf, q, v, ws, out):
    """C(q, q') q' + G(q) by recursive Newton-Euler."""
    _kinematics(pi, pf, q, ws)
    _rnea(pi, pf, v, ws, out, True)


@routine
def _gravity(pi, pf, q, ws, out):
    """G(q): recursive Newton-Euler with q' = 0."""
    _kinematics(pi, pf, q, ws)
    _rnea(pi, pf, q, ws, out, False)     # without velocity the v argument is not read


@routine
def _coriolis_matrix(pi, pf, q, v, ws, out):
    """The Christoffel-consistent C(q, q') (H' - 2C skew-symmetric), C q' = bias - G.

    Body-level factorization (Echeandia and Wensing, "Numerical methods to compute the
    Coriolis matrix and Christoffel symbols for rigid-body systems", 2021):
        C = sum_k J_k^T (I_k J_k' + B_k J_k),
        B_k = 1/2 [(v_k x*) I_k - I_k (v_k x) + (I_k v_k) xbar*],  (f xbar*) x = x x* f,
    with J_k' columns S_j' = v_j x S_j. For a chain this is
        C_ij = S_i . sum_{k >= max(i, j)} (I_k S_j' + B_k S_j).
    """
    n = pi[1]
    _kinematics(pi, pf, q, ws)
    _rnea(pi, pf, v, ws, out[0], True)     # fills the body velocities W_V (out[0] scratch)
    for i in range(n):                        # I_k v_k in W_F (overwrites the RNEA forces)
        row = ws[i]
        inertia_times(row, W_M, W_H, W_J, row, W_V, row, W_F)
    base = ws[n]
    for j in range(n):
        sj = ws[j]
        # S_j' = v_j x S_j in base[W_V:W_V+6]
        cross_motion(sj, W_V, sj, W_S, base, W_V)
        for k in range(6):
            base[W_CM + k] = 0.0             # running sum Z
        for kk in range(n - 1, j - 1, -1):
            row = ws[kk]
            # I_k S_j'
            inertia_times(row, W_M, W_H, W_J, base, W_V, row, W_T)
            for k in range(6):
                base[W_CM + k] += row[W_T + k]
            # 1/2 v_k x* (I_k S_j)
            inertia_times(row, W_M, W_H, W_J, sj, W_S, row, W_T)
            cross_force_add(row, W_V, row, W_T, base, W_CM, 0.5)
            # -1/2 I_k (v_k x S_j)
            cross_motion(row, W_V, sj, W_S, row, W_T + 6)
            inertia_times(row, W_M, W_H, W_J, row, W_T + 6, row, W_T)
            for k in range(6):
                base[W_CM + k] -= 0.5 * row[W_T + k]
            # 1/2 S_j x* (I_k v_k)
            cross_force_add(sj, W_S, row, W_F, base, W_CM, 0.5)
            out[kk, j] = dot6(row, W_S, base, W_CM)
        for i in range(j):
            out[i, j] = dot6(ws[i], W_S, base, W_CM)


@kernel
def _same_kinematics(ai, af, bi, bf):
    """Do two chains share joints, placements, axes and gravity (actual and nominal arms)?"""
    n = ai[1]
    if bi[1] != n:
        return False
    for k in range(3):
        if af[GRAVITY + k] != bf[GRAVITY + k]:
            return False
    for i in range(n):
        b = HEADER + i * JOINT_WIDTH
        for k in range(P_MASS):
            if af[b + k] != bf[b + k]:
                return False
    return True


@routine
def _mass_matrix_and_bias_pair(ai, af, aws, bi, bf, bws, q, v, ha, ba, hb, bb):
    """H and C q' + G of two arms at one state. When they differ only in their bodies (the
    actual and nominal arm of a URDF scenario) the frames, S_i and the RNEA velocities and
    accelerations are computed once; the results are those of separate calls, bit for bit."""
    n = ai[1]
    if not _same_kinematics(ai, af, bi, bf):
        _mass_matrix(ai, af, q, aws, ha)
        _bias(ai, af, q, v, aws, ba)
        _mass_matrix(bi, bf, q, bws, hb)
        _bias(bi, bf, q, v, bws, bb)
        return
    _kinematics(ai, af, q, aws)
    if not _cached(n, q, bws):
        for i in range(n):
            for k in range(W_M):              # frames and S_i (columns W_ROT..W_S+5)
                bws[i, k] = aws[i, k]
        _inertias(bi, bf, bws)
        _remember(n, q, bws)
    _crba(ai, af, aws, ha)
    _crba(bi, bf, bws, hb)
    _rnea(ai, af, v, aws, ba, True)
    for i in range(n):
        for k in range(6):
            bws[i, W_V + k] = aws[i, W_V + k]
            bws[i, W_T + k] = aws[i, W_T + k]
    _rnea_forces(bi, bws, bb, True)


@kernel
def pair(a, b, q, v, ha, ba, hb, bb):
    _mass_matrix_and_bias_pair(a.header, a.params, a.ws, b.header, b.params, b.ws, q, v,
                               ha, ba, hb, bb)


@kernel
def mass_matrix(plant, q, out):
    _mass_matrix(plant.header, plant.params, q, plant.ws, out)


@kernel
def bias(plant, q, v, out):
    _bias(plant.header, plant.params, q, v, plant.ws, out)


@kernel
def gravity(plant, q, out):
    _gravity(plant.header, plant.params, q, plant.ws, out)


@kernel
def coriolis_matrix(plant, q, v, out):
    _coriolis_matrix(plant.header, plant.params, q, v, plant.ws, out)


@kernel
def mass_matrix_and_bias(plant, q, v, h_out, b_out):
    """H and C q' + G (the second call reuses the kinematics pass of the first)."""
    _mass_matrix(plant.header, plant.params, q, plant.ws, h_out)
    _bias(plant.header, plant.params, q, v, plant.ws, b_out)


# ---------------------------------------------------------------------- the regressor
#: the 10 parameters of a body, in Pinocchio's order (``Inertia.toDynamicParameters``): the
#: mass, the first moment m c and the rotational inertia about the joint frame's origin,
#: in the joint frame; then one rotor armature per joint
BODY_PARAMETERS = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
N_BODY = len(BODY_PARAMETERS)
#: the inertia entries (row, column) of parameters 4..9
_UNIT = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))
W_W = W_T + 12                   # per body: w_k = J_k v (the reference velocity)
W_UNIT = W_M                     # base row: the unit inertia of one parameter (10 floats)


def parameter_count(n: int) -> int:
    """p of an n-joint chain: 10 per body and one armature per joint."""
    return (N_BODY + 1) * n


def parameter_names(header) -> tuple[str, ...]:
    n = int(header[1])
    return (*(f"{name}_{i + 1}" for i in range(n) for name in BODY_PARAMETERS),
            *(f"armature_{i + 1}" for i in range(n)))


@kernel
def _unit_inertia(row, l, base):
    """base[W_UNIT:W_UNIT + 10] = the world-frame spatial inertia (m, h, J about the world
    origin) of parameter ``l`` of the body whose frame (oR, o) is in ``row``: a unit mass
    at the origin o (l = 0), a unit first moment along axis l - 1 (h = oR e, J = 2 (o.h) 1 -
    o h^T - h o^T), or a unit entry of the inertia about o (J = oR E oR^T)."""
    for k in range(10):
        base[W_UNIT + k] = 0.0
    ox, oy, oz = row[W_POS], row[W_POS + 1], row[W_POS + 2]
    if l == 0:
        base[W_UNIT] = 1.0
        hx, hy, hz = ox, oy, oz
        c = ox * ox + oy * oy + oz * oz
        base[W_UNIT + 4] = c - ox * ox
        base[W_UNIT + 5] = c - oy * oy
        base[W_UNIT + 6] = c - oz * oz
        base[W_UNIT + 7] = -ox * oy
        base[W_UNIT + 8] = -ox * oz
        base[W_UNIT + 9] = -oy * oz
        base[W_UNIT + 1] = hx
        base[W_UNIT + 2] = hy
        base[W_UNIT + 3] = hz
    elif l < 4:
        e = l - 1
        hx, hy, hz = row[W_ROT + e], row[W_ROT + 3 + e], row[W_ROT + 6 + e]
        base[W_UNIT + 1] = hx
        base[W_UNIT + 2] = hy
        base[W_UNIT + 3] = hz
        d = 2.0 * (ox * hx + oy * hy + oz * hz)
        base[W_UNIT + 4] = d - 2.0 * ox * hx
        base[W_UNIT + 5] = d - 2.0 * oy * hy
        base[W_UNIT + 6] = d - 2.0 * oz * hz
        base[W_UNIT + 7] = -(ox * hy + hx * oy)
        base[W_UNIT + 8] = -(ox * hz + hx * oz)
        base[W_UNIT + 9] = -(oy * hz + hy * oz)
    else:
        ea, eb = _UNIT[l - 4]
        ax, ay, az = row[W_ROT + ea], row[W_ROT + 3 + ea], row[W_ROT + 6 + ea]
        bx, by, bz = row[W_ROT + eb], row[W_ROT + 3 + eb], row[W_ROT + 6 + eb]
        f = 1.0 if ea == eb else 2.0      # E = e_a e_b^T + e_b e_a^T off the diagonal
        h = 0.5 * f
        base[W_UNIT + 4] = h * (ax * bx + bx * ax)
        base[W_UNIT + 5] = h * (ay * by + by * ay)
        base[W_UNIT + 6] = h * (az * bz + bz * az)
        base[W_UNIT + 7] = h * (ax * by + bx * ay)
        base[W_UNIT + 8] = h * (ax * bz + bx * az)
        base[W_UNIT + 9] = h * (ay * bz + by * az)


@routine
def _regressor(pi, pf, q, dq, v, a, ws, out):
    """Y(q, q', v, a) (n x 11n) with Y theta = H a + C(q, q') v + G, C the Christoffel
    factorization of ``_coriolis_matrix``, theta the 10 parameters of each body
    (``BODY_PARAMETERS``) then the n armatures.

    The body factorization of C makes the inverse dynamics linear in each body's spatial
    inertia I_k: tau_i = S_i . sum_{k >= i} f_k with
        f_k = I_k x_k + 1/2 v_k x* (I_k w_k) + 1/2 w_k x* (I_k v_k),
        x_k = alpha_k - 1/2 v_k x w_k,   alpha_k = sum_{j <= k} (S_j a_j + S_j' v_j) - g,
    v_k = J_k q' and w_k = J_k v (S_j' = v_j x S_j); for v = q' it is Newton-Euler. The
    column of body k's parameter l is S_i . f_k with I_k its unit inertia (``_unit_inertia``).
    """
    n = pi[1]
    _kinematics(pi, pf, q, ws)
    base = ws[n]
    for k in range(6):
        base[W_V + k] = 0.0
        base[W_W + k] = 0.0
        base[W_F + k] = 0.0
    for k in range(3):
        base[W_F + 3 + k] = -pf[GRAVITY + k]
    for i in range(n):           # velocities and accelerations (alpha in W_F, x in W_T)
        row = ws[i]
        par = ws[i - 1] if i > 0 else base
        for k in range(6):
            row[W_V + k] = par[W_V + k] + row[W_S + k] * dq[i]
            row[W_W + k] = par[W_W + k] + row[W_S + k] * v[i]
        cross_motion(row, W_V, row, W_S, row, W_T + 6)
        for k in range(6):
            row[W_F + k] = par[W_F + k] + row[W_S + k] * a[i] + row[W_T + 6 + k] * v[i]
        cross_motion(row, W_V, row, W_W, row, W_T)
        for k in range(6):
            row[W_T + k] = row[W_F + k] - 0.5 * row[W_T + k]
    for kk in range(n):
        row = ws[kk]
        for l in range(N_BODY):
            col = N_BODY * kk + l
            _unit_inertia(row, l, base)
            inertia_times(base, W_UNIT, W_UNIT + 1, W_UNIT + 4, row, W_T, base, W_T)
            inertia_times(base, W_UNIT, W_UNIT + 1, W_UNIT + 4, row, W_W, base, W_T + 6)
            cross_force_add(row, W_V, base, W_T + 6, base, W_T, 0.5)
            inertia_times(base, W_UNIT, W_UNIT + 1, W_UNIT + 4, row, W_V, base, W_F)
            cross_force_add(row, W_W, base, W_F, base, W_T, 0.5)
            for i in range(n):
                out[i, col] = dot6(ws[i], W_S, base, W_T) if i <= kk else 0.0
    for i in range(n):
        for j in range(n):
            out[i, N_BODY * n + j] = a[i] if i == j else 0.0


@kernel
def _parameters(pi, pf, out):
    """theta of the chain: per body m, m c and the inertia about the joint origin
    I_o = I_c + m (|c|^2 1 - c c^T) (joint frame), then the armatures."""
    n = pi[1]
    for i in range(n):
        b = HEADER + i * JOINT_WIDTH
        m = pf[b + P_MASS]
        c0, c1, c2 = pf[b + P_COM], pf[b + P_COM + 1], pf[b + P_COM + 2]
        o = N_BODY * i
        out[o] = m
        out[o + 1] = m * c0
        out[o + 2] = m * c1
        out[o + 3] = m * c2
        cc = c0 * c0 + c1 * c1 + c2 * c2
        for u in range(6):
            r, c = _UNIT[u]
            cr = pf[b + P_COM + r]
            ccol = pf[b + P_COM + c]
            value = pf[b + P_INERTIA + 3 * r + c] - m * cr * ccol
            if r == c:
                value += m * cc
            out[o + 4 + u] = value
        out[N_BODY * n + i] = pf[b + P_ARMATURE]


@kernel
def regressor(plant, q, dq, v, a, out):
    _regressor(plant.header, plant.params, q, dq, v, a, plant.ws, out)


@kernel
def parameters(plant, out):
    _parameters(plant.header, plant.params, out)


KIND = PlantKind("serial-chain", mass_matrix=mass_matrix, bias=bias, gravity=gravity,
                 coriolis_matrix=coriolis_matrix, mass_matrix_and_bias=mass_matrix_and_bias,
                 pair=pair, regressor=regressor, parameters=parameters,
                 parameter_names=parameter_names)
