"""Meshcat drawing for vhdrake (no systems): colours and the legend's entries (:mod:`.colors`),
the legend in the viewer (:mod:`.legend`), contacts, meshes, points and GPIS estimates
(:mod:`.drawing`), grasp candidates and the hand (:mod:`.grasps`), and the apps' Meshcat
options, recordings and serving (:mod:`.serve`). The drawing LeafSystems are in
``vhdrake.systems.visualizers``.
"""

from vhdrake.visualization.colors import (
    CHOSEN_GREEN,
    CONTACT_BLUE,
    DEPTH_GREY,
    ESTIMATE_GREY,
    FREE_CYAN,
    LEGEND,
    OBJECT_YELLOW,
    VISUAL_ORANGE,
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
from vhdrake.visualization.legend import draw_legend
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
    "CHOSEN_GREEN",
    "CONTACT_BLUE",
    "DEPTH_GREY",
    "ESTIMATE_GREY",
    "FREE_CYAN",
    "LEGEND",
    "OBJECT_YELLOW",
    "VISUAL_ORANGE",
    "add_meshcat_arguments",
    "draw_candidates",
    "draw_contacts",
    "draw_estimate",
    "draw_legend",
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
