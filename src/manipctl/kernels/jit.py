"""The two decorators of the compiled kernels.

``kernel``: a building block (dynamics, signals, a law). Inlined into its caller at the
numba IR level: the closed loop pays no call overhead for the dozens of small calls per RK4
stage, and each building block is compiled where it is used.
``entry``: an entry point called from Python (the closed loop, tools for tests).
``routine``: a large building block compiled once as its own function and called, not
inlined (the serial-chain dynamics: inlining them at every call site multiplies the
compile time of every entry point that reaches them).
All three are cached on disk; ``manipctl.kernels`` purges the cache when any kernel source
changes, because numba keys the cache on the entry point's own file only.
"""

from numba import njit

kernel = njit(cache=True, inline="always")
entry = njit(cache=True)
routine = njit(cache=True)
