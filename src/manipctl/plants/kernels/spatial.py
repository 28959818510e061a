"""Spatial-vector algebra of rigid bodies, on rows of a workspace (no allocation).

Spatial vectors are (angular, linear), six consecutive floats at an offset of a row. A
spatial inertia is stored as its mass m (one float), its first moment h = m c (three, c the
centre of mass) and its rotational inertia J about the frame origin (six: xx, yy, zz, xy,
xz, yz); it maps a motion x = (w, u) to the force (J w + h x u, m u - h x w).

Split from ``chain`` (the serial-chain dynamics, its one user), whose routines inline these
building blocks. Imports ``manipctl.kernels.jit`` only; used by ``chain``.
"""

from ...kernels.jit import kernel


@kernel
def inertia_times(row, mo, ho, jo, x, xo, out, oo):
    """out[oo:oo+6] = I x[xo:xo+6] for the spatial inertia stored in ``row`` at (mo, ho, jo)."""
    m = row[mo]
    hx, hy, hz = row[ho], row[ho + 1], row[ho + 2]
    jxx, jyy, jzz = row[jo], row[jo + 1], row[jo + 2]
    jxy, jxz, jyz = row[jo + 3], row[jo + 4], row[jo + 5]
    wx, wy, wz = x[xo], x[xo + 1], x[xo + 2]
    ux, uy, uz = x[xo + 3], x[xo + 4], x[xo + 5]
    out[oo] = jxx * wx + jxy * wy + jxz * wz + (hy * uz - hz * uy)
    out[oo + 1] = jxy * wx + jyy * wy + jyz * wz + (hz * ux - hx * uz)
    out[oo + 2] = jxz * wx + jyz * wy + jzz * wz + (hx * uy - hy * ux)
    out[oo + 3] = m * ux - (hy * wz - hz * wy)
    out[oo + 4] = m * uy - (hz * wx - hx * wz)
    out[oo + 5] = m * uz - (hx * wy - hy * wx)


@kernel
def mat3_mul(a, ao, b, bo, out, oo):
    """out[oo:oo+9] = A B for row-major 3 x 3 matrices stored at a[ao:] and b[bo:]."""
    for r in range(3):
        for c in range(3):
            s = 0.0
            for k in range(3):
                s += a[ao + 3 * r + k] * b[bo + 3 * k + c]
            out[oo + 3 * r + c] = s


@kernel
def dot6(a, ao, b, bo):
    s = 0.0
    for k in range(6):
        s += a[ao + k] * b[bo + k]
    return s


@kernel
def cross_motion(v, vo, x, xo, out, oo):
    """out = v x x (motion cross product), v = (w, u)."""
    wx, wy, wz, ux, uy, uz = v[vo], v[vo + 1], v[vo + 2], v[vo + 3], v[vo + 4], v[vo + 5]
    ax, ay, az, bx, by, bz = x[xo], x[xo + 1], x[xo + 2], x[xo + 3], x[xo + 4], x[xo + 5]
    out[oo] = wy * az - wz * ay
    out[oo + 1] = wz * ax - wx * az
    out[oo + 2] = wx * ay - wy * ax
    out[oo + 3] = wy * bz - wz * by + uy * az - uz * ay
    out[oo + 4] = wz * bx - wx * bz + uz * ax - ux * az
    out[oo + 5] = wx * by - wy * bx + ux * ay - uy * ax


@kernel
def cross_force_add(v, vo, f, fo, out, oo, scale):
    """out += scale * (v x* f), v = (w, u), f = (n, l): (w x n + u x l, w x l)."""
    wx, wy, wz, ux, uy, uz = v[vo], v[vo + 1], v[vo + 2], v[vo + 3], v[vo + 4], v[vo + 5]
    nx, ny, nz, lx, ly, lz = f[fo], f[fo + 1], f[fo + 2], f[fo + 3], f[fo + 4], f[fo + 5]
    out[oo] += scale * (wy * nz - wz * ny + uy * lz - uz * ly)
    out[oo + 1] += scale * (wz * nx - wx * nz + uz * lx - ux * lz)
    out[oo + 2] += scale * (wx * ny - wy * nx + ux * ly - uy * lx)
    out[oo + 3] += scale * (wy * lz - wz * ly)
    out[oo + 4] += scale * (wz * lx - wx * lz)
    out[oo + 5] += scale * (wx * ly - wy * lx)
