"""Growing factorisations of the GPIS covariance (block appends without a refit).

:class:`CholeskyFactor` (``A = L Lᵀ`` with growing jitter) serves the positive-definite
squared-exponential kernel; :class:`BlockLdlFactor` (block ``L D Lᵀ`` with pivoted-LU diagonal
blocks) serves the indefinite thin-plate kernel with derivative observations. Both keep their
triangular factor in a :class:`GrowingLower` buffer, so :meth:`append` writes only the new rows.
:func:`single_threaded_blas` limits BLAS to one thread for small work.
"""

from __future__ import annotations

import warnings
from contextlib import nullcontext

import numpy as np
import scipy.linalg as sla
from threadpoolctl import ThreadpoolController

THREADED_SIZE = 2048  # factorisations at least this large may use threaded BLAS
_controller: ThreadpoolController | None = None


def single_threaded_blas(size: int = 0):
    """Single-threaded BLAS for work below ``THREADED_SIZE``: small and memory-bound products
    gain nothing from threads, and threaded BLAS stalls badly when another process holds a
    core (measured: 30× slower queries)."""
    global _controller
    if size >= THREADED_SIZE:
        return nullcontext()
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")


class GrowingLower:
    """A lower-triangular n × n matrix that grows by whole row blocks.

    It sits in the top-left of a Fortran-ordered buffer with spare capacity whose unused part
    is the identity, so LAPACK works on the whole buffer without copying and growing only
    writes the new rows. A buffer marked ``shared`` (by :meth:`vhdrake.surface.gpis.Gpis.copy`)
    is duplicated before it is written.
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


class CholeskyFactor:
    """Growing Cholesky factorisation ``A = L Lᵀ`` of a symmetric positive-definite matrix."""

    def __init__(self, matrix: np.ndarray):
        L, self.jitter = self._factor(matrix)
        self.lower = GrowingLower(L)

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


class BlockLdlFactor:
    """Block LDLᵀ of a symmetric (possibly indefinite) matrix, grown block by block.

    ``A = L D Lᵀ`` with ``L`` unit lower triangular and ``D`` block diagonal; each diagonal
    block is held as a pivoted LU factorisation, so indefinite kernels (thin plate with
    derivatives) are handled. The first block is the whole initial fit.
    """

    def __init__(self, matrix: np.ndarray):
        self.jitter = 0.0
        self.blocks: list[tuple[int, tuple]] = [(0, self._lu(matrix))]  # (offset, LU of D)
        self.lower = GrowingLower(np.eye(len(matrix)), unit_diagonal=True)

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
