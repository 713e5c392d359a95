"""Meshcat drawing for vhdrake (no systems): colours (:mod:`.colors`), contacts, meshes, points
and GPIS estimates (:mod:`.drawing`), grasp candidates and the hand (:mod:`.grasps`), and the
apps' :func:`serve_until_interrupted` (:mod:`.serve`). The drawing LeafSystems are in
``vhdrake.systems.visualizers``.
"""

from vhdrake.visualization.colors import (
    CONTACT_BLUE,
    ESTIMATE_GREY,
    OBJECT_YELLOW,
    rating_colors,
    variance_colors,
)
from vhdrake.visualization.drawing import (
    draw_candidates,
    draw_contacts,
    draw_estimate,
    draw_mesh,
    draw_points,
    draw_polyline,
)
from vhdrake.visualization.serve import serve_until_interrupted, start_meshcat

__all__ = [
    "CONTACT_BLUE",
    "ESTIMATE_GREY",
    "OBJECT_YELLOW",
    "draw_candidates",
    "draw_contacts",
    "draw_estimate",
    "draw_mesh",
    "draw_points",
    "draw_polyline",
    "rating_colors",
    "serve_until_interrupted",
    "start_meshcat",
    "variance_colors",
]
