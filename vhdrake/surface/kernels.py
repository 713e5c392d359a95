"""Radial GPIS kernels with their derivative blocks (thesis §3.2.3).

Both kernels are radial, ``k(d)`` with ``d = ‖x_a − x_b‖``. Writing ``r = x_a − x_b``:

* ``∂k/∂x_a = α(d) r`` and ``∂²k/∂x_a ∂x_b = −α(d) I − β(d) r rᵀ``.
* squared exponential (eq 3.41): ``k = exp(−d²/2σ²)``, ``α = −k/σ²``, ``β = k/σ⁴``.
  (Eq 3.43 in the thesis carries a sign slip; the form here is checked against finite
  differences in the tests.)
* thin plate (eq 3.44): ``k = 2d³ − 3Rd² + R³``, ``α = 6(d − R)``, ``β = 6/d``, with ``R`` the
  largest pairwise distance of the observations (:func:`max_pairwise_distance`) times the
  model's ``radius_factor`` (1 reproduces the thesis), at least its ``radius_min``. Eq 3.45
  prints ``(R + d)`` where the derivative is ``(d − R)``. Beyond distance R from every
  observation the kernel rises again, so queries are only meaningful within about R of the
  data.

The thin-plate kernel with derivative observations is **not positive definite**: along the pair
direction the gradient–gradient block is ``6(R − 2d)``, negative beyond ``d = R/2`` (see
:mod:`vhdrake.surface.factorization` for how each system is solved). Distances in m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

KERNELS = ("thin_plate", "squared_exponential")
MIN_EXTENT = 1e-9  # m: thin-plate data extents below this count as coincident points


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

    def terms(self, sq_dist: np.ndarray, with_beta: bool = True):
        """(k, α, β) for squared distances; β at d = 0 is returned as 0 where it is singular,
        and β is None without ``with_beta``."""
        if self.name == "squared_exponential":
            inv = 1.0 / (self.scale * self.scale)
            k = np.exp(-0.5 * inv * sq_dist)
            return k, -inv * k, inv * inv * k if with_beta else None
        R = self.scale
        d = np.sqrt(sq_dist)
        k = d * d * (2.0 * d - 3.0 * R) + R**3
        if not with_beta:
            return k, 6.0 * (d - R), None
        with np.errstate(divide="ignore"):
            beta = np.where(d > 0.0, 6.0 / np.where(d > 0.0, d, 1.0), 0.0)
        return k, 6.0 * (d - R), beta

    def value_covariance(self, x_obs: np.ndarray, xq: np.ndarray, with_grad: bool) -> np.ndarray:
        """Covariance of observations at ``x_obs`` with values f(xq): (N·D, M), D = 4 or 1."""
        r = [x_obs[:, None, i] - xq[None, :, i] for i in range(3)]
        k, alpha, _ = self.terms(r[0] * r[0] + r[1] * r[1] + r[2] * r[2], with_beta=False)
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
        if with_grad:
            xa, xb = np.ascontiguousarray(xa, dtype=float), np.ascontiguousarray(xb, dtype=float)
            out = np.empty((len(xa), 4, len(xb), 4))
            se = self.name == "squared_exponential"
            p = 1.0 / (self.scale * self.scale) if se else float(self.scale**3)
            _joint_with_gradients(xa, xb, se, float(self.scale), p, out)
            return out.reshape(len(xa) * 4, len(xb) * 4)
        r = [xa[:, None, i] - xb[None, :, i] for i in range(3)]
        return self.terms(r[0] * r[0] + r[1] * r[1] + r[2] * r[2], with_beta=False)[0]


@numba.njit(cache=True, nogil=True)
def _joint_with_gradients(xa, xb, se, scale, p, out):  # pragma: no cover (compiled)
    """The joint covariance with gradients into ``out`` (Na, 4, Nb, 4) in one pass, with the
    operations of :meth:`RadialKernel.terms` in the same order (so the same values):
    ``∂k/∂x_a = α r`` and ``−∂²k/∂x_a ∂x_b = α I + β r rᵀ`` (module docstring).
    ``se``: squared exponential (``p`` = 1/σ²), else thin plate (``scale`` = R, ``p`` = R³)."""
    for a in range(xa.shape[0]):
        for b in range(xb.shape[0]):
            r0, r1, r2 = xa[a, 0] - xb[b, 0], xa[a, 1] - xb[b, 1], xa[a, 2] - xb[b, 2]
            sq = r0 * r0 + r1 * r1 + r2 * r2
            if se:
                k = np.exp(-0.5 * p * sq)
                alpha, beta = -p * k, p * p * k
            else:
                d = np.sqrt(sq)
                k = d * d * (2.0 * d - 3.0 * scale) + p
                alpha, beta = 6.0 * (d - scale), 6.0 / d if d > 0.0 else 0.0
            out[a, 0, b, 0] = k
            r = (r0, r1, r2)
            for n in range(3):
                g = alpha * r[n]
                out[a, 1 + n, b, 0] = g  # cov(∂f(a), f(b))
                out[a, 0, b, 1 + n] = -g  # cov(f(a), ∂f(b))
                br = beta * r[n]
                for m in range(n, 3):
                    h = br * r[m]
                    if m == n:
                        h += alpha
                    out[a, 1 + n, b, 1 + m] = -h
                    out[a, 1 + m, b, 1 + n] = -h
    return out


def max_pairwise_distance(points: np.ndarray) -> float:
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
