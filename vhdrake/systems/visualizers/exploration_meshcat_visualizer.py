"""ExplorationMeshcatVisualizer: draws a tactile exploration in Meshcat (thesis Table 3.4)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, EventStatus, LeafSystem

from vhdrake.exploration.planner_status import PlannerStatus
from vhdrake.visualization.colors import CONTACT_BLUE
from vhdrake.visualization.drawing import draw_candidates, draw_contacts, draw_polyline


class ExplorationMeshcatVisualizer(LeafSystem):
    """Draws a tactile exploration: fingertip, travelled path, contacts, rated candidates.

    Input ports:
        X_WF: ``RigidTransform``, the fingertip pose.
        contacts: ``list[Contact]`` (W).
        status: ``PlannerStatus`` of the ExplorationPlanner (candidates and ratings, current
            trajectory).
    Publishes every ``period`` s; the travelled path is a drawing cache (not state), cleared
    when time goes backwards (a new run).
    """

    def __init__(
        self,
        meshcat: Meshcat,
        path: str = "/vhdrake/exploration",
        period: float = 0.05,
        fingertip_radius: float = 0.005,
    ):
        super().__init__()
        self._meshcat, self._path = meshcat, path
        self._pose_port = self.DeclareAbstractInputPort(
            "X_WF", AbstractValue.Make(RigidTransform())
        )
        self._contacts_port = self.DeclareAbstractInputPort("contacts", AbstractValue.Make([]))
        self._status_port = self.DeclareAbstractInputPort(
            "status", AbstractValue.Make(PlannerStatus())
        )
        meshcat.SetObject(f"{path}/fingertip", Sphere(fingertip_radius), CONTACT_BLUE)
        self._cache = {"path": [], "t": -1.0, "n": -1, "status": None}
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def X_WF_input_port(self):
        return self._pose_port

    def contacts_input_port(self):
        return self._contacts_port

    def status_input_port(self):
        return self._status_port

    def _publish(self, context: Context) -> EventStatus:
        cache, t = self._cache, context.get_time()
        if t < cache["t"]:
            cache.update(path=[], n=-1, status=None)
        cache["t"] = t
        X = self._pose_port.Eval(context)
        self._meshcat.SetTransform(f"{self._path}/fingertip", X)
        cache["path"].append(np.array(X.translation()))
        draw_polyline(self._meshcat, f"{self._path}/path", np.array(cache["path"]))
        contacts = self._contacts_port.Eval(context)
        if len(contacts) != cache["n"]:
            cache["n"] = len(contacts)
            pts = np.array([c.p_W for c in contacts]).reshape(-1, 3)
            nrm = np.array([c.n_W for c in contacts]).reshape(-1, 3)
            draw_contacts(self._meshcat, f"{self._path}/contacts", pts, nrm)
        status = self._status_port.Eval(context)
        if status.trajectory is not None and cache["status"] is not status.trajectory:
            cache["status"] = status.trajectory
            draw_candidates(
                self._meshcat, f"{self._path}/candidates", status.candidates, status.ratings
            )
            curve = status.trajectory.position(np.linspace(0.0, 1.0, 40))
            draw_polyline(self._meshcat, f"{self._path}/plan", curve, Rgba(0.1, 0.3, 0.95, 0.4), 1)
        return EventStatus.Succeeded()
