"""Small dense linear algebra without allocation."""

import numpy as np

from .jit import kernel
from .vmath import sqrt


@kernel
def cholesky_solve(a, b, work, x):
    """Solve a x = b for symmetric positive-definite ``a`` (n x n, left untouched).

    ``work`` (n x n) receives the Cholesky factor (n = 2 is solved in closed form). Returns
    False when ``a`` is not positive definite (x is then NaN).
    """
    n = a.shape[0]
    if n == 2:
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        if not (a[0, 0] > 0.0 and det > 0.0):
            x[:] = np.nan
            return False
        b0, b1 = b[0], b[1]
        x[0] = (a[1, 1] * b0 - a[0, 1] * b1) / det
        x[1] = (a[0, 0] * b1 - a[1, 0] * b0) / det
        return True
    for j in range(n):
        s = a[j, j]
        for k in range(j):
            s -= work[j, k] * work[j, k]
        if not s > 0.0:
            x[:] = np.nan
            return False
        d = sqrt(s)                   # the instruction, not libm's call
        work[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= work[i, k] * work[j, k]
            work[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= work[i, k] * x[k]
        x[i] = s / work[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= work[k, i] * x[k]
        x[i] = s / work[i, i]
    return True
