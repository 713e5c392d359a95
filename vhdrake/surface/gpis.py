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

Kernels
-------
Both kernels of §3.2.3 are radial, ``k(d)`` with ``d = ‖x_a − x_b‖``. Writing ``r = x_a − x_b``:

* ``∂k/∂x_a = α(d) r`` and ``∂²k/∂x_a ∂x_b = −α(d) I − β(d) r rᵀ``.
* squared exponential (eq 3.41): ``k = exp(−d²/2σ²)``, ``α = −k/σ²``, ``β = k/σ⁴``.
  (Eq 3.43 in the thesis carries a sign slip; the form here is checked against finite
  differences in the tests.)
* thin plate (eq 3.44): ``k = 2d³ − 3Rd² + R³``, ``α = 6(d − R)``, ``β = 6/d``, with ``R`` the
  largest pairwise distance of the observations times ``radius_factor`` (1 reproduces the
  thesis), at least ``radius_min``. Eq 3.45 prints ``(R + d)`` where the derivative is
  ``(d − R)``. Beyond distance R from every observation the kernel rises again, so queries
  are only meaningful within about R of the data (meshes are taken on a padded bounding box).

Prior mean: by default zero (the thesis). ``prior_mean="sphere"`` models the residual from a
smooth sphere through the data, which keeps far regions "outside" (see :class:`Gpis`).

