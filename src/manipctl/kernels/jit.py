"""The two decorators of the compiled kernels.

``kernel``: a building block (dynamics, signals, a law). Inlined into its caller at the
numba IR level: the closed loop pays no call overhead for the dozens of small calls per RK4
stage, and each building block is compiled where it is used.
``entry``: an entry point called from Python (the closed loop, tools for tests).
Both are cached on disk; ``manipctl.kernels`` purges the cache when any kernel source
changes, because numba keys the cache on the entry point's own file only.
"""

from numba import njit

kernel = njit(cache=True, inline="always")
entry = njit(cache=True)
