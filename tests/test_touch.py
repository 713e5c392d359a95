"""Geometric touches against the ground truth (S2's fast version) and the fusion benchmark."""

import json

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from vhdrake import objects
from vhdrake.exploration.geometric_touch import geometric_touch, sweep_spheres


def test_touch_from_above_lands_on_the_top_face_with_its_normal():
    box = objects.load("box")  # 6 × 8 × 12 cm, CoM at the origin
    X_WO = RigidTransform(RotationMatrix.MakeZRotation(0.3), [0.5, -0.1, 0.9])
    contact = geometric_touch(box, X_WO, [0.51, -0.09, 1.1], [0, 0, -1], max_travel=0.3)
    assert contact is not None and contact.source == "geometric"
    np.testing.assert_allclose(contact.p_W[2], 0.9 + 0.06, atol=2e-4)
    np.testing.assert_allclose(contact.p_W[:2], [0.51, -0.09], atol=2e-4)
    np.testing.assert_allclose(contact.n_W, [0, 0, 1], atol=1e-9)


def test_the_sphere_radius_matters_at_an_edge():
    box = objects.load("box")
    X_WO = RigidTransform([0, 0, 0])
    # Moving down 4 mm beside the +x face (at x = 0.03): a point misses, a 5 mm sphere grazes.
    start = [0.034, 0.0, 0.2]
    assert geometric_touch(box, X_WO, start, [0, 0, -1], max_travel=0.3, radius=0.001) is None
    c = geometric_touch(box, X_WO, start, [0, 0, -1], max_travel=0.3, radius=0.005)
    assert c is not None and abs(c.p_W[2] - 0.06) < 1e-3


def test_the_first_of_several_spheres_touches():
    box = objects.load("box")  # +x face at x = 0.03, top at z = 0.06
    X_WO = RigidTransform([0, 0, 0])
    # Moving in −x at mid-height: the reference sphere would meet the +x face after 6.5 cm,
    # the second one (3 cm further along −x, larger) 3.9 cm earlier.
    start, offsets = [0.1, 0.0, 0.0], [[0.0, 0.0, 0.0], [-0.03, 0.01, 0.0]]
    touch = sweep_spheres(box, X_WO, start, [-1, 0, 0], 0.3, [0.005, 0.009], offsets)
    assert touch is not None and touch.sphere == 1
    np.testing.assert_allclose(touch.contact.p_W, [0.03, 0.01, 0.0], atol=2e-4)
    np.testing.assert_allclose(touch.contact.n_W, [1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(touch.travel, 0.1 - 0.03 - 0.009 - 0.03, atol=2e-4)
    # Same spheres going down beside the box: the second one lands on the top face, the
    # reference one (outside the box's footprint) would miss.
    beside = sweep_spheres(box, X_WO, [0.05, 0.0, 0.2], [0, 0, -1], 0.3, 0.005, offsets)
    assert beside.sphere == 1 and abs(beside.contact.p_W[2] - 0.06) < 2e-4
    assert geometric_touch(box, X_WO, [0.05, 0.0, 0.2], [0, 0, -1], max_travel=0.3) is None
    assert geometric_touch(
        box, X_WO, [0.05, 0.0, 0.2], [0, 0, -1], max_travel=0.3, offsets_W=offsets
    ).p_W == pytest.approx(beside.contact.p_W)
    with pytest.raises(ValueError, match="offsets_W"):
        sweep_spheres(box, X_WO, start, [-1, 0, 0], 0.3, 0.005, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="radius"):
        sweep_spheres(box, X_WO, start, [-1, 0, 0], 0.3, [0.005, 0.005, 0.005], offsets)
    with pytest.raises(ValueError, match="start_W: sphere 1"):
        sweep_spheres(box, X_WO, start, [-1, 0, 0], 0.3, 0.005, [[0, 0, 0], [-0.09, 0, 0]])


def test_miss_and_bad_inputs():
    sphere = objects.load("sphere")  # r = 4 cm
    X_WO = RigidTransform()
    assert geometric_touch(sphere, X_WO, [0.2, 0, 0], [0, 1, 0], max_travel=0.5) is None
    assert geometric_touch(sphere, X_WO, [0.2, 0, 0], [-1, 0, 0], max_travel=0.1) is None
    with pytest.raises(ValueError, match="start_W.*inside"):
        geometric_touch(sphere, X_WO, [0.0, 0, 0], [1, 0, 0], max_travel=0.1)
    with pytest.raises(ValueError, match="direction_W"):
        geometric_touch(sphere, X_WO, [0.2, 0, 0], [0, 0, 0], max_travel=0.1)
    with pytest.raises(ValueError, match="max_travel"):
        geometric_touch(sphere, X_WO, [0.2, 0, 0], [-1, 0, 0], max_travel=-1)


def test_bench_fusion_on_one_object(tmp_path, run_app):
    path = tmp_path / "fusion.json"
    run_app("apps/bench_fusion.py", "--objects", "057_racquetball", "--json", str(path))
    row = json.loads(path.read_text())["rows"][0]
    assert row["perception_status"] == "ok" and row["visual_points"] >= 80
    # A 6 cm ball: after a few touches no unseen surface is left 2 cm from every
    # observation, and the planner stops offering targets.
    assert 1 <= len(row["contacts"]) <= 5 and {"0", "1"} <= set(row["rmse_mm"])
    last = str(max(k for k in (0, 1, 3, 5) if k <= len(row["contacts"])))
    # Touches on the unseen back bring the ball's estimate closer to the truth.
    assert row["rmse_mm"][last] < row["rmse_mm"]["0"]
