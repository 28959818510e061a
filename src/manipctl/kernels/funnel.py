"""Prescribed performance functions (funnels) rho_i(t).

Parameter table, one row per joint: kind, rho0, rho_T, kappa, T_s.

kind 0, the letter's finite-time PPF, eq. (10):
    rho(t) = (rho0 - rho_T (T_s + t)/T_s) exp(kappa t / (t - T_s)) + rho_T,  t < T_s
    rho(t) = rho_T,                                                      t >= T_s
kind 1, the exponential PPF of Bechlioulis-Rovithakis:
    rho(t) = (rho0 - rho_T) exp(-kappa t) + rho_T

The rate rho'(t) is in closed form: for eq. (10), with A = rho0 - rho_T (T_s + t)/T_s
and E = exp(kappa t/(t - T_s)),  rho' = -(rho_T/T_s) E - A E kappa T_s/(t - T_s)^2  before
T_s and 0 after (the PPF is C-infinity at T_s: every derivative of E vanishes there).

Each formula is one scalar kernel (``finite_time`` before T_s, ``settled`` from T_s on,
``exponential``) that takes the exponential as an argument: ``rho_and_rate`` (the single-run
loop, the policy, the drivers from Python) passes libm's, the lock-step batch loop
(``kernels.batch_loop``) ``kernels.vmath.exp``, which LLVM vectorizes.

Imports: numpy and ``kernels.jit`` only. Used by ``kernels.loop``, ``kernels.batch_loop``,
``kernels.policy`` and, from Python, the drivers and the design rules.
"""

import numpy as np

from .jit import kernel

FINITE_TIME = 0
EXPONENTIAL = 1
KIND, RHO0, RHO_T, KAPPA, T_S = range(5)


@kernel
def _libm_exp(x):
    return np.exp(x)


@kernel
def finite_time(rho0, rho_t, kappa, ts, t, exp):
    """(rho, rho') of eq. (10) at t < T_s = ``ts``, with ``exp`` the exponential."""
    d = t - ts
    e = exp(kappa * t / d)
    a = rho0 - rho_t * (ts + t) / ts
    return a * e + rho_t, -rho_t / ts * e - a * e * kappa * ts / (d * d)


@kernel
def settled(rho_t):
    """(rho, rho') of eq. (10) from T_s on."""
    return rho_t, 0.0


@kernel
def exponential(rho0, rho_t, kappa, t, exp):
    """(rho, rho') of the exponential PPF at t, with ``exp`` the exponential."""
    e = exp(-kappa * t)
    return (rho0 - rho_t) * e + rho_t, -kappa * (rho0 - rho_t) * e


@kernel
def rho_and_rate(table, t, out, rate):
    """rho_i(t) into ``out`` and rho_i'(t) into ``rate`` (libm's exp)."""
    for i in range(table.shape[0]):
        rho0 = table[i, RHO0]
        rho_t = table[i, RHO_T]
        kappa = table[i, KAPPA]
        if int(table[i, KIND]) == FINITE_TIME:
            ts = table[i, T_S]
            if t < ts:
                out[i], rate[i] = finite_time(rho0, rho_t, kappa, ts, t, _libm_exp)
            else:
                out[i], rate[i] = settled(rho_t)
        else:
            out[i], rate[i] = exponential(rho0, rho_t, kappa, t, _libm_exp)
