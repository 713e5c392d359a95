"""Grasp-aligned voxel features resampled from a per-scene lattice (a known sphere)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vhdrake.learning.features import (
    FeatureParams,
    batch_grids,
    encode_lattice,
    encode_potential,
    exact_grids,
    feature_lattice,
    fused_points,
    grasp_grids,
    grasp_grids_torch,
)
from vhdrake.surface.estimate import GpisParams, estimate_surface
from vhdrake.surface.gpis import fibonacci_sphere

CENTRE = np.array([0.6, -0.1, 0.9])
RADIUS = 0.06


class SphereEstimate:
    """A stand-in estimate: a smooth potential (R² − |x − c|²) / 2R, the signed distance to
    first order at the sphere (> 0 inside)."""

    def mean(self, x):
        return (RADIUS**2 - np.sum((np.asarray(x) - CENTRE) ** 2, axis=1)) / (2 * RADIUS)


@pytest.fixture(scope="module")
def sphere():
    points = CENTRE + RADIUS * fibonacci_sphere(400)
    lat = feature_lattice(SphereEstimate(), points, 48, 0.15)
    params = FeatureParams(potential_scale=0.1)  # the whole sphere's potential unclipped
    enc = encode_lattice(lat["lattice_distance"], lat["lattice_potential"], params)
    return points, lat, enc, params


def _pose(R=None, t=CENTRE):
    R = np.eye(3) if R is None else R
    return np.concatenate([R, np.reshape(t, (3, 1))], axis=1)[None]


def _grid(sphere, pose):
    _, lat, enc, params = sphere
    return grasp_grids(enc, lat["lattice_origin"], lat["lattice_spacing"], pose, params)


def test_lattice_layout_and_the_grid_centre_value(sphere):
    points, lat, _, params = sphere
    n = lat["lattice_potential"].shape[0]
    assert lat["lattice_potential"].dtype == np.float16 and n == 48
    # node (i, j, k) is at origin + spacing · (i, j, k): the potential there is the sphere's
    ijk = np.array([20, 24, 27])
    x = lat["lattice_origin"] + lat["lattice_spacing"] * ijk
    assert lat["lattice_potential"][tuple(ijk)] == pytest.approx(
        SphereEstimate().mean(x[None])[0], abs=2e-4
    )
    g = _grid(sphere, _pose())[0].numpy()
    s = params.size
    # the 8 voxels around the centre lie half a voxel diagonal, |x − c|² = 3h²/4, from it
    h = params.side / s
    expect = encode_potential((RADIUS**2 - 0.75 * h**2) / (2 * RADIUS), params)
    assert 0.6 < expect < 0.7
    centre = g[1, s // 2 - 1 : s // 2 + 1, s // 2 - 1 : s // 2 + 1, s // 2 - 1 : s // 2 + 1]
    np.testing.assert_allclose(centre, expect, atol=4e-3)
    # and R − √3·h/2 from the nearest fused point: distance channel 1 − that / 0.10 m
    expect = 1 - (RADIUS - np.sqrt(3) * h / 2) / params.distance_max
    assert g[0, s // 2, s // 2, s // 2] == pytest.approx(expect, abs=0.01)


def test_lattice_features_match_exact_ones(sphere):
    points, lat, enc, params = sphere
    rng = np.random.default_rng(0)
    poses = np.concatenate(
        [_pose(np.linalg.qr(rng.normal(size=(3, 3)))[0], CENTRE + rng.uniform(-0.05, 0.05, 3))
         for _ in range(6)]
    )  # fmt: skip
    a = grasp_grids(enc, lat["lattice_origin"], lat["lattice_spacing"], poses, params).numpy()
    b = exact_grids(SphereEstimate(), points, poses, params)
    err = np.abs(a - b)
    assert err[:, 1].max() < 0.03 and err[:, 1].mean() < 2e-3  # kink: the clip at ±10 cm
    assert err[:, 0].mean() < 5e-3 and err[:, 0].max() < 0.1  # distance has kinks at points


def test_outside_the_lattice_is_free_space(sphere):
    g = _grid(sphere, _pose(t=CENTRE + [2.0, 0, 0]))
    assert torch.count_nonzero(g) == 0  # both channels: 0 = free, far from any point
    # and half in, half out: the outside half is exactly 0, the inside one is not
    _, lat, _, params = sphere
    side = lat["lattice_spacing"] * (lat["lattice_potential"].shape[0] - 1)
    edge = lat["lattice_origin"][0] + side
    g = _grid(sphere, _pose(t=[edge, CENTRE[1], CENTRE[2]]))[0]
    s = params.size
    assert torch.count_nonzero(g[:, s // 2 + 1 :]) == 0
    assert torch.count_nonzero(g[1, : s // 2 - 1]) > 0


def test_the_grid_rotates_with_the_grasp_frame(sphere):
    # an asymmetric view: the grasp 3 cm off the centre; rotating the pose 90° about its z
    # axis maps voxel (a, b, c) of the new grid to (s−1−b, a, c) of the old one
    t = CENTRE + [0.03, 0.01, -0.02]
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    g0 = _grid(sphere, _pose(t=t))[0]
    g1 = _grid(sphere, _pose(Rz, t))[0]
    assert not torch.allclose(g0, g1, atol=1e-3)
    s = g0.shape[1]
    a, b, c = np.meshgrid(np.arange(s), np.arange(s), np.arange(s), indexing="ij")
    expect = g0[:, s - 1 - b, a, c]
    torch.testing.assert_close(g1, expect, atol=1e-4, rtol=0)


def test_the_compiled_kernel_samples_as_grid_sample_does():
    # a random lattice and grasps inside it, across its faces and corners, and outside it
    rng = np.random.default_rng(3)
    n, spacing, origin = 20, 0.02, np.array([0.4, -0.3, 0.8])
    lattice = torch.rand(2, n, n, n)
    poses = np.stack(
        [
            np.c_[np.linalg.qr(rng.normal(size=(3, 3)))[0], origin + rng.uniform(-0.1, 0.45, 3)]
            for _ in range(24)
        ]
    )
    params = FeatureParams(size=12, side=0.3)
    a = grasp_grids(lattice, origin, spacing, poses, params)
    b = grasp_grids_torch(lattice, origin, spacing, poses, params)
    assert a.dtype == b.dtype == torch.float32 and a.shape == b.shape == (24, 2, 12, 12, 12)
    inside, zero = (b != 0).float().mean(), (b == 0).float().mean()
    assert inside > 0.2 and zero > 0.2  # both regimes are exercised
    torch.testing.assert_close(a, b, atol=5e-5, rtol=0)
    for workers in (2, 3, 30):  # threads split the grasps: the same values (30 > 24 grasps)
        assert torch.equal(grasp_grids(lattice, origin, spacing, poses, params, workers), a)
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="workers: expected an integer"):
            grasp_grids(lattice, origin, spacing, poses, params, bad)


def test_batch_grids_uses_each_grasps_scene(sphere):
    _, lat, enc, params = sphere
    other = torch.zeros_like(enc)
    poses = np.concatenate([_pose(), _pose()])
    g = batch_grids(
        [enc, other],
        [lat["lattice_origin"]] * 2,
        [lat["lattice_spacing"]] * 2,
        [1, 0],
        poses,
        params,
    )
    assert torch.count_nonzero(g[0]) == 0 and torch.equal(g[1], _grid(sphere, _pose())[0])
    with pytest.raises(ValueError, match="poses"):
        grasp_grids(enc, lat["lattice_origin"], lat["lattice_spacing"], np.eye(3), params)


def test_fused_points_are_the_visual_and_tactile_points_without_the_support_prior():
    vp = CENTRE + RADIUS * fibonacci_sphere(40)
    vn = fibonacci_sphere(40)
    cp, cn = vp[:2] + 0.001, vn[:2]
    params = GpisParams(support_z=float(vp[:, 2].min()), support_contacts=True)
    est = estimate_surface(vp, vn, cp, cn, params)
    assert len(est.gpis.contact_points) > 42  # the support prior added points ...
    np.testing.assert_allclose(fused_points(est), np.vstack([vp, cp]))  # ... not fused ones
    est2 = est.with_contacts(vp[3:4] - 0.001, vn[3:4])
    np.testing.assert_allclose(fused_points(est2), np.vstack([vp, cp, vp[3:4] - 0.001]))
