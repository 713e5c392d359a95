"""Grasp planning for the ARMAR-6 hand: kinematic hand, candidates, force-closure labels.

Modules: :mod:`~vhdrake.grasping.sdf` (grid signed distance of a mesh),
:mod:`~vhdrake.grasping.hand` (kinematic hand, vectorised closing),
:mod:`~vhdrake.grasping.quality` (force closure, Ferrari–Canny ε, P(FC) under pose noise),
:mod:`~vhdrake.grasping.candidates` (surface- and skeleton-based planners).
"""
