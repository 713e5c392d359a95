"""Chunked evaluation of a fitted GPIS posterior: mean, gradient and variance.

The model (:class:`vhdrake.surface.gpis.Gpis`) hands over its observation locations ``X``
(N, 3, m), weights ``W`` (N, D) with D = 4 (``[w0, w1, w2, w3]``, with normals) or 1, and its
kernel. Queries are evaluated in chunks whose M×N work matrices stay in a core's cache; the
returned mean excludes the model's prior mean. Kernel terms as in :mod:`vhdrake.surface.kernels`.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.linalg as sla

from vhdrake.surface.kernels import RadialKernel

# Bytes of one M×N float64 work matrix per query chunk; sized to stay in a core's L2 cache.
QUERY_CHUNK_BYTES = 1 << 19
_VARIANCE_CHUNK_BYTES = 1 << 21


def chunk_rows(n_obs: int) -> int:
    """Query rows per chunk for ``n_obs`` observation points."""
    return max(16, QUERY_CHUNK_BYTES // (8 * max(1, n_obs)))


def _chunks(m: int, rows: int):
    for start in range(0, m, rows):
        yield slice(start, min(m, start + rows))


class Workspace:
    """Reusable (rows, N) scratch matrices: fresh pages are costly, so chunks reuse them."""

    def __init__(self):
        self._bufs: list[np.ndarray | None] = [None, None]

    def matrix(self, slot: int, rows: int, n: int) -> np.ndarray:
        buf = self._bufs[slot]
        if buf is None or buf.shape[1] != n or buf.shape[0] < rows:
            buf = self._bufs[slot] = np.empty((max(rows, chunk_rows(n)), n))
        return buf[:rows]


def mean_and_gradient(
    X: np.ndarray,
    W: np.ndarray,
    kern: RadialKernel,
    use_normals: bool,
    x: np.ndarray,
    want_grad: bool,
    work: Workspace,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Posterior mean (M,) without the prior and optionally its gradient (M, 3) at ``x``."""
    m = len(x)
    f = np.empty(m)
    grad = np.empty((m, 3)) if want_grad else None
    w0 = np.ascontiguousarray(W[:, 0])
    # Centre coordinates so the expanded squared distances lose no precision.
    origin = X.mean(axis=0)
    Xc = X - origin
    xq = x - origin
    xsq = np.einsum("ij,ij->i", Xc, Xc)
    if use_normals:
        Wg = np.ascontiguousarray(W[:, 1:])
        c = np.einsum("ij,ij->i", Xc, Wg)  # x_i · w_i
    if kern.name == "thin_plate" and not want_grad:
        WgT = np.ascontiguousarray(W[:, 1:].T) if use_normals else np.zeros((3, 0))
        cc = c if use_normals else np.zeros(0)
        _thin_plate_mean(np.ascontiguousarray(Xc.T), w0, WgT, cc, kern.scale, xq, f)
        return f, None
    rows = chunk_rows(len(X))
    if kern.name == "squared_exponential":
        terms = _se_terms(kern, W, Xc, xsq, w0, c if use_normals else None)
        # Query rows [q, ‖q‖², 1]: the exponent is one product with terms["A"].
        qa = np.column_stack([xq, np.einsum("ij,ij->i", xq, xq), np.ones(m)])
        for sl in _chunks(m, rows):
            _se_chunk(qa[sl], terms, work, f[sl], None if grad is None else grad[sl])
        return f, grad
    for sl in _chunks(m, rows):
        q = xq[sl]
        qsq = np.einsum("ij,ij->i", q, q)
        sq = np.maximum(qsq[:, None] + xsq[None, :] - 2.0 * (q @ Xc.T), 0.0)
        k, alpha, beta = kern.terms(sq, with_beta=want_grad and use_normals)
        if not use_normals:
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
    return f, grad


