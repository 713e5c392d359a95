"""GpisMeshcatVisualizer: draws the latest GPIS estimate in Meshcat."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, EventStatus, LeafSystem

from vhdrake.surface.estimate import GpisEstimate
from vhdrake.visualization.drawing import draw_contacts, draw_estimate


class GpisMeshcatVisualizer(LeafSystem):
    """Draws the latest GPIS estimate in Meshcat whenever it changes.

    Input ports:
        estimate: ``GpisEstimate`` (W, m).
    Publishes every ``period`` s (no state; redraws only when the estimate object changed).
    """

    def __init__(
        self,
        meshcat: Meshcat,
        path: str = "/vhdrake/gpis",
        period: float = 0.05,
        X_WM: RigidTransform | None = None,
        color_by_variance: bool = True,
    ):
        super().__init__()
        self._meshcat, self._path, self._X = meshcat, path, X_WM
        self._color_by_variance = color_by_variance
        self._estimate_port = self.DeclareAbstractInputPort(
            "estimate", AbstractValue.Make(GpisEstimate())
        )
        self._drawn: list[int] = []  # id of the estimate on screen (a cache, not state)
        self.DeclarePeriodicPublishEvent(period, 0.0, self._publish)
        self.DeclareForcedPublishEvent(self._publish)

    def estimate_input_port(self):
        return self._estimate_port

    def _publish(self, context: Context) -> EventStatus:
        estimate = self._estimate_port.Eval(context)
        if self._drawn and self._drawn[0] == id(estimate):
            return EventStatus.DidNothing()
        self._drawn[:] = [id(estimate)]
        draw_estimate(
            self._meshcat, f"{self._path}/mesh", estimate, self._color_by_variance, X_WM=self._X
        )
        if estimate.gpis is not None:
            pts, nrm = estimate.gpis.contact_points, estimate.gpis.contact_normals
            if len(nrm) != len(pts):  # fitted without normals: show the estimate's
                nrm = estimate.surface_normals(pts) if len(pts) else pts
            draw_contacts(self._meshcat, f"{self._path}/observations", pts, nrm, X_WM=self._X)
        return EventStatus.Succeeded()
