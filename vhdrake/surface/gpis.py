"""Gaussian process implicit surfaces (GPIS) with surface normals (thesis §3.2).

The implicit surface potential (ISP) ``f`` follows eq 3.5: ``f > 0`` inside the object,
``f < 0`` outside and ``f = 0`` on the surface. All positions are in metres, in whatever frame
the caller uses (usually the world frame W); the fitted model answers queries in that frame.

Observations
------------
With ``use_normals=True`` (thesis §3.2.2) every contact ``x_i`` contributes a value observation
``f(x_i) = 0`` (eq 3.17) and a derivative observation of the gradient (eq 3.18). Callers pass
*outward* unit normals ``n_i``; since ``f`` grows towards the inside, the gradient observation
is ``∇f(x_i) = -n_i`` (eq 3.18 with the thesis's normal taken as the inward one). Normals are
re-normalised to unit length (eq 3.19), so ``f`` behaves like a signed distance near the data
(units of metres). The joint covariance of values and gradients is the ``4N × 4N`` matrix of
eqs 3.27–3.29, stored point by point ``[f, ∂x, ∂y, ∂z]`` as in eq 3.35.

With ``use_normals=False`` the model is the original Williams–Fitzgibbon formulation (the
ablation baseline of Table 3.6): value observations ``0`` at the contacts, ``+1`` at one inside
point (the contacts' centroid) and ``-1`` at points on a sphere around it.

Kernels (:mod:`vhdrake.surface.kernels`): squared exponential (eq 3.41) and thin plate
(eq 3.44, radius R from the data extent). Queries are only meaningful within about R of the
data (meshes are taken on a padded bounding box, :mod:`vhdrake.surface.meshing`).

Prior mean: by default zero (the thesis). ``prior_mean="sphere"`` models the residual from a
smooth sphere through the data, which keeps far regions "outside" (see :class:`Gpis`).

The thin-plate kernel with derivative observations is not positive definite, so its system is
solved with a pivoted LU factorisation (block-LDLᵀ for incremental appends,
:mod:`vhdrake.surface.factorization`), and it has no meaningful posterior variance:
:meth:`Gpis.variance` raises for it. Use the squared-exponential kernel (positive definite,
Cholesky with growing jitter) wherever a variance is needed, e.g. for GP-V exploration
(eq 3.57).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import trimesh

from vhdrake.surface import posterior
from vhdrake.surface.factorization import BlockLdlFactor, CholeskyFactor, single_threaded_blas
from vhdrake.surface.kernels import KERNELS, MIN_EXTENT, RadialKernel, max_pairwise_distance
from vhdrake.surface.meshing import grid_values, zero_level_mesh

PRIOR_MEANS = ("zero", "sphere")


def _as_points(name: str, value, allow_empty: bool = False) -> np.ndarray:
    """Validate an (N, 3) array of finite floats; errors name the argument."""
    if value is None:
        raise ValueError(f"{name}: expected an (N, 3) array, got None")
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (N, 3), got {arr.shape}")
    if arr.shape[0] == 0 and not allow_empty:
        raise ValueError(f"{name}: expected at least one point, got an empty array")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return arr


def _as_unit_normals(normals, n_points: int) -> np.ndarray:
    arr = _as_points("normals", normals)
    if arr.shape[0] != n_points:
        raise ValueError(
            f"normals: expected {n_points} normals (one per point), got {arr.shape[0]}"
        )
    length = np.linalg.norm(arr, axis=1)
    if np.any(length < 1e-9):
        raise ValueError("normals: contains zero-length vectors; expected unit outward normals")
    return arr / length[:, None]


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors (golden-angle spiral), shape (n, 3)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    rho = np.sqrt(1.0 - z * z)
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


class Gpis:
    """GPIS surface model with optional normal (gradient) observations.

    Args:
        kernel: ``"thin_plate"`` (eq 3.44, the thesis's choice for the mean) or
            ``"squared_exponential"`` (eq 3.41, positive definite; needed for variance).
        length_scale: σ of the squared-exponential kernel, m. Ignored for thin plate.
        noise_value: standard deviation of the value observations (eq 3.16); m for the ISP.
        noise_normal: standard deviation of each gradient component (dimensionless).
        use_normals: include normals as gradient observations (§3.2.2); ``False`` gives the
            Williams–Fitzgibbon formulation with inside/outside anchor points.
        radius_factor: thin-plate R as a multiple of the observations' largest pairwise
            distance (eq 3.44 uses 1).
        radius_min: lower bound on the thin-plate R, m (0: exactly eq 3.44, so a single
            contact is an error; > 0 lets a model start from one touch).
        outside_radius_factor: without normals, the −1 anchors lie on a sphere of this many
            times the contacts' largest distance from their centroid.
        n_outside: number of −1 anchors without normals.
        prior_mean: ``"zero"`` (the thesis's GP) or ``"sphere"``: the GP models the residual
            from ``m(x) = (r0² − ‖x − c‖²) / 2r0``, a smooth sphere through the contacts'
            centroid ``c`` with their mean radius ``r0`` (set at :meth:`fit`), so far from all
            data the estimate reverts to "outside" instead of to the ambiguous f = 0.

    ``fit`` sets the observations, ``add`` appends more without refitting (block Cholesky or
    block LDLᵀ); queries take (M, 3) arrays and are evaluated in cache-sized chunks.
    """

    def __init__(
        self,
        kernel: str = "thin_plate",
        length_scale: float = 0.05,
        noise_value: float = 1e-3,
        noise_normal: float = 0.05,
        use_normals: bool = True,
        radius_factor: float = 1.0,
        radius_min: float = 0.0,
        outside_radius_factor: float = 2.0,
        n_outside: int = 20,
        prior_mean: str = "zero",
    ):
        if kernel not in KERNELS:
            raise ValueError(f"kernel: expected one of {KERNELS}, got {kernel!r}")
        for name, v in (
            ("length_scale", length_scale),
            ("radius_factor", radius_factor),
            ("outside_radius_factor", outside_radius_factor),
        ):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive finite number, got {v!r}")
        for name, v in (
            ("noise_value", noise_value),
            ("noise_normal", noise_normal),
            ("radius_min", radius_min),
        ):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a non-negative finite number, got {v!r}")
        if prior_mean not in PRIOR_MEANS:
            raise ValueError(f"prior_mean: expected one of {PRIOR_MEANS}, got {prior_mean!r}")
        if int(n_outside) < 1:
            raise ValueError(f"n_outside: expected at least 1, got {n_outside!r}")
        self.kernel_name = kernel
        self.length_scale = float(length_scale)
        self.noise_value = float(noise_value)
        self.noise_normal = float(noise_normal)
        self.use_normals = bool(use_normals)
        self.radius_factor = float(radius_factor)
        self.radius_min = float(radius_min)
        self.outside_radius_factor = float(outside_radius_factor)
        self.n_outside = int(n_outside)
        self.prior_mean = prior_mean
        self._prior: tuple[np.ndarray, float] | None = None  # sphere prior (c, r0)
        self._inside_point = None
        self._contacts = np.empty((0, 3))
        self._normals = np.empty((0, 3))
        self._kernel: RadialKernel | None = None
        self._factor = None
        self._x = np.empty((0, 3))  # all observation locations (incl. anchors)
        self._y = np.empty((0,))  # stacked observation vector
        self._weights = np.empty((0, self._dim))
        self._work: posterior.Workspace | None = None  # query scratch, reused across calls
        # Value-only "free" observations (outside evidence), after the contacts in _x.
        self._free = np.empty((0, 3))
        self._free_values = np.empty((0,))
        self._free_noise = 0.0
        self._keep: np.ndarray | None = None  # rows of the joint system kept (None: all)

    # ----------------------------------------------------------------- fitting
    @property
    def _dim(self) -> int:
        return 4 if self.use_normals else 1

    @property
    def kernel(self) -> RadialKernel:
        self._require_fit()
        return self._kernel

    @property
    def is_fitted(self) -> bool:
        return self._factor is not None

    @property
    def num_observations(self) -> int:
        """Number of surface contacts observed (anchor points not counted)."""
        return len(self._contacts)

    @property
    def contact_points(self) -> np.ndarray:
        """The surface contacts fitted so far, (N, 3) in m, in the order given."""
        return self._contacts.copy()

    @property
    def contact_normals(self) -> np.ndarray:
        """Observed outward unit normals of the contacts, (N, 3); (0, 3) without normals."""
        return self._normals.copy()

    @property
    def free_points(self) -> np.ndarray:
        """Value-only outside observations (M, 3) in m (see :meth:`fit`)."""
        return self._free.copy()

    @property
    def observation_points(self) -> np.ndarray:
        """All observation locations, (N, 3) in m (includes anchors without normals)."""
        return self._x.copy()

    @property
    def weights(self) -> np.ndarray:
        """Weights ``w⁺`` per observation point, (N, 4) ``[w0, w1, w2, w3]`` or (N, 1)."""
        return self._weights.copy()

    @property
    def jitter(self) -> float:
        """Largest diagonal jitter the factorisation needed (0 for a well-posed system)."""
        self._require_fit()
        return self._factor.jitter

    def _noise_diag(self, n: int) -> np.ndarray:
        per_point = [self.noise_value**2] + [self.noise_normal**2] * (self._dim - 1)
        return np.tile(per_point, n)

    def _prior_terms(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Prior mean m(x) (M,) and its gradient (M, 3)."""
        if self._prior is None:
            return np.zeros(len(x)), np.zeros((len(x), 3))
        c, r0 = self._prior
        d = x - c
        return (r0 * r0 - np.einsum("ij,ij->i", d, d)) / (2.0 * r0), -d / r0

    def _observations(self, points: np.ndarray, values: np.ndarray, normals) -> np.ndarray:
        """Observation vector minus the prior: values (N,), outward normals (N, 3) or None."""
        m, dm = self._prior_terms(points)
        if not self.use_normals:
            return values - m
        y = np.empty((len(points), 4))
        y[:, 0] = values - m
        y[:, 1:] = -normals - dm  # ∇f points inwards: minus the outward normal
        return y.ravel()

    def _anchors(self, points: np.ndarray, inside) -> tuple[np.ndarray, np.ndarray]:
        centre = points.mean(axis=0) if inside is None else inside
        radius = float(np.max(np.linalg.norm(points - centre, axis=1)))
        radius = max(radius, 1e-3) * self.outside_radius_factor
        outside = centre + radius * fibonacci_sphere(self.n_outside)
        x = np.vstack([centre[None, :], outside])
        y = np.concatenate([[1.0], -np.ones(self.n_outside)])
        return x, y

    def _make_kernel(self, points: np.ndarray) -> RadialKernel:
        if self.kernel_name == "squared_exponential":
            return RadialKernel(name=self.kernel_name, scale=self.length_scale)
        R = max(self.radius_factor * max_pairwise_distance(points), self.radius_min)
        if R < MIN_EXTENT:
            raise ValueError(
                "points: the thin-plate kernel needs observations spanning a non-zero extent "
                f"(they span {R:.3g} m, less than {MIN_EXTENT} m: all points coincide)"
            )
        return RadialKernel(name=self.kernel_name, scale=R)

    def _new_factor(self, matrix: np.ndarray):
        if self.kernel_name == "squared_exponential":
            return CholeskyFactor(matrix)
        return BlockLdlFactor(matrix)

    def fit(
        self,
        points,
        normals=None,
        inside_point=None,
        free_points=None,
        free_values=None,
        free_noise: float | None = None,
    ) -> Gpis:
        """Fit to contacts ``points`` (N, 3, m) with outward unit ``normals`` (N, 3).

        ``normals`` is required with ``use_normals=True`` and ignored otherwise.
        ``inside_point`` (3,), m: without normals, the +1 anchor (default: the contacts'
        centroid, which only lies inside for contacts around a closed object).
        ``free_points`` (M, 3) with ``free_values`` (M,): value-only observations
        ``f(x_j) = free_values[j]`` (no gradient row in the joint system), e.g. outside
        evidence ``−distance`` (m) from free space; their value noise is ``free_noise`` (std,
        m; default ``noise_value``). Returns self.
        """
        points = _as_points("points", points)
        if inside_point is not None:
            inside_point = _as_points("inside_point", inside_point)[0]
        normals = _as_unit_normals(normals, len(points)) if self.use_normals else None
        free = _as_points(
            "free_points", np.empty((0, 3)) if free_points is None else free_points, True
        )
        free_values = np.asarray(
            free_values if free_values is not None else np.zeros(len(free)), dtype=np.float64
        ).reshape(-1)
        if len(free_values) != len(free) or not np.all(np.isfinite(free_values)):
            raise ValueError(
                f"free_values: expected {len(free)} finite values (one per free point), "
                f"got {len(free_values)}"
            )
        free_noise = self.noise_value if free_noise is None else float(free_noise)
        if not (np.isfinite(free_noise) and free_noise >= 0):
            raise ValueError(f"free_noise: expected a non-negative std in m, got {free_noise!r}")
        self._free, self._free_values, self._free_noise = free, free_values, free_noise
        self._prior = None
        if self.prior_mean == "sphere":
            c = points.mean(axis=0)
            r0 = max(float(np.mean(np.linalg.norm(points - c, axis=1))), 1e-3)
            self._prior = (c, r0)
        x, values = points, np.zeros(len(points))
        if not self.use_normals:
            ax, ay = self._anchors(points, inside_point)
            x, values = np.vstack([points, ax]), np.concatenate([values, ay])
        n_surface = len(x)
        y = self._observations(x, values, normals)
        noise = self._noise_diag(len(x))
        self._keep = None
        if len(free):
            y_free = self._observations(free, free_values, np.zeros_like(free))
            x = np.vstack([x, free])
            y = np.concatenate([y, y_free])
            noise_free = self._noise_diag(len(free))
            noise_free.reshape(len(free), -1)[:, 0] = free_noise**2
            noise = np.concatenate([noise, noise_free])
            self._keep = np.ones(len(y), dtype=bool)
            if self.use_normals:  # value rows only for the free points
                self._keep.reshape(len(x), 4)[n_surface:, 1:] = False
        self._kernel = self._make_kernel(x)
        K = self._kernel.joint_covariance(x, x, self.use_normals)
        K[np.diag_indices_from(K)] += noise
        if self._keep is not None:
            K = K[np.ix_(self._keep, self._keep)]
        with single_threaded_blas(len(K)):
            self._factor = self._new_factor(K)
            self._x, self._y = x, y
            self._contacts = points
            self._normals = normals if normals is not None else np.empty((0, 3))
            self._inside_point = inside_point
            self._update_weights()
        return self

    def add(self, points, normals=None) -> Gpis:
        """Append contacts without refitting the existing ones (block factor update).

        Thin plate: if the new points widen the data extent beyond the kernel radius R
        (eq 3.44 ties R to the data), the model is refitted with the new R instead.
        Without normals, the inside/outside anchors chosen at :meth:`fit` are kept.
        """
        if not self.is_fitted:
            return self.fit(points, normals)
        points = _as_points("points", points)
        normals = _as_unit_normals(normals, len(points)) if self.use_normals else None
        if self.kernel_name == "thin_plate":
            extent = max_pairwise_distance(np.vstack([self._x, points]))
            if max(self.radius_factor * extent, self.radius_min) > self._kernel.scale * (
                1.0 + 1e-9
            ):
                all_normals = np.vstack([self._normals, normals]) if self.use_normals else None
                return self.fit(
                    np.vstack([self._contacts, points]),
                    all_normals,
                    inside_point=self._inside_point,
                    free_points=self._free,
                    free_values=self._free_values,
                    free_noise=self._free_noise,
                )
        y_new = self._observations(points, np.zeros(len(points)), normals)
        cross = self._kernel.joint_covariance(self._x, points, self.use_normals)
        if self._keep is not None:
            cross = cross[self._keep]
        block = self._kernel.joint_covariance(points, points, self.use_normals)
        block[np.diag_indices_from(block)] += self._noise_diag(len(points))
        with single_threaded_blas(len(cross) + len(block)):
            self._factor.append(cross, block)
            self._x = np.vstack([self._x, points])
            self._y = np.concatenate([self._y, y_new])
            self._contacts = np.vstack([self._contacts, points])
            if self.use_normals:
                self._normals = np.vstack([self._normals, normals])
            if self._keep is not None:
                self._keep = np.concatenate([self._keep, np.ones(len(y_new), dtype=bool)])
            self._update_weights()
        return self

    def copy(self) -> Gpis:
        """An independent model: ``add`` on the copy leaves this one untouched."""
        other = copy.copy(self)
        other._work = None
        if self._factor is not None:
            other._factor = copy.copy(self._factor)
            other._factor.lower = copy.copy(self._factor.lower)
            # Appends write into spare buffer capacity: neither copy may do so in place.
            other._factor.lower.shared = self._factor.lower.shared = True
        return other

    def _update_weights(self) -> None:
        if self._keep is None:
            w = self._factor.solve(self._y)
        else:  # masked rows (free points' gradients) carry zero weight
            w = np.zeros(len(self._y))
            w[self._keep] = self._factor.solve(self._y[self._keep])
        if not np.all(np.isfinite(w)):
            raise np.linalg.LinAlgError("GPIS weights are not finite; observations degenerate")
        self._weights = w.reshape(-1, self._dim)

    def _require_fit(self) -> None:
        if self._factor is None:
            raise RuntimeError("Gpis: call fit(points, normals) before querying the model")

    # ----------------------------------------------------------------- queries
    def _eval(self, x: np.ndarray, want_grad: bool):
        """Posterior mean (M,) and optionally its gradient (M, 3) at validated queries ``x``.

        The per-chunk products are small and memory-bound: BLAS runs single-threaded here.
        """
        with single_threaded_blas():
            self._require_fit()
            if self._work is None:
                self._work = posterior.Workspace()
            f, grad = posterior.mean_and_gradient(
                self._x, self._weights, self._kernel, self.use_normals, x, want_grad, self._work
            )
            if self._prior is not None:
                m, dm = self._prior_terms(x)
                f += m
                if grad is not None:
                    grad += dm
            return f, grad

    def mean(self, x) -> np.ndarray:
        """Posterior ISP mean at queries ``x`` (M, 3, m) → (M,); > 0 inside, < 0 outside."""
        return self._eval(_as_points("x", x, allow_empty=True), want_grad=False)[0]

    def gradient(self, x) -> np.ndarray:
        """Gradient of the posterior mean at ``x`` (M, 3) → (M, 3), 1/m·m; points inwards."""
        return self._eval(_as_points("x", x, allow_empty=True), want_grad=True)[1]

    def mean_and_gradient(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Mean (M,) and gradient (M, 3) in one pass over the observations."""
        return self._eval(_as_points("x", x, allow_empty=True), want_grad=True)

    def surface_normals(self, x) -> np.ndarray:
        """Unit outward normals of the estimate at ``x``: ``−∇f/‖∇f‖`` (M, 3)."""
        g = self.gradient(x)
        length = np.linalg.norm(g, axis=1, keepdims=True)
        return -g / np.maximum(length, 1e-12)

    def variance(self, x) -> np.ndarray:
        """Posterior variance of ``f`` at ``x`` (M, 3) → (M,) (eq 3.57, derivative-augmented).

        ``var(x) = k(x, x) − k⁺*ᵀ (K⁺ + Σ)⁻¹ k⁺*``, evaluated with the stored Cholesky factor.
        Only defined for the squared-exponential kernel (see module docstring).
        """
        x = _as_points("x", x, allow_empty=True)
        self._require_fit()
        if self.kernel_name != "squared_exponential":
            raise ValueError(
                "variance: the thin-plate kernel with normals is indefinite and has no "
                "posterior variance; use kernel='squared_exponential' for variances"
            )
        L = self._factor.compact()
        with single_threaded_blas(len(L)):
            return posterior.variance(self._x, self._kernel, self.use_normals, L, x, self._keep)

    # ----------------------------------------------------------------- meshing
    def grid_values(self, bounds, resolution) -> tuple[np.ndarray, tuple, np.ndarray]:
        """Mean on a regular grid: (values (nx, ny, nz), axes, spacing (3,))."""
        return grid_values(self.mean, bounds, resolution)

    def mesh(self, bounds, resolution=40, support=None) -> trimesh.Trimesh:
        """Zero level set of the mean by marching cubes, with normals from the GP gradient.

        Args:
            bounds: (2, 3) array ``[lower corner, upper corner]`` in m.
            resolution: grid samples per axis (int or three ints, ≥ 3).
            support: optional supporting plane ``(n, d)`` (unit normal pointing away from the
                support, offset in m): the object is known to lie where ``n·x ≥ d``, so the
                estimate is cut there, ``min(f(x), n·x − d)``, and capped by the plane.

        Returns a ``trimesh.Trimesh`` whose faces wind outwards and whose vertex normals are
        ``−∇f/‖∇f‖`` (``−n`` on the cap). Raises ``ValueError`` if the surface does not cross
        the bounds.
        """
        return zero_level_mesh(self.mean, self.surface_normals, bounds, resolution, support)
