"""Visuo-haptic surface estimate: one GPIS over visual points and tactile contacts (§4.2.3).

Pure code (no Drake): :func:`estimate_surface` fits a :class:`GpisEstimate` — an immutable
snapshot holding the fitted :class:`~vhdrake.surface.gpis.Gpis`, an optional
squared-exponential twin for variances (the thin-plate kernel has none, see
:mod:`vhdrake.surface.gpis`) and the marching-cubes mesh. :meth:`GpisEstimate.with_contacts`
grows a snapshot by new contacts incrementally. All positions are in the world frame W,
metres; normals are unit outward normals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from vhdrake.surface.gpis import Gpis
from vhdrake.surface.priors import support_prior, voxel_average

GPIS_METHODS = ("exact", "voxel")


@dataclass(kw_only=True)
class GpisParams:
    """Hyper-parameters of the surface estimate (units in comments)."""

    kernel: str = "thin_plate"  # "thin_plate" (eq 3.44) or "squared_exponential" (eq 3.41)
    length_scale: float = 0.05  # σ of the squared-exponential kernel, m
    noise_value: float = 1e-3  # value observation noise (std), m
    noise_normal: float = 0.05  # gradient observation noise (std per component), unitless
    use_normals: bool = True  # GPIS with normals (§3.2.2); False: Williams–Fitzgibbon
    prior_mean: str = "zero"  # "zero" or "sphere" (see vhdrake.surface.gpis.Gpis)
    # Lower bound on the thin-plate radius R, m, so the estimate exists from the first touch.
    # With R near the object's size (R = the data extent, eq 3.44) a camera cloud plus one
    # touch on the back grows detached sheets 1–3 cm off the object; R ≥ 10 cm does not
    # (bench_fusion: mean RMSE after 1 touch 17.0 → 15.9 mm).
    radius_min: float = 0.1
    # Thin-plate R as a multiple of the data extent (eq 3.44 uses 1); R = max(radius_min,
    # radius_factor × extent).
    radius_factor: float = 1.0
    # σ of the squared-exponential twin fitted for variances when kernel is thin plate, m;
    # None: no twin (variance queries then raise for thin plate).
    variance_length_scale: float | None = 0.05
    # Height of a horizontal supporting plane (the table top) in W, m: the object rests on it,
    # so the mesh grid reaches down to it and the estimate is cut there. None: no support.
    support_z: float | None = None
    mesh_resolution: int = 40  # marching-cubes samples along the longest box axis
    mesh_padding: float = 0.02  # grid margin around the observations' bounding box, m
    # "exact": every visual point enters the GPIS (the thesis); "voxel": dense visual clouds
    # are first averaged on a voxel grid to at most ``max_visual`` points (coarse, scales).
    method: str = "exact"
    max_visual: int = 400  # "voxel": visual points kept, at most
    # Outside evidence (free_points of estimate_surface, the support prior): value-only
    # observations f = −distance with this value noise (std), m.
    noise_free: float = 0.003
    # Support prior (needs support_z; not in the thesis): outside evidence below the plane
    # under the observations' footprint ("no surface below the table") ...
    support_free: bool = False
    # ... and contacts on the plane under the visual points' footprint, outward normal −z
    # ("the object rests on it"); footprint shrunk by support_inset, m.
    support_contacts: bool = False
    # ... from the visual points at most this high above the plane only, m (None: all of
    # them; an overhang — a handle — then puts contacts under itself).
    support_footprint_height: float | None = None
    support_spacing: float = 0.01  # m, grid spacing of the support prior's points
    support_inset: float = 0.005  # m

    def __post_init__(self):
        if self.method not in GPIS_METHODS:
            raise ValueError(f"method: expected one of {GPIS_METHODS}, got {self.method!r}")
        if self.max_visual < 4:
            raise ValueError(f"max_visual: expected at least 4 points, got {self.max_visual}")
        for name in ("noise_free", "support_spacing"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: expected a positive number in m, got {v!r}")

    def make_gpis(self) -> Gpis:
        return Gpis(
            kernel=self.kernel,
            length_scale=self.length_scale,
            noise_value=self.noise_value,
            noise_normal=self.noise_normal,
            use_normals=self.use_normals,
            prior_mean=self.prior_mean,
            radius_min=self.radius_min,
            radius_factor=self.radius_factor,
        )

    def make_variance_gpis(self) -> Gpis | None:
        if self.kernel == "squared_exponential" or self.variance_length_scale is None:
            return None
        return Gpis(
            kernel="squared_exponential",
            length_scale=self.variance_length_scale,
            noise_value=self.noise_value,
            noise_normal=self.noise_normal,
            use_normals=self.use_normals,
        )


@dataclass(frozen=True, kw_only=True)
class GpisEstimate:
    """An immutable surface estimate (shared, never copied, between Drake contexts).

    Fields:
        gpis: the fitted model (mean and gradient queries), or None when there was no data.
        variance_gpis: the squared-exponential twin for variances, or None.
        mesh: the zero level set (W, m) or None when there is no data or no surface.
        num_visual: visual points in the fit; num_contacts: tactile contacts in the fit.
        status: "ok", "empty" (no observations) or why no mesh could be made.
    """

    gpis: Gpis | None = None
    variance_gpis: Gpis | None = None
    mesh: trimesh.Trimesh | None = None
    num_visual: int = 0
    num_contacts: int = 0
    status: str = "empty"
    params: GpisParams = field(default_factory=GpisParams)

    def __deepcopy__(self, memo):
        return self  # immutable by contract: Drake clones contexts without copying the model

    @property
    def is_empty(self) -> bool:
        return self.gpis is None

    def mean(self, x) -> np.ndarray:
        """ISP mean at (M, 3) points in W: > 0 inside, < 0 outside."""
        return self._model().mean(x)

    def gradient(self, x) -> np.ndarray:
        return self._model().gradient(x)

    def surface_normals(self, x) -> np.ndarray:
        """Unit outward normals of the estimate at (M, 3) points in W."""
        return self._model().surface_normals(x)

    def variance(self, x) -> np.ndarray:
        """Posterior variance (eq 3.57) from the squared-exponential model."""
        model = self.variance_gpis if self.variance_gpis is not None else self._model()
        return model.variance(x)

    def _model(self) -> Gpis:
        if self.gpis is None:
            raise RuntimeError("GpisEstimate: empty estimate (no visual points, no contacts)")
        return self.gpis

    def with_contacts(self, points, normals) -> GpisEstimate:
        """A new estimate with contacts (N, 3) / outward normals (N, 3) appended incrementally."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            return self
        if self.gpis is None:
            return estimate_surface(
                np.empty((0, 3)), np.empty((0, 3)), points, normals, self.params
            )
        gpis = self.gpis.copy().add(points, normals)
        twin = self.variance_gpis.copy().add(points, normals) if self.variance_gpis else None
        return _finish(gpis, twin, self.num_visual, self.num_contacts + len(points), self.params)


