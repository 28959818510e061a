"""Small scalar helpers shared by the comparison laws (all inlined)."""

import numpy as np

from ..jit import kernel


@kernel
def power(x, p):
    """x^p for x >= 0 and p > 0, as exp(p log x): about twice as fast as libm's pow, within
    an ulp or two of it, and 0 at x = 0."""
    return np.exp(p * np.log(x)) if x > 0.0 else 0.0


@kernel
def sig(x, p):
    """sig^p(x) = |x|^p sgn(x); for p > 0 it is finite (and 0) at x = 0."""
    return np.copysign(power(abs(x), p), x) if x != 0.0 else 0.0


@kernel
def sat(x):
    """The unit saturation: x clipped to [-1, 1]."""
    return min(1.0, max(-1.0, x))


@kernel
def switch(s, width, mode):
    """The switching function of a sliding-mode law.

    mode 0: sgn(s) when width = 0, else the boundary layer sat(s / width);
    mode 1: the arctan smoothing (2 / pi) arctan(s / width).
    """
    if mode == 1:
        return 2.0 / np.pi * np.arctan(s / width)
    if width > 0.0:
        return sat(s / width)
    return np.sign(s)


@kernel
def errors(q, v, qr, vr, x1, x2):
    """x1 = q - q_d, x2 = q' - q_d'."""
    for i in range(q.size):
        x1[i] = q[i] - qr[i]
        x2[i] = v[i] - vr[i]


@kernel
def apply_inertia(H0, b0, r, tau):
    """tau = H0 r + b0 (computed-torque form)."""
    n = r.size
    for i in range(n):
        acc = b0[i]
        for j in range(n):
            acc += H0[i, j] * r[j]
        tau[i] = acc
