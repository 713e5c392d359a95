"""The learned grasp metric (issue 12 §2–§4): features, network, data, training and the rater.

* :mod:`~vhdrake.learning.features` — the per-scene feature lattice and the grasp-aligned
  voxel grids resampled from it (``torch.nn.functional.grid_sample``), plus exact features
  for validation.
* :mod:`~vhdrake.learning.network` — the grasp-metric network (pose branch, 3-D CNN, fusion).
* :mod:`~vhdrake.learning.dataset` — a generated dataset split by object, batches with the
  features computed on the fly.
* :mod:`~vhdrake.learning.training` — training with atomic checkpoints and exact resume.
* :mod:`~vhdrake.learning.rater` — :class:`~vhdrake.learning.rater.LearnedRater`, a
  :class:`~vhdrake.grasping.rating.GraspRater` that rates candidates with shipped weights.

Pure code (numpy, scipy, torch): no Drake systems framework.
"""
