"""The nominal model inside a law: its dynamics and regressor at any state, for every kind.

A law receives the nominal plant as ``inp.model`` (a ``kernels.bundles.Plant``); these
kernels evaluate it where the law chooses (at the reference, at a virtual velocity), on
any plant kind, writing into the caller's arrays (they allocate nothing):

    mass_matrix(model, q, out)                  H0(q)                       (n x n)
    coriolis_matrix(model, q, dq, out)          C0(q, q')                   (n x n)
    gravity(model, q, out)                      G0(q)                       (n)
    velocity_terms(model, q, dq, v, out, m)     C0(q, q') v + G0(q)         (n; m: n x n
                                                                            scratch)
    regressor(model, q, dq, v, a, out)          Y(q, q', v, a)              (n x p)
    parameters(model, out)                      theta0, Y theta0 = H0 a + C0 v + G0 (p)

Each dispatches on the kind number ``model.header[0]`` to the functions of that kind
(``plants.kinds.KINDS``): the dispatch is generated from the list, so a kind added there
(docs/plants.md) is served too. A kind without a regressor (``PlantKind.regressor`` None)
gets NaN from ``regressor`` and ``parameters`` (a law that declares ``needs=("regressor",)``
is refused on it before it runs: ``check_regressor``).

The generated functions are compiled from source named after this file, so that what a
law's compiled entry is keyed on (``engine.sources.reached``: the source files a function
reaches) follows them into the kind modules. They are inlined into the law (numba's
``inline="always"``) and never cached on their own.

Imports ``plants.kinds`` (the list) and ``errors``. Used by ``lawkit`` (re-exported for
laws), ``simulation`` (the parameter count and theta0 of a run's nominal arm) and tests.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..errors import ConfigError
from .kinds import KINDS, kind_of

#: (name, PlantKind field, arguments after model) of the dispatched functions
_FUNCTIONS = (("mass_matrix", "mass_matrix", "q, out"),
              ("coriolis_matrix", "coriolis_matrix", "q, dq, out"),
              ("gravity", "gravity", "q, out"),
              ("regressor", "regressor", "q, dq, v, a, out"),
              ("parameters", "parameters", "out"))


def _nan(out):
    out.fill(np.nan)


def _source() -> tuple[str, dict]:
    """The dispatch functions' source over ``KINDS`` and the globals it names."""
    names = {"_nan": njit(inline="always")(_nan)}
    lines = []
    for name, field, args in _FUNCTIONS:
        lines += [f"def {name}(model, {args}):", "    k = model.header[0]"]
        branch = "if"
        for i, kind in enumerate(KINDS):
            fn = getattr(kind, field)
            if fn is None:
                continue
            names[f"_{field}_{i}"] = fn
            lines += [f"    {branch} k == {i}:", f"        _{field}_{i}(model, {args})"]
            branch = "elif"
        lines += ["    else:" if branch == "elif" else "    if True:", "        _nan(out)", ""]
    return "\n".join(lines), names


def _generate() -> dict:
    src, namespace = _source()
    namespace["__name__"] = __name__
    exec(compile(src, __file__, "exec"), namespace)        # noqa: S102 -- our own source
    return {name: njit(inline="always", error_model="numpy")(namespace[name])
            for name, _, _ in _FUNCTIONS}


_GENERATED = _generate()
mass_matrix = _GENERATED["mass_matrix"]
coriolis_matrix = _GENERATED["coriolis_matrix"]
gravity = _GENERATED["gravity"]
regressor = _GENERATED["regressor"]
parameters = _GENERATED["parameters"]


@njit(inline="always", error_model="numpy")
def velocity_terms(model, q, dq, v, out, m):
    """out = C0(q, q') v + G0(q), with ``m`` (n x n) the law's scratch for C0."""
    coriolis_matrix(model, q, dq, m)
    gravity(model, q, out)
    n = q.size
    for i in range(n):
        acc = out[i]
        for j in range(n):
            acc += m[i, j] * v[j]
        out[i] = acc


# ---------------------------------------------------------------------- from Python
def parameter_names(model) -> tuple[str, ...]:
    """The names of theta of a ``PlantModel`` (empty when its kind has no regressor)."""
    kind = kind_of(model)
    return tuple(kind.parameter_names(model.header)) if kind.regressor is not None else ()


def parameter_count(model) -> int:
    """p, the length of theta (0 when the kind has no regressor)."""
    return len(parameter_names(model))


def nominal_parameters(model) -> np.ndarray:
    """theta of a ``PlantModel`` (p values)."""
    check_regressor(model, "nominal_parameters")
    out = np.zeros(parameter_count(model))
    kind_of(model).parameters(model.bundle(), out)
    return out


def regressor_matrix(model, q, dq, v, a) -> np.ndarray:
    """Y(q, q', v, a) (n x p) of a ``PlantModel``, from Python (allocates)."""
    check_regressor(model, "regressor_matrix")
    out = np.zeros((model.dof, parameter_count(model)))
    vec = [np.ascontiguousarray(x, dtype=np.float64) for x in (q, dq, v, a)]
    kind_of(model).regressor(model.bundle(), *vec, out)
    return out


def check_regressor(model, who: str) -> None:
    """A one-line error when the kind of ``model`` has no regressor (``who`` names the
    law, or the caller, that asked for one)."""
    kind = kind_of(model)
    if kind.regressor is None:
        with_one = ", ".join(k.name for k in KINDS if k.regressor is not None)
        raise ConfigError(f"{who}: needs a regressor, and the plant kind '{kind.name}' "
                          f"({model.name}) has none (kinds with one: {with_one})")
