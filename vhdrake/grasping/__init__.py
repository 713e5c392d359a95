"""Grasp planning for the ARMAR-6 hand: kinematic hand, candidates, force-closure labels (S4).

Modules: :mod:`~vhdrake.grasping.sdf` (grid signed distance of a mesh),
:mod:`~vhdrake.grasping.hand` (kinematic hand, vectorised closing, pre-shapes),
:mod:`~vhdrake.grasping.quality` (force closure, Ferrari–Canny ε, P(FC) under pose noise),
:mod:`~vhdrake.grasping.candidates` (surface- and skeleton-based planners, ``GraspCandidate``),
:mod:`~vhdrake.station.grasp_scene` (geometric stand-ins for the camera cloud and one touch),
:mod:`~vhdrake.experiments.candidate_worker` (the Fig 4.6 baseline as a runner worker),
:mod:`~vhdrake.visualization.grasps` (Meshcat drawing). The LeafSystem is
:class:`vhdrake.systems.planners.grasp_planner.GraspPlanner`.
"""