The thin-plate kernel with derivative observations is **not positive definite**: along the pair
direction the gradient–gradient block is ``6(R − 2d)``, negative beyond ``d = R/2``. Its system is
therefore solved with a pivoted LU factorisation (block-LDLᵀ for incremental appends), and it
has no meaningful posterior variance: :meth:`Gpis.variance` raises for it. Use the
squared-exponential kernel (positive definite, Cholesky with growing jitter) wherever a
variance is needed, e.g. for GP-V exploration (eq 3.57).
"""

from __future__ import annotations

import copy
import math
import warnings
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import trimesh
from threadpoolctl import ThreadpoolController

KERNELS = ("thin_plate", "squared_exponential")
PRIOR_MEANS = ("zero", "sphere")
MIN_EXTENT = 1e-9  # m: thin-plate data extents below this count as coincident points

# Bytes of one M×N float64 work matrix per query chunk; sized to stay in a core's L2 cache.
_CHUNK_BYTES = 1 << 19
_VARIANCE_CHUNK_BYTES = 1 << 21


_THREADED_SIZE = 2048  # factorisations at least this large may use threaded BLAS
_controller: ThreadpoolController | None = None


def _single_threaded_blas(size: int = 0):
    """Single-threaded BLAS for work below ``_THREADED_SIZE``: small and memory-bound products
    gain nothing from threads, and threaded BLAS stalls badly when another process holds a
    core (measured: 30× slower queries)."""
    global _controller
    if size >= _THREADED_SIZE:
        return nullcontext()
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")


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


@dataclass(frozen=True, kw_only=True)
class RadialKernel:
    """A radial kernel ``k(d)`` with the two scalars that give its derivatives.

    ``name`` is ``"squared_exponential"`` (``scale`` = σ, m) or ``"thin_plate"`` (``scale`` = R, m).
    """

    name: str
    scale: float

    def prior_variance(self) -> float:
        """k(x, x): 1 for SE; R³ for thin plate."""
        return 1.0 if self.name == "squared_exponential" else self.scale**3

    def terms(self, sq_dist: np.ndarray):
        """(k, α, β) for squared distances; β at d = 0 is returned as 0 where it is singular."""
        if self.name == "squared_exponential":
            inv = 1.0 / (self.scale * self.scale)
            k = np.exp(-0.5 * inv * sq_dist)
            return k, -inv * k, inv * inv * k
        R = self.scale
        d = np.sqrt(sq_dist)
        k = d * d * (2.0 * d - 3.0 * R) + R**3
        with np.errstate(divide="ignore"):
            beta = np.where(d > 0.0, 6.0 / np.where(d > 0.0, d, 1.0), 0.0)
        return k, 6.0 * (d - R), beta

    def value_covariance(self, x_obs: np.ndarray, xq: np.ndarray, with_grad: bool) -> np.ndarray:
        """Covariance of observations at ``x_obs`` with values f(xq): (N·D, M), D = 4 or 1."""
        r = [x_obs[:, None, i] - xq[None, :, i] for i in range(3)]
        k, alpha, _ = self.terms(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        if not with_grad:
            return k
        out = np.empty((len(x_obs), 4, len(xq)))
        out[:, 0] = k
        for i in range(3):
            np.multiply(alpha, r[i], out=out[:, 1 + i])  # cov(∂f(x_i), f(xq))
        return out.reshape(len(x_obs) * 4, len(xq))

    def joint_covariance(self, xa: np.ndarray, xb: np.ndarray, with_grad: bool) -> np.ndarray:
        """Covariance between observations at ``xa`` and ``xb``, shape (Na·D, Nb·D).

        D = 4 with gradients (``[f, ∂x, ∂y, ∂z]`` per point, eq 3.28), else 1.
        """
        r = [xa[:, None, i] - xb[None, :, i] for i in range(3)]
        k, alpha, beta = self.terms(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        if not with_grad:
            return k
        na, nb = k.shape
        out = np.empty((na, 4, nb, 4))
        out[:, 0, :, 0] = k
        for n in range(3):
            g = alpha * r[n]  # ∂k/∂x_a,n
            out[:, 1 + n, :, 0] = g  # cov(∂f(a), f(b))
            out[:, 0, :, 1 + n] = -g  # cov(f(a), ∂f(b)) = ∂k/∂x_b,n
            br = beta * r[n]
            for m in range(n, 3):
                h = br * r[m]  # −∂²k/∂x_a,n ∂x_b,m without the diagonal term
                if m == n:
                    h += alpha
                np.negative(h, out=out[:, 1 + n, :, 1 + m])
                if m != n:
                    out[:, 1 + m, :, 1 + n] = out[:, 1 + n, :, 1 + m]
        return out.reshape(na * 4, nb * 4)


class _GrowingLower:
    """A lower-triangular n × n matrix that grows by whole row blocks.

    It sits in the top-left of a Fortran-ordered buffer with spare capacity whose unused part
    is the identity, so LAPACK works on the whole buffer without copying and growing only
    writes the new rows. A buffer marked ``shared`` (by :meth:`Gpis.copy`) is duplicated
    before it is written.
    """

    def __init__(self, L: np.ndarray, unit_diagonal: bool = False):
        self.unit_diagonal = unit_diagonal
        self.size = 0
        self.buf = np.zeros((0, 0), order="F")
        self._reserve(len(L))
        self.buf[: len(L), : len(L)] = L
        self.size = len(L)

    @property
    def matrix(self) -> np.ndarray:
        return self.buf[: self.size, : self.size]

    def _reserve(self, need: int) -> None:
        cap = need + max(64, need // 4)
        buf = np.zeros((cap, cap), order="F")
        buf[: self.size, : self.size] = self.matrix
        idx = np.arange(self.size, cap)
        buf[idx, idx] = 1.0
        self.buf, self.shared = buf, False

    def grow(self, rows: np.ndarray, diag: np.ndarray) -> None:
        """Append rows ``[rows, diag]`` (m × n and m × m lower)."""
        n, m = self.size, len(diag)
        if self.shared or n + m > len(self.buf):
            self._reserve(n + m)
        self.buf[n : n + m, :n] = rows
        self.buf[n : n + m, n : n + m] = diag
        self.size = n + m

    def solve(self, rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        """``L⁻¹ rhs`` (or ``L⁻ᵀ rhs`` with ``trans="T"``) for rhs with ``size`` rows."""
        padded = np.zeros((len(self.buf),) + rhs.shape[1:], order="F")
        padded[: len(rhs)] = rhs
        out = sla.solve_triangular(
            self.buf,
            padded,
            lower=True,
            trans=trans,
            unit_diagonal=self.unit_diagonal,
            check_finite=False,
            overwrite_b=True,
        )
        return out[: self.size]


class _CholeskyFactor:
    """Growing Cholesky factorisation ``A = L Lᵀ`` of a symmetric positive-definite matrix."""

    def __init__(self, matrix: np.ndarray):
        L, self.jitter = self._factor(matrix)
        self.lower = _GrowingLower(L)

    @property
    def L(self) -> np.ndarray:
        return self.lower.matrix

    @staticmethod
    def _factor(matrix: np.ndarray) -> tuple[np.ndarray, float]:
        scale = float(np.mean(np.abs(np.diag(matrix)))) or 1.0
        jitter = 0.0
        for _ in range(12):
            m = matrix if jitter == 0.0 else matrix + jitter * np.eye(len(matrix))
            # The matrix is symmetric: its transpose is the Fortran-ordered view LAPACK wants.
            L, info = sla.lapack.dpotrf(m.T, lower=1, clean=1, overwrite_a=0)
            if info == 0:
                return L, jitter
            jitter = scale * 1e-12 if jitter == 0.0 else jitter * 10.0
        raise np.linalg.LinAlgError(
            "GPIS covariance is not positive definite even with jitter "
            f"{jitter:.3g}; check for NaN or enormous observations"
        )

    def append(self, cross: np.ndarray, block: np.ndarray) -> None:
        """Extend the factor of ``A`` to that of ``[[A, cross], [crossᵀ, block]]``."""
        l21 = self.lower.solve(cross).T
        l22, jitter = self._factor(block - l21 @ l21.T)
        self.jitter = max(self.jitter, jitter)
        self.lower.grow(l21, l22)

    def solve(self, y: np.ndarray) -> np.ndarray:
        """``A⁻¹ y``."""
        return self.lower.solve(self.lower.solve(y), trans="T")

    def compact(self) -> np.ndarray:
        """A contiguous copy of ``L`` for many solves in a row."""
        return np.asfortranarray(self.L)


class _BlockLdlFactor:
    """Block LDLᵀ of a symmetric (possibly indefinite) matrix, grown block by block.

    ``A = L D Lᵀ`` with ``L`` unit lower triangular and ``D`` block diagonal; each diagonal
    block is held as a pivoted LU factorisation, so indefinite kernels (thin plate with
    derivatives) are handled. The first block is the whole initial fit.
    """

    def __init__(self, matrix: np.ndarray):
        self.jitter = 0.0
        self.blocks: list[tuple[int, tuple]] = [(0, self._lu(matrix))]  # (offset, LU of D)
        self.lower = _GrowingLower(np.eye(len(matrix)), unit_diagonal=True)

    def _lu(self, matrix: np.ndarray):
        scale = float(np.max(np.abs(matrix))) or 1.0
        jitter = 0.0
        for _ in range(12):
            m = matrix if jitter == 0.0 else matrix + jitter * np.eye(len(matrix))
            with warnings.catch_warnings():  # singularity is detected below, via rcond
                warnings.simplefilter("ignore", sla.LinAlgWarning)
                lu = sla.lu_factor(m, check_finite=False)
            anorm = float(np.max(np.sum(np.abs(m), axis=0)))
            rcond, _ = sla.lapack.dgecon(lu[0], anorm)
            if np.isfinite(rcond) and rcond > 1e-14:
                self.jitter = max(self.jitter, jitter)
                return lu
            jitter = scale * 1e-12 if jitter == 0.0 else jitter * 10.0
        raise np.linalg.LinAlgError("GPIS thin-plate system is singular even with jitter")

    def _l_solve(self, rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        if len(self.blocks) == 1:  # L is still the identity
            return rhs
        return self.lower.solve(rhs, trans=trans)

    def _d_solve(self, z: np.ndarray) -> np.ndarray:
        out = np.empty_like(z)
        bounds = [off for off, _ in self.blocks] + [len(z)]
        for (off, lu), end in zip(self.blocks, bounds[1:], strict=True):
            out[off:end] = sla.lu_solve(lu, z[off:end], check_finite=False)
        return out

    def append(self, cross: np.ndarray, block: np.ndarray) -> None:
        z = self._l_solve(cross)
        l_new = self._d_solve(z).T  # (m, n): (D⁻¹ L⁻¹ cross)ᵀ
        schur = block - l_new @ z
        n = self.lower.size
        self.lower.grow(l_new, np.eye(len(block)))
        self.blocks = self.blocks + [(n, self._lu(0.5 * (schur + schur.T)))]

    def solve(self, y: np.ndarray) -> np.ndarray:
        return self._l_solve(self._d_solve(self._l_solve(y)), trans="T")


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
        self._work: list | None = None  # query scratch matrices, reused across calls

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
        R = max(self.radius_factor * _max_pairwise_distance(points), self.radius_min)
        if R < MIN_EXTENT:
            raise ValueError(
                "points: the thin-plate kernel needs observations spanning a non-zero extent "
                f"(they span {R:.3g} m, less than {MIN_EXTENT} m: all points coincide)"
            )
        return RadialKernel(name=self.kernel_name, scale=R)

    def _new_factor(self, matrix: np.ndarray):
        if self.kernel_name == "squared_exponential":
            return _CholeskyFactor(matrix)
        return _BlockLdlFactor(matrix)

    def fit(self, points, normals=None, inside_point=None) -> Gpis:
        """Fit to contacts ``points`` (N, 3, m) with outward unit ``normals`` (N, 3).

        ``normals`` is required with ``use_normals=True`` and ignored otherwise.
        ``inside_point`` (3,), m: without normals, the +1 anchor (default: the contacts'
        centroid, which only lies inside for contacts around a closed object). Returns self.
        """
        points = _as_points("points", points)
        if inside_point is not None:
            inside_point = _as_points("inside_point", inside_point)[0]
        normals = _as_unit_normals(normals, len(points)) if self.use_normals else None
        self._prior = None
        if self.prior_mean == "sphere":
            c = points.mean(axis=0)
            r0 = max(float(np.mean(np.linalg.norm(points - c, axis=1))), 1e-3)
            self._prior = (c, r0)
        x, values = points, np.zeros(len(points))
        if not self.use_normals:
            ax, ay = self._anchors(points, inside_point)
            x, values = np.vstack([points, ax]), np.concatenate([values, ay])
        y = self._observations(x, values, normals)
        self._kernel = self._make_kernel(x)
        K = self._kernel.joint_covariance(x, x, self.use_normals)
        K[np.diag_indices_from(K)] += self._noise_diag(len(x))
        with _single_threaded_blas(len(K)):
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
            extent = _max_pairwise_distance(np.vstack([self._x, points]))
            if max(self.radius_factor * extent, self.radius_min) > self._kernel.scale * (
                1.0 + 1e-9
            ):
                all_normals = np.vstack([self._normals, normals]) if self.use_normals else None
                return self.fit(
                    np.vstack([self._contacts, points]),
                    all_normals,
                    inside_point=self._inside_point,
                )
        y_new = self._observations(points, np.zeros(len(points)), normals)
        cross = self._kernel.joint_covariance(self._x, points, self.use_normals)
        block = self._kernel.joint_covariance(points, points, self.use_normals)
        block[np.diag_indices_from(block)] += self._noise_diag(len(points))
        with _single_threaded_blas(len(cross) + len(block)):
            self._factor.append(cross, block)
            self._x = np.vstack([self._x, points])
            self._y = np.concatenate([self._y, y_new])
            self._contacts = np.vstack([self._contacts, points])
            if self.use_normals:
                self._normals = np.vstack([self._normals, normals])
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
        w = self._factor.solve(self._y)
        if not np.all(np.isfinite(w)):
            raise np.linalg.LinAlgError("GPIS weights are not finite; observations degenerate")
        self._weights = w.reshape(-1, self._dim)

    def _require_fit(self) -> None:
        if self._factor is None:
            raise RuntimeError("Gpis: call fit(points, normals) before querying the model")

    # ----------------------------------------------------------------- queries
    def _chunk_rows(self) -> int:
        return max(16, _CHUNK_BYTES // (8 * max(1, len(self._x))))

    def _chunks(self, m: int):
        rows = self._chunk_rows()
        for start in range(0, m, rows):
            yield slice(start, min(m, start + rows))

    def _eval(self, x: np.ndarray, want_grad: bool):
        """Posterior mean (M,) and optionally its gradient (M, 3) at validated queries ``x``.

        The per-chunk products are small and memory-bound: BLAS runs single-threaded here.
        """
        with _single_threaded_blas():
            return self._eval_chunks(x, want_grad)

    def _eval_chunks(self, x: np.ndarray, want_grad: bool):
        self._require_fit()
        X, W = self._x, self._weights
        kern = self._kernel
        m = len(x)
        f = np.empty(m)
        grad = np.empty((m, 3)) if want_grad else None
        w0 = np.ascontiguousarray(W[:, 0])
        # Centre coordinates so the expanded squared distances lose no precision.
        origin = X.mean(axis=0)
        Xc = X - origin
        xq = x - origin
        xsq = np.einsum("ij,ij->i", Xc, Xc)
        if self.use_normals:
            Wg = np.ascontiguousarray(W[:, 1:])
            c = np.einsum("ij,ij->i", Xc, Wg)  # x_i · w_i
        if kern.name == "squared_exponential":
            terms = self._se_terms(Xc, xsq, w0, c if self.use_normals else None)
            # Query rows [q, ‖q‖², 1]: the exponent is one product with terms["A"].
            qa = np.column_stack([xq, np.einsum("ij,ij->i", xq, xq), np.ones(m)])
            for sl in self._chunks(m):
                self._eval_se_chunk(qa[sl], terms, f[sl], None if grad is None else grad[sl])
            return self._add_prior(x, f, grad)
        for sl in self._chunks(m):
            q = xq[sl]
            qsq = np.einsum("ij,ij->i", q, q)
            sq = np.maximum(qsq[:, None] + xsq[None, :] - 2.0 * (q @ Xc.T), 0.0)
            k, alpha, beta = kern.terms(sq)
            if not self.use_normals:
                f[sl] = k @ w0
                if want_grad:
                    aw = alpha * w0
                    grad[sl] = q * aw.sum(axis=1)[:, None] - aw @ Xc
                continue
            s = q @ Wg.T - c[None, :]
            f[sl] = k @ w0 - np.einsum("ij,ij->i", alpha, s)
            if want_grad:
                C = alpha * w0 - beta * s
                grad[sl] = q * C.sum(axis=1)[:, None] - C @ Xc - alpha @ Wg
        return self._add_prior(x, f, grad)

    def _add_prior(self, x, f, grad):
        if self._prior is not None:
            m, dm = self._prior_terms(x)
            f += m
            if grad is not None:
                grad += dm
        return f, grad

    def _workspace(self, slot: int, rows: int) -> np.ndarray:
        """Reusable (rows, N) scratch matrices: fresh pages are costly, so chunks reuse them."""
        n = len(self._x)
        work = self._work if self._work is not None else [None, None]
        buf = work[slot]
        if buf is None or buf.shape[1] != n or buf.shape[0] < rows:
            buf = work[slot] = np.empty((max(rows, self._chunk_rows()), n))
        self._work = work
        return buf[:rows]

    def _se_terms(self, Xc, xsq, w0, c):
        """Per-model matrices that turn the SE query into a few products (see _eval_se_chunk)."""
        inv = 1.0 / (self._kernel.scale * self._kernel.scale)
        n = len(Xc)
        # Exponent −‖q − x_i‖²/2σ² = [q, ‖q‖², 1] · [x_i/σ², −1/2σ², −‖x_i‖²/2σ²].
        A = np.vstack([Xc.T * inv, np.full((1, n), -0.5 * inv), (-0.5 * inv) * xsq[None, :]])
        if c is None:
            return dict(inv=inv, A=A, KW=np.column_stack([w0, w0[:, None] * Xc]))
        Wg = self._weights[:, 1:]
        return dict(
            inv=inv,
            A=A,
            KW=np.column_stack([w0 - inv * c, Wg]),
            # P = [q, ‖q‖², 1] · B: the ‖q‖² row is zero.
            B=np.vstack([Wg.T * inv * inv, np.zeros((1, n)), (inv * w0 - inv * inv * c)[None, :]]),
            X1=np.column_stack([Xc, np.ones(n)]),
        )

    def _eval_se_chunk(self, qa, t, f_out, grad_out) -> None:
        """Squared-exponential mean (and gradient) for one chunk, written into the outputs.

        With α = −k/σ², β = k/σ⁴ (module docstring) and s_i = q·w_i − c_i, c_i = x_i·w_i:
        ``f = K(w0 − c/σ²) + q·(K W)/σ²`` and ``∇f = Σ_i C_i r_i + K W/σ²`` with
        ``C = α w0 − β s = −K ∘ P``, ``P = [q, 1] B = w0/σ² + s/σ⁴``. The M×N passes are the
        exponent product, one ``exp``, ``P`` and ``K ∘ P``; everything else is a thin product.
        """
        inv = t["inv"]
        rows = len(qa)
        q = qa[:, :3]
        K = self._workspace(0, rows)
        np.matmul(qa, t["A"], out=K)
        np.exp(K, out=K)
        KW = K @ t["KW"]
        if "B" not in t:  # without normals: f = K w0, ∇f = −(q f − K (w0 x_i))/σ²
            f_out[:] = KW[:, 0]
            if grad_out is not None:
                grad_out[:] = -inv * (q * KW[:, :1] - KW[:, 1:])
            return
        f_out[:] = KW[:, 0] + inv * np.einsum("ij,ij->i", q, KW[:, 1:])
        if grad_out is not None:
            P = self._workspace(1, rows)
            np.matmul(qa, t["B"], out=P)
            np.multiply(P, K, out=P)
            PX = P @ t["X1"]
            grad_out[:] = PX[:, :3] - q * PX[:, 3:4] + inv * KW[:, 1:]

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
        out = np.empty(len(x))
        prior = self._kernel.prior_variance()
        L = self._factor.compact()
        with _single_threaded_blas(len(L)):
            return self._variance_chunks(x, L, out, prior)

    def _variance_chunks(self, x, L, out, prior) -> np.ndarray:
        # Each chunk streams the whole factor L once: wider chunks (about 2 MB of
        # cross-covariances) than the cache-sized query chunks, narrower than would page-fault.
        cols = max(16, _VARIANCE_CHUNK_BYTES // (8 * len(L)))
        for start in range(0, len(x), cols):
            sl = slice(start, min(len(x), start + cols))
            kstar = self._kernel.value_covariance(self._x, x[sl], self.use_normals)
            v = sla.solve_triangular(L, kstar, lower=True, check_finite=False)
            out[sl] = prior - np.einsum("ij,ij->j", v, v)
        return np.maximum(out, 0.0)

    # ----------------------------------------------------------------- meshing
    def grid_values(self, bounds, resolution) -> tuple[np.ndarray, tuple, np.ndarray]:
        """Mean on a regular grid: (values (nx, ny, nz), axes, spacing (3,))."""
        lo, hi, shape = _grid_spec(bounds, resolution)
        axes = tuple(np.linspace(lo[i], hi[i], shape[i]) for i in range(3))
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        values = self.mean(pts).reshape(shape)
        spacing = (hi - lo) / (np.asarray(shape) - 1)
        return values, axes, spacing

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
        from skimage.measure import marching_cubes

        values, axes, spacing = self.grid_values(bounds, resolution)
        if support is not None:
            n, d = _support_plane(support)
            grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
            values = np.minimum(values, grid @ n - d)
        if not (values.min() < 0.0 < values.max()):
            raise ValueError(
                "bounds: the estimated surface (f = 0) does not pass through the grid "
                f"(f ranges over [{values.min():.3g}, {values.max():.3g}])"
            )
        verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=tuple(spacing))
        verts += np.array([axes[0][0], axes[1][0], axes[2][0]])
        normals = self.surface_normals(verts)
        if support is not None:  # vertices on the cap face the support
            on_cap = verts @ n - d < 0.5 * float(np.min(spacing))
            cap_wins = (verts @ n - d) < self.mean(verts)
            normals[on_cap & cap_wins] = -n
        mesh = trimesh.Trimesh(verts, faces, vertex_normals=normals, process=False)
        # Orient faces outwards: face normals must agree with the GP's outward normals.
        if (
            len(faces)
            and np.sum(np.einsum("ij,ij->i", mesh.face_normals, _face_mean(normals, faces))) < 0
        ):
            mesh = trimesh.Trimesh(verts, faces[:, ::-1], vertex_normals=normals, process=False)
        return mesh


def _support_plane(support) -> tuple[np.ndarray, float]:
    try:
        n, d = support
        n = np.asarray(n, dtype=np.float64).reshape(3)
        d = float(d)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"support: expected a plane (unit normal (3,), offset m), got {support!r}"
        ) from err
    if not (np.all(np.isfinite(n)) and np.isfinite(d)) or np.linalg.norm(n) < 1e-9:
        raise ValueError(
            f"support: expected a finite plane with a non-zero normal, got {support!r}"
        )
    length = float(np.linalg.norm(n))
    return n / length, d / length


def _face_mean(vertex_values: np.ndarray, faces: np.ndarray) -> np.ndarray:
    return vertex_values[faces].mean(axis=1)


def _grid_spec(bounds, resolution):
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (2, 3) or not np.all(np.isfinite(b)):
        raise ValueError(f"bounds: expected a finite (2, 3) array [lower, upper], got {b.shape}")
    lo, hi = b
    if np.any(hi <= lo):
        raise ValueError("bounds: upper corner must exceed the lower corner on every axis")
    res = np.broadcast_to(np.asarray(resolution), (3,))
    if not np.all(np.equal(np.mod(res, 1), 0)) or np.any(res < 3):
        raise ValueError(f"resolution: expected integer samples per axis ≥ 3, got {resolution}")
    return lo, hi, tuple(int(r) for r in res)


def _max_pairwise_distance(points: np.ndarray) -> float:
    """Largest distance between any two points (the data extent of eq 3.44)."""
    if len(points) < 2:
        return 0.0
    if len(points) > 64:
        try:
            from scipy.spatial import ConvexHull

            points = points[ConvexHull(points).vertices]
        except Exception:  # degenerate (flat) sets: fall back to all points
            pass
    from scipy.spatial.distance import pdist

    return float(pdist(points).max())