def estimate_surface(
    visual_points,
    visual_normals,
    contact_points,
    contact_normals,
    params: GpisParams,
    *,
    free_points=None,
    free_distances=None,
) -> GpisEstimate:
    """Fit one GPIS to visual points and tactile contacts, both (N, 3) with outward normals.

    Visual points come first in the model, contacts after them, so later contacts can be
    appended incrementally. With no observations at all, returns an empty estimate.

    ``free_points`` (M, 3) in W with ``free_distances`` (M,), m: points known to lie at least
    that far outside the object (free space seen by the camera, fingertip paths that touched
    nothing). They enter as value-only outside observations ``f = −distance`` (noise
    ``params.noise_free``), after the support prior's (``params.support_free``).
    """
    vp = np.asarray(visual_points, dtype=np.float64).reshape(-1, 3)
    vn = np.asarray(visual_normals, dtype=np.float64).reshape(-1, 3)
    cp = np.asarray(contact_points, dtype=np.float64).reshape(-1, 3)
    cn = np.asarray(contact_normals, dtype=np.float64).reshape(-1, 3)
    if params.use_normals and (len(vn) != len(vp) or len(cn) != len(cp)):
        raise ValueError(
            f"normals: expected one per point (visual {len(vp)} vs {len(vn)}, "
            f"contacts {len(cp)} vs {len(cn)})"
        )
    fp, fd = _free_evidence(free_points, free_distances)
    if params.method == "voxel" and len(vp) > params.max_visual:
        vp, vn = voxel_average(vp, vn, params.max_visual)
    if len(vp) + len(cp) == 0:
        return GpisEstimate(params=params)
    sp, sn, sfp, sfd = support_prior(vp, cp, params)
    points = np.vstack([vp, sp, cp])
    normals = np.vstack([vn, sn, cn]) if params.use_normals else None
    fp, fd = np.vstack([sfp, fp]), np.concatenate([sfd, fd])
    free = dict(free_points=fp, free_values=-fd, free_noise=params.noise_free)
    gpis = params.make_gpis().fit(points, normals, **free)
    twin = params.make_variance_gpis()
    if twin is not None:
        twin.fit(points, normals, **free)
    return _finish(gpis, twin, len(vp), len(cp), params)


def _free_evidence(points, distances) -> tuple[np.ndarray, np.ndarray]:
    """Validated free points (M, 3) and distances (M,), m; empty when ``points`` is None."""
    if points is None:
        if distances is not None:
            raise ValueError("free_distances: given without free_points")
        return np.empty((0, 3)), np.empty(0)
    p = np.asarray(points, dtype=np.float64)
    if p.size == 0:
        p = p.reshape(0, 3)
    if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
        raise ValueError(f"free_points: expected a finite (M, 3) array, got shape {p.shape}")
    if distances is None:
        raise ValueError("free_distances: expected (M,) distances in m with free_points")
    d = np.broadcast_to(np.asarray(distances, dtype=np.float64), (len(p),)).copy()
    if not np.all(np.isfinite(d) & (d >= 0)):
        raise ValueError("free_distances: expected finite non-negative distances in m")
    return p, d


def mesh_bounds(points: np.ndarray, padding: float) -> np.ndarray:
    """Axis-aligned grid box around ``points``: (2, 3), padded by ``padding`` m and 15 %."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = max(padding, 0.15 * float(np.max(hi - lo)))
    return np.array([lo - pad, hi + pad])


def _finish(gpis: Gpis, twin, num_visual: int, num_contacts: int, params) -> GpisEstimate:
    bounds = mesh_bounds(gpis.contact_points, params.mesh_padding)
    support = None
    if params.support_z is not None:
        bounds[0, 2] = params.support_z - 0.01  # down to the support, whatever was seen
        bounds[1, 2] = max(bounds[1, 2], params.support_z + 0.02)
        support = (np.array([0.0, 0.0, 1.0]), float(params.support_z))
    size = bounds[1] - bounds[0]
    res = np.maximum(3, np.round(params.mesh_resolution * size / size.max())).astype(int)
    try:
        mesh, status = gpis.mesh(bounds, res, support=support), "ok"
    except ValueError as err:  # no zero crossing inside the box
        mesh, status = None, f"no mesh: {err}"
    return GpisEstimate(
        gpis=gpis,
        variance_gpis=twin,
        mesh=mesh,
        num_visual=num_visual,
        num_contacts=num_contacts,
        status=status,
        params=params,
    )
