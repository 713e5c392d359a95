"""Meshcat drawing for vhdrake (no systems): colours (:mod:`.colors`), contacts, meshes, points
and GPIS estimates (:mod:`.drawing`), grasp candidates and the hand (:mod:`.grasps`), and the
apps' Meshcat options, recordings and serving (:mod:`.serve`). The drawing LeafSystems are in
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
from vhdrake.visualization.serve import (
    add_meshcat_arguments,
    finish_meshcat,
    meshcat_from_args,
    save_recording,
    serve_until_interrupted,
    start_meshcat,
    start_recording,
)

__all__ = [
    "CONTACT_BLUE",
    "ESTIMATE_GREY",
    "OBJECT_YELLOW",
    "add_meshcat_arguments",
    "draw_candidates",
    "draw_contacts",
    "draw_estimate",
    "draw_mesh",
    "draw_points",
    "draw_polyline",
    "finish_meshcat",
    "meshcat_from_args",
    "rating_colors",
    "save_recording",
    "serve_until_interrupted",
    "start_meshcat",
    "start_recording",
    "variance_colors",
]
