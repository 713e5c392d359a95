"""RobotSelfFilter: drop the robot's own pixels from a depth image by the camera's label image."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import RenderLabel, Role
from pydrake.systems.framework import Context, LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageLabel16I

from vhdrake.perception.object_cloud import mask_depth_by_label


def model_render_labels(plant, scene_graph, model_instance) -> list[int]:
    """The ``RenderLabel`` values (sorted ints) of the perception geometries of the bodies of
    ``model_instance`` (MultibodyPlant's default label is the body index; this reads the
    actual properties from ``scene_graph``'s model inspector)."""
    inspector = scene_graph.model_inspector()
    labels = set()
    for gid in inspector.GetAllGeometryIds(Role.kPerception):
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(gid))
        if body is None or body.model_instance() != model_instance:
            continue
        props = inspector.GetPerceptionProperties(gid)
        label = props.GetPropertyOrDefault("label", "id", RenderLabel.kUnspecified)
        if label != RenderLabel.kEmpty:  # the background: never drop it
            labels.add(int(label))
    return sorted(labels)


class RobotSelfFilter(LeafSystem):
    """Sets the depth pixels that the label image assigns to the robot to NaN (no depth).

    Input ports:
        depth_image: ``ImageDepth32F`` (m).
        label_image: ``ImageLabel16I`` from the same camera (pixel-aligned with the depth).
    Output ports:
        depth_image: ``ImageDepth32F`` (m), the pixels labelled ``labels`` (grown by
            ``margin`` px) NaN; see :func:`vhdrake.perception.object_cloud.mask_depth_by_label`.

    An empty depth image (no frame sampled yet) passes through and the label is not evaluated
    (it may cost a render); a frame with an empty label image comes out empty (unfiltered depth
    is never passed on). The output is computed only when evaluated, i.e. when S1 runs. The
    label image is as of the evaluation, the depth as of its last sample (up to one camera
    frame older): ``margin`` covers a slowly moving robot's edge.
    """

    def __init__(self, labels, margin: int = 2):
        super().__init__()
        self._labels = np.asarray(sorted({int(v) for v in labels}), dtype=np.int64)
        if int(margin) != margin or margin < 0:
            raise ValueError(f"margin: expected a non-negative number of pixels, got {margin!r}")
        self._margin = int(margin)
        self._depth_port = self.DeclareAbstractInputPort(
            "depth_image", AbstractValue.Make(ImageDepth32F())
        )
        self._label_port = self.DeclareAbstractInputPort(
            "label_image", AbstractValue.Make(ImageLabel16I())
        )
        self._out_port = self.DeclareAbstractOutputPort(
            "depth_image", lambda: AbstractValue.Make(ImageDepth32F()), self._calc
        )

    @property
    def labels(self) -> np.ndarray:
        return self._labels.copy()

    def depth_image_input_port(self):
        return self._depth_port

    def label_image_input_port(self):
        return self._label_port

    def depth_image_output_port(self):
        return self._out_port

    def _calc(self, context: Context, output: AbstractValue) -> None:
        depth = self._depth_port.Eval(context)
        if depth.size() == 0:
            output.set_value(depth)
            return
        label = self._label_port.Eval(context)
        if label.size() == 0:
            output.set_value(ImageDepth32F())
            return
        masked = mask_depth_by_label(depth.data, label.data, self._labels, self._margin)
        image = ImageDepth32F(depth.width(), depth.height())
        image.mutable_data[:] = masked
        output.set_value(image)
