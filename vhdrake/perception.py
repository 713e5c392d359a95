"""Visual perception helpers: point clouds between NumPy and Drake."""

from __future__ import annotations

import numpy as np
from pydrake.perception import BaseField, Fields, PointCloud


def make_point_cloud(points, normals=None) -> PointCloud:
    """A Drake ``PointCloud`` from (N, 3) points in m and optional (N, 3) unit normals."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    fields = BaseField.kXYZs | (BaseField.kNormals if normals is not None else BaseField.kNone)
    cloud = PointCloud(len(points), Fields(fields))
    cloud.mutable_xyzs()[:] = points.T
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64).reshape(-1, 3)
        if normals.shape != points.shape:
            raise ValueError(
                f"normals: expected shape {points.shape} (one per point), got {normals.shape}"
            )
        cloud.mutable_normals()[:] = normals.T
    return cloud
