"""FreeSpaceEvidence: the head camera's free space around the object, for the GPIS estimate."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud
from pydrake.systems.framework import Context, EventStatus, LeafSystem, State
from pydrake.systems.sensors import ImageDepth32F

from vhdrake.perception.free_space import DepthView, object_free_evidence


@dataclass(frozen=True)
class _Evidence:
    """The stored evidence and the fingerprint of the object cloud it was made for (state)."""

    points: np.ndarray  # (M, 3) W, m
    distances: np.ndarray  # (M,) m
    key: bytes

    def __deepcopy__(self, memo):
        return self


def _empty(key: bytes = b"") -> _Evidence:
    return _Evidence(np.empty((0, 3)), np.empty(0), key)


class FreeSpaceEvidence(LeafSystem):
    """Outside evidence from a depth image: points on the pixels' rays in front of what they
    measured, near the object (:func:`~vhdrake.perception.free_space.object_free_evidence`).

    Input ports:
        depth_image: ``ImageDepth32F`` (m, z-depth in the camera frame C), robot pixels NaN
            (e.g. :class:`~vhdrake.systems.sensors.robot_self_filter.RobotSelfFilter`'s
            output); ``+inf`` is "too far", NaN or ≤ 0 unknown (no evidence).
        X_WC: ``RigidTransform``, the pose of the camera frame C in W.
        object_cloud: ``PointCloud`` in W (m), what is known of the object; the evidence is
            restricted to its padded bounding box above ``floor_z``.
    Output ports:
        free_space: ``(points (M, 3) W m, distances (M,) m)``: each point lies at least its
            distance outside the object (the GpisEstimator's ``free_space`` input); empty
            while the cloud or the depth image is empty.
    State:
        one abstract value: the evidence and the fingerprint of the cloud it was made for.

    A periodic unrestricted update (``period`` s, and once at initialisation) recomputes the
    evidence when the object cloud has changed (the depth image and the pose are read only
    then, so an unchanged cloud costs a hash); the output reads state. ``K`` (3, 3, px) and
    ``max_range`` (m) are the camera's intrinsics and far limit
    (``vhdrake.station.scenario.camera_info(cfg).intrinsic_matrix()``, ``cfg.max_depth``);
    ``floor_z`` (W, m), ``padding`` (m), ``stride`` (px) and ``voxel`` (m) as in
    ``object_free_evidence``.
    """

    def __init__(
        self,
        K,
        max_range: float = 3.5,
        floor_z: float | None = None,
        padding: float = 0.02,
        stride: int = 2,
        voxel: float = 0.015,
        period: float = 0.05,
    ):
        super().__init__()
        K = np.asarray(K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError(f"K: expected (3, 3) intrinsics with fx, fy > 0, got {K!r}")
        if not (np.isfinite(max_range) and max_range > 0):
            raise ValueError(f"max_range: expected a positive range in m, got {max_range}")
        if floor_z is not None and not np.isfinite(floor_z):
            raise ValueError(f"floor_z: expected a finite height in m or None, got {floor_z}")
        if not (np.isfinite(padding) and padding >= 0):
            raise ValueError(f"padding: expected a non-negative distance in m, got {padding}")
        if int(stride) != stride or stride < 1:
            raise ValueError(f"stride: expected a positive number of pixels, got {stride!r}")
        if not (np.isfinite(voxel) and voxel > 0):
            raise ValueError(f"voxel: expected a positive edge in m, got {voxel}")
        if not (np.isfinite(period) and period > 0):
            raise ValueError(f"period: expected a positive period in s, got {period}")
        self._K, self._max_range, self._floor_z = K, float(max_range), floor_z
        self._padding, self._stride, self._voxel = float(padding), int(stride), float(voxel)
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F())
        )
        self._pose_port = self.DeclareAbstractInputPort(
            "X_WC", AbstractValue.Make(RigidTransform())
        )
        self._cloud_port = self.DeclareAbstractInputPort(
            "object_cloud", AbstractValue.Make(PointCloud())
        )
        self._state = self.DeclareAbstractState(AbstractValue.Make(_empty()))
        self._out_port = self.DeclareAbstractOutputPort(
            "free_space",
            lambda: AbstractValue.Make((np.empty((0, 3)), np.empty(0))),
            self._calc,
            prerequisites_of_calc={self.abstract_state_ticket(self._state)},
        )
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)

    def depth_image_input_port(self):
        return self._depth_port

    def camera_pose_input_port(self):
        return self._pose_port

    def object_cloud_input_port(self):
        return self._cloud_port

    def free_space_output_port(self):
        return self._out_port

    def _object_points(self, context: Context) -> tuple[bytes, np.ndarray]:
        cloud = self._cloud_port.Eval(context)
        if not isinstance(cloud, PointCloud):
            raise ValueError(f"object_cloud: expected a PointCloud, got {type(cloud).__name__}")
        if cloud.size() == 0:
            return b"", np.empty((0, 3))
        xyz = np.asarray(cloud.xyzs(), dtype=np.float64).T
        xyz = xyz[np.all(np.isfinite(xyz), axis=1)]
        return hashlib.blake2b(xyz.tobytes(), digest_size=16).digest(), xyz

    def _evidence(self, context: Context) -> _Evidence | None:
        """The evidence for the current inputs, or None when the state already matches."""
        if not all(p.HasValue(context) for p in (self._depth_port, self._pose_port)):
            return None
        if not self._cloud_port.HasValue(context):
            return None
        stored: _Evidence = context.get_abstract_state(self._state).get_value()
        key, points = self._object_points(context)
        if key == stored.key and stored.key:
            return None
        if len(points) == 0:
            return None if not stored.key else _empty()
        image = self._depth_port.Eval(context)
        if not isinstance(image, ImageDepth32F):
            raise ValueError(f"depth_image: expected ImageDepth32F, got {type(image).__name__}")
        if image.size() == 0:  # no frame yet: try again at the next update
            return None
        X_WC = self._pose_port.Eval(context)
        if not isinstance(X_WC, RigidTransform):
            raise ValueError(f"X_WC: expected a RigidTransform, got {type(X_WC).__name__}")
        view = DepthView(
            depth=np.asarray(image.data, dtype=np.float64)[:, :, 0],
            K=self._K,
            X_WC=X_WC.GetAsMatrix4(),
            max_range=self._max_range,
        )
        fp, fd = object_free_evidence(
            view,
            points,
            self._floor_z,
            padding=self._padding,
            stride=self._stride,
            voxel=self._voxel,
        )
        return _Evidence(fp, fd, key)

    def _update(self, context: Context, state: State) -> EventStatus:
        evidence = self._evidence(context)
        if evidence is None:
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._state).set_value(evidence)
        return EventStatus.Succeeded()

    def _calc(self, context: Context, output: AbstractValue) -> None:
        ev: _Evidence = context.get_abstract_state(self._state).get_value()
        output.set_value((ev.points, ev.distances))
