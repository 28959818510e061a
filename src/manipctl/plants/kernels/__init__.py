"""The plant kinds' compiled dynamics: one module of kernels per kind, and the protocol.

Layout
------
kind      the plant-kind protocol: ``PlantKind``, the record of a kind's compiled functions
twolink   the two-link arm of Section IV, printed (eq. 26) and Euler-Lagrange forms
spatial   spatial-vector algebra of rigid bodies (inertia products, cross products)
chain     serial revolute chains (recursive Newton-Euler / composite rigid body), on spatial
planar    the planar n-link arm with point masses, in closed form (the worked example)

Each kind module holds its compiled functions and its ``KIND`` record, and nothing else: the
Python side of a kind (its parameters, the ``PlantModel`` it packs, its scenario table) is its
builder one folder up (``plants.twolink``, ``plants.urdf``, ``plants.planar``), and the one
list that numbers the kinds is ``plants.kinds``, which no module here imports.

May import: ``manipctl.kernels`` (the decorators, linear algebra, bundles) and numpy; nothing
else of manipctl. Used by: the builders, ``plants.kinds`` (the list), ``plants.dynamics``
and, through ``plants.kinds.KINDS``, the engine generator.

Like ``manipctl.kernels``, this package drops numba's cached code of its functions when any
of its sources, or of ``manipctl.kernels`` whose building blocks they inline, changed (numba
keys a cached function on its own file only, and ``chain`` inlines ``spatial``).
"""

from pathlib import Path as _Path

from ... import kernels as _kernels
from ...kernels import purge_stale_cache

purge_stale_cache(_Path(__file__).parent, _Path(_kernels.__file__).parent)
