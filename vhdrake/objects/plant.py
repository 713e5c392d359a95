"""Objects in a Drake MultibodyPlant: :func:`add_object_to_plant` parses an object's SDF into an
unfinalised plant (free or welded), :func:`resting_pose` places it on a horizontal surface.
"""

import numpy as np

from vhdrake.objects.model import ObjectModel
from vhdrake.objects.sdf_export import OBJECT_BODY_NAME
from vhdrake.objects.validation import sanitize


def add_object_to_plant(
    plant,
    obj: ObjectModel,
    name: str | None = None,
    X_WO=None,
    *,
    fixed: bool = False,
    **sdf_kwargs,
):
    """Add ``obj`` to an unfinalised MultibodyPlant; returns its ModelInstanceIndex.

    ``name``: model instance name (default ``obj.name``; must be unused). ``X_WO``: pose of the
    object frame in the world (RigidTransform or 4×4), the default free-body pose, or the weld
    pose with ``fixed=True``. ``sdf_kwargs`` go to :meth:`ObjectModel.to_sdf`.
    """
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser

    model_name = sanitize(name or obj.name)
    if plant.HasModelInstanceNamed(model_name):
        raise ValueError(f"name: the plant already has a model instance named {model_name!r}")
    (instance,) = Parser(plant).AddModelsFromString(obj.to_sdf(model_name, **sdf_kwargs), "sdf")
    body = plant.GetBodyByName(OBJECT_BODY_NAME, instance)
    if X_WO is not None:
        X = X_WO if isinstance(X_WO, RigidTransform) else RigidTransform(np.asarray(X_WO))
        if fixed:
            plant.WeldFrames(plant.world_frame(), body.body_frame(), X)
        else:
            plant.SetDefaultFloatingBaseBodyPose(body, X)
    elif fixed:
        plant.WeldFrames(plant.world_frame(), body.body_frame(), RigidTransform())
    return instance


def resting_pose(
    obj: ObjectModel, x: float = 0.0, y: float = 0.0, z_surface: float = 0.0, yaw: float = 0.0
):
    """RigidTransform X_WO placing ``obj`` upright (its own z up) with its lowest point on the
    horizontal surface at height ``z_surface`` (m), at (x, y), rotated by ``yaw`` (rad)."""
    from pydrake.math import RigidTransform, RotationMatrix

    return RigidTransform(
        RotationMatrix.MakeZRotation(yaw), [x, y, z_surface - float(obj.mesh.bounds[0, 2])]
    )
