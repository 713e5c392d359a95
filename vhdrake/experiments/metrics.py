"""Evaluation metrics against ground truth (used by benchmarks, never by the planners)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from vhdrake import objects


@dataclass(frozen=True)
class SurfaceError:
    """Symmetric surface error between an estimate and the ground truth.

    rmse: RMS of point-to-mesh distances, both directions pooled, m.
    normal_rmse_deg: RMS angle between the estimate's and the true face normals at the
        closest-point pairs, degrees.
    hausdorff: largest point-to-mesh distance seen in the samples, m.
    """

    rmse: float
    normal_rmse_deg: float
    hausdorff: float


def surface_error(
    estimate: trimesh.Trimesh, truth, n_samples: int = 5000, seed: int = 0
) -> SurfaceError:
    """Compare meshes by sampling ``n_samples`` points on each and finding closest points.

    ``truth`` is an ``ObjectModel`` or ``trimesh.Trimesh`` in the same frame as ``estimate``.
    """
    if estimate is None or len(estimate.faces) == 0:
        raise ValueError("estimate: expected a non-empty mesh")
    rng = np.random.default_rng(seed)
    p_est, n_est = objects.sample_surface(estimate, n_samples, rng)
    p_gt, n_gt = objects.sample_surface(truth, n_samples, rng)
    _, d_est, _, nn_gt = objects.closest_points(truth, p_est)
    _, d_gt, _, nn_est = objects.closest_points(estimate, p_gt)
    d = np.concatenate([d_est, d_gt])
    cos = np.concatenate([np.sum(n_est * nn_gt, axis=1), np.sum(n_gt * nn_est, axis=1)])
    angle = np.arccos(np.clip(cos, -1.0, 1.0))
    return SurfaceError(
        rmse=float(np.sqrt(np.mean(d**2))),
        normal_rmse_deg=float(np.degrees(np.sqrt(np.mean(angle**2)))),
        hausdorff=float(d.max()),
    )


def surface_rmse_of_parts(
    estimate: trimesh.Trimesh, truth, n_samples: int = 2000
) -> tuple[float, float]:
    """(RMSE of the estimate's largest connected part, RMSE of the whole estimate) vs
    ``truth``, m (see :func:`surface_error`).

    The object is the largest part; small detached sheets are artefacts of a thin-plate GPIS
    far from the contacts (planner-side post-processing).
    """
    rmse_all = surface_error(estimate, truth, n_samples=n_samples).rmse
    parts = estimate.split(only_watertight=False)
    main = max(parts, key=lambda m: m.area) if len(parts) > 1 else estimate
    return surface_error(main, truth, n_samples=n_samples).rmse, rmse_all