@numba.njit(cache=True, nogil=True, fastmath={"reassoc", "contract", "nsz", "arcp"})
def _thin_plate_mean(XT, w0, WgT, c, R, xq, out):  # pragma: no cover (compiled)
    """Thin-plate posterior mean at queries ``xq`` (M, 3) into ``out`` (M,), one fused pass
    over the N observations per query: ``Σ_i k(d_i) w0_i − α(d_i) s_i`` with
    ``s_i = q·w_i − c_i``. ``XT`` (3, N): centred observation points (as in
    :func:`mean_and_gradient`); ``WgT`` (3, N) and ``c`` (N,): the gradient weights and
    ``x_i·w_i`` (both empty without normals)."""
    n = XT.shape[1]
    normals = WgT.shape[1] == n
    R3 = R * R * R
    for m in range(xq.shape[0]):
        q0, q1, q2 = xq[m, 0], xq[m, 1], xq[m, 2]
        acc = 0.0
        if normals:
            for i in range(n):
                dx, dy, dz = q0 - XT[0, i], q1 - XT[1, i], q2 - XT[2, i]
                d = np.sqrt(dx * dx + dy * dy + dz * dz)
                s = q0 * WgT[0, i] + q1 * WgT[1, i] + q2 * WgT[2, i] - c[i]
                acc += (d * d * (2.0 * d - 3.0 * R) + R3) * w0[i] - 6.0 * (d - R) * s
        else:
            for i in range(n):
                dx, dy, dz = q0 - XT[0, i], q1 - XT[1, i], q2 - XT[2, i]
                d = np.sqrt(dx * dx + dy * dy + dz * dz)
                acc += (d * d * (2.0 * d - 3.0 * R) + R3) * w0[i]
        out[m] = acc
    return out


def _se_terms(kern: RadialKernel, W, Xc, xsq, w0, c):
    """Per-model matrices that turn the SE query into a few products (see _se_chunk)."""
    inv = 1.0 / (kern.scale * kern.scale)
    n = len(Xc)
    # Exponent −‖q − x_i‖²/2σ² = [q, ‖q‖², 1] · [x_i/σ², −1/2σ², −‖x_i‖²/2σ²].
    A = np.vstack([Xc.T * inv, np.full((1, n), -0.5 * inv), (-0.5 * inv) * xsq[None, :]])
    if c is None:
        return dict(inv=inv, A=A, KW=np.column_stack([w0, w0[:, None] * Xc]))
    Wg = W[:, 1:]
    return dict(
        inv=inv,
        A=A,
        KW=np.column_stack([w0 - inv * c, Wg]),
        # P = [q, ‖q‖², 1] · B: the ‖q‖² row is zero.
        B=np.vstack([Wg.T * inv * inv, np.zeros((1, n)), (inv * w0 - inv * inv * c)[None, :]]),
        X1=np.column_stack([Xc, np.ones(n)]),
    )


def _se_chunk(qa, t, work: Workspace, f_out, grad_out) -> None:
    """Squared-exponential mean (and gradient) for one chunk, written into the outputs.

    With α = −k/σ², β = k/σ⁴ (:mod:`vhdrake.surface.kernels`) and s_i = q·w_i − c_i,
    c_i = x_i·w_i: ``f = K(w0 − c/σ²) + q·(K W)/σ²`` and ``∇f = Σ_i C_i r_i + K W/σ²`` with
    ``C = α w0 − β s = −K ∘ P``, ``P = [q, 1] B = w0/σ² + s/σ⁴``. The M×N passes are the
    exponent product, one ``exp``, ``P`` and ``K ∘ P``; everything else is a thin product.
    """
    inv = t["inv"]
    rows, n = len(qa), t["A"].shape[1]
    q = qa[:, :3]
    K = work.matrix(0, rows, n)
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
        P = work.matrix(1, rows, n)
        np.matmul(qa, t["B"], out=P)
        np.multiply(P, K, out=P)
        PX = P @ t["X1"]
        grad_out[:] = PX[:, :3] - q * PX[:, 3:4] + inv * KW[:, 1:]


def variance(
    X: np.ndarray,
    kern: RadialKernel,
    use_normals: bool,
    L: np.ndarray,
    x: np.ndarray,
    keep: np.ndarray | None = None,
) -> np.ndarray:
    """``k(x, x) − k*ᵀ (L Lᵀ)⁻¹ k*`` at ``x`` (M, 3) for the Cholesky factor ``L``, (M,).

    ``keep``: the rows of the joint system that ``L`` factors (None: all)."""
    out = np.empty(len(x))
    prior = kern.prior_variance()
    # Each chunk streams the whole factor L once: wider chunks (about 2 MB of
    # cross-covariances) than the cache-sized query chunks, narrower than would page-fault.
    cols = max(16, _VARIANCE_CHUNK_BYTES // (8 * len(L)))
    for start in range(0, len(x), cols):
        sl = slice(start, min(len(x), start + cols))
        kstar = kern.value_covariance(X, x[sl], use_normals)
        if keep is not None:
            kstar = kstar[keep]
        v = sla.solve_triangular(L, kstar, lower=True, check_finite=False)
        out[sl] = prior - np.einsum("ij,ij->j", v, v)
    return np.maximum(out, 0.0)
