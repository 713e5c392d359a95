"""Surface estimation with Gaussian process implicit surfaces (thesis §3.2, §4.2.3).

Pure code (numpy/scipy/trimesh, no Drake). The potential ``f`` is > 0 inside the object,
< 0 outside and 0 on the surface; positions in m, normals unit outward.

Modules, one concept each:

* :mod:`~vhdrake.surface.kernels` — radial kernels (squared exponential, thin plate) and
  their derivative blocks: :class:`RadialKernel`.
* :mod:`~vhdrake.surface.factorization` — growing Cholesky / block-LDLᵀ factorisations of the
  covariance, so contacts are appended without a refit.
* :mod:`~vhdrake.surface.posterior` — chunked posterior mean, gradient and variance queries.
* :mod:`~vhdrake.surface.meshing` — marching cubes of the zero level set, supporting plane.
* :mod:`~vhdrake.surface.gpis` — the model, :class:`Gpis` (fit, add, copy, queries, mesh).
* :mod:`~vhdrake.surface.priors` — scene priors beyond the thesis (the support plane) and
  the voxel method for dense clouds.
* :mod:`~vhdrake.surface.estimate` — the visuo-haptic estimate: :class:`GpisParams`,
  :class:`GpisEstimate`, :func:`estimate_surface` (with outside evidence: ``free_points``).
"""

from vhdrake.surface.estimate import GpisEstimate, GpisParams, estimate_surface, mesh_bounds
from vhdrake.surface.gpis import PRIOR_MEANS, Gpis, fibonacci_sphere
from vhdrake.surface.kernels import KERNELS, MIN_EXTENT, RadialKernel

__all__ = [
    "KERNELS",
    "MIN_EXTENT",
    "PRIOR_MEANS",
    "Gpis",
    "GpisEstimate",
    "GpisParams",
    "RadialKernel",
    "estimate_surface",
    "fibonacci_sphere",
    "mesh_bounds",
]
