"""Kinematic ARMAR-6 right hand for grasp planning: vectorised closing against a mesh SDF.

The geometry is read from the model generator ``models/armar6/generate_armar6.py`` (the same
numbers that make ``armar6.sdf``), so the planning hand and the simulated hand agree:

* palm frame P (the body ``HandR_palm``): x along the fingers, −y out of the palm face, z from
  the pinky towards the index. The palm is a box; its front face (y = −half depth) is sampled.
* ``right_tcp`` frame T: z out of the palm face (the approach direction), x along the fingers.
* four fingers × 3 joints and the thumb × 2 joints; each segment is a capsule from its joint
  along the link's x axis (finger radius 9 mm, thumb 10 mm); θ = 0 open, π/2 closed.

Closing follows the tendon model (:mod:`vhdrake.control.tendon`): at tendon tension F every
free joint sits at its balance angle θ_i(F) (proximal joints leave their stop first), and a
joint that is blocked stays while the others go on. We step F through the free-closing table
(``n_steps`` shortenings from 0 to 1). When a segment touches the object (the capsule reaches
the surface: φ(axis point) ≥ −radius, φ positive inside) its joint and all joints proximal to
it are blocked (pushing further would push the segment into the object); the distal joints
continue (adaptive wrapping). Digits do not collide with each other or the palm (kinematic
model). Each closing is processed for a whole batch of hand poses at once; per digit there are
at most ``n_joints`` rounds, each one evaluating all remaining steps vectorised.

Before closing, :meth:`HandModel.settle` moves the open hand along its approach axis: back out
until nothing penetrates (the robot stops on contact), and, for planning, forward until the
first contact ("move in until the palm touches", §4.2.4); both by sphere tracing on the SDF.

Public API: :class:`HandModel` (``HandModel.armar6_right()``), :class:`ClosingResult`.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
from dataclasses import dataclass

import numpy as np

from vhdrake.control.tendon import TendonParams, finger_params, quasi_static_closing, thumb_params
from vhdrake.core import resources
from vhdrake.core.rotations import rotations_about_axis
from vhdrake.core.transforms import homogeneous, pose_inverse
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.robot.armar6 import FINGER_NAMES, finger_joint_names, thumb_joint_names

_GENERATOR = resources.armar6_generator()


@functools.cache
def _generator():
    """The ARMAR-6 model generator as a module (its constants and ``right_hand``)."""
    spec = importlib.util.spec_from_file_location("_vhdrake_generate_armar6", _GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@dataclass(frozen=True)
class Digit:
    """One tendon chain (a finger or the thumb) in the palm frame P.

    Fields: ``name``; ``joint_names`` (model joint names, proximal first); ``X_PJ0`` (4×4 pose
    of the first joint's frame, zero angle, in P); ``lengths`` (segment lengths, m); ``radius``
    (capsule radius, m); ``axis`` (joint axis in the link frames, unit); ``tendon``
    (:class:`TendonParams`); ``table`` (n_steps, n) free-closing joint angles, rad.
    """

    name: str
    joint_names: tuple[str, ...]
    X_PJ0: np.ndarray
    lengths: tuple[float, ...]
    radius: float
    axis: np.ndarray
    tendon: TendonParams
    table: np.ndarray
    table_points: np.ndarray | None  # (n_steps, n, s, 3) segment samples in P along the table

    @property
    def n_joints(self) -> int:
        return len(self.lengths)


@dataclass(frozen=True)
class ClosingResult:
    """Closed hands for a batch of B poses (object/mesh frame O, m).

    Fields:
        X_OP: (B, 4, 4) palm poses after settling; X_OT: (B, 4, 4) TCP poses after settling.
        travel: (B,) distance moved along the approach axis by settling (m; + = forward).
        theta: (B, 14) joint angles (rad) in ``HandModel.joint_names`` order.
        points, normals: (B, C, 3) contact points on the surface and outward unit normals.
        mask: (B, C) bool, which contact slots are real.
        links: (C,) slot names (14 segments, then ``palm0..palm{k-1}``).
        valid: (B,) False where settling failed (the hand stays in collision).
    """

    X_OP: np.ndarray
    X_OT: np.ndarray
    travel: np.ndarray
    theta: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    mask: np.ndarray
    links: tuple[str, ...]
    valid: np.ndarray

    def contacts(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Contact points (k, 3) and outward normals (k, 3) of hand ``b``."""
        m = self.mask[b] & self.valid[b]
        return self.points[b][m], self.normals[b][m]

    @property
    def num_contacts(self) -> np.ndarray:
        return np.sum(self.mask & self.valid[:, None], axis=1)


def _check_poses(name: str, X) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.shape == (4, 4):
        X = X[None]
    if X.ndim != 3 or X.shape[1:] != (4, 4) or not np.all(np.isfinite(X)):
        raise ValueError(f"{name}: expected finite (B, 4, 4) or (4, 4) poses, got {X.shape}")
    if len(X) == 0:
        raise ValueError(f"{name}: expected at least one pose")
    R = X[:, :3, :3]
    err = np.abs(np.einsum("bji,bjk->bik", R, R) - np.eye(3)).max()
    if err > 1e-6:
        raise ValueError(f"{name}: rotation blocks are not orthonormal (error {err:.2e})")
    return X


class HandModel:
    """Kinematic model of the ARMAR-6 right hand (geometry of ``armar6.sdf``).

    Attributes:
        digits: index, middle, ring, pinky, thumb (:class:`Digit`).
        joint_names: the 14 joint names (fingers proximal→distal, then thumb).
        X_PT: (4, 4) pose of the TCP in the palm frame.
        palm_center, palm_half: palm box centre and half-extents in P, m.
        palm_points: (k, 3) sample points on the palm's front face, in P.
        samples_per_segment: points sampled along each segment axis.
        palm_tolerance: a palm sample within this distance of the surface is a contact, m.
        X_TG: (4, 4) grasp centre point (GCP, Simox's term) in the TCP frame: where planners
            aim the approach axis. The TCP of the model sits at the finger bases (x = 0.14 m in
            P), where the proximal segments stand when curled; the region enclosed by palm and
            curled fingers is centred ``gcp_offset[0]`` m (default 2.5 cm) back along TCP x.
            The thumb stands in front of the palm face on the index side (palm z = 0.04 m), so
            objects meet the palm on the middle–pinky side: ``gcp_offset[1]`` m (default 2 cm)
            towards the pinky along −TCP y (TCP y = palm z).
    """

    def __init__(
        self,
        n_steps: int = 32,
        samples_per_segment: int = 3,
        palm_grid: tuple[int, int] = (4, 5),
        palm_tolerance: float = 0.003,
        max_palm_contacts: int = 4,
        gcp_offset: tuple[float, float] = (0.025, 0.02),
    ):
        if n_steps < 2 or samples_per_segment < 2:
            raise ValueError("n_steps and samples_per_segment: expected integers ≥ 2")
        g = _generator()
        links, joints, frames = g.right_hand("flange")
        jmap = {j.name: j for j in joints}
        palm = next(x for x in links if x.name == "HandR_palm")
        box = next(geo for geo in palm.geos if geo.kind == "box" and geo.collide)
        self.palm_center = np.array(box.xyz, dtype=float)
        self.palm_half = 0.5 * np.array(box.size, dtype=float)
        tcp = next(f for f in frames if f[0] == "right_tcp")
        self.X_PT = homogeneous(g.rpy_to_R(tcp[3]), tcp[2])
        self.X_TG = homogeneous(p=(-float(gcp_offset[0]), -float(gcp_offset[1]), 0.0))
        self.samples_per_segment = int(samples_per_segment)
        self.palm_tolerance = float(palm_tolerance)
        self.max_palm_contacts = int(max_palm_contacts)
        shorten = np.linspace(0.0, 1.0, int(n_steps))
        digits = []
        fnames = finger_joint_names("right")
        for k, fname in enumerate(FINGER_NAMES):
            names = tuple(fnames[3 * k : 3 * k + 3])
            tp = finger_params(fname.lower())
            digits.append(self._digit(fname.lower(), names, jmap, g, g.FINGER_RADIUS, tp, shorten))
        tp = thumb_params()
        digits.append(
            self._digit(
                "thumb", tuple(thumb_joint_names("right")), jmap, g, g.THUMB_RADIUS, tp, shorten
            )
        )
        self.digits: tuple[Digit, ...] = tuple(
            dataclasses.replace(d, table_points=self.digit_points(d, d.table)) for d in digits
        )
        self.joint_names: tuple[str, ...] = tuple(n for d in self.digits for n in d.joint_names)
        # Palm front face samples (y = min), inset by 5 mm from the edges.
        c, h = self.palm_center, self.palm_half
        xs = np.linspace(c[0] - h[0] + 0.005, c[0] + h[0] - 0.005, palm_grid[0])
        zs = np.linspace(c[2] - h[2] + 0.005, c[2] + h[2] - 0.005, palm_grid[1])
        X, Z = np.meshgrid(xs, zs, indexing="ij")
        self.palm_points = np.stack([X.ravel(), np.full(X.size, c[1] - h[1]), Z.ravel()], axis=1)
        self._offsets = np.concatenate([[0], np.cumsum([d.n_joints for d in self.digits])])
        self.links: tuple[str, ...] = tuple(
            f"{d.name}{k + 1}" for d in self.digits for k in range(d.n_joints)
        ) + tuple(f"palm{k}" for k in range(self.max_palm_contacts))

    @staticmethod
    def _digit(name, names, jmap, g, radius, tp, shorten) -> Digit:
        j0 = jmap[names[0]]
        lengths = tuple(float(x) for x in tp.segment_lengths)
        # The joints' link offsets must match the tendon model's segment lengths.
        for k in range(1, len(names)):
            assert abs(jmap[names[k]].xyz[0] - lengths[k - 1]) < 1e-12, names[k]
        table = np.array([quasi_static_closing(float(s), tp) for s in shorten])
        table[-1] = np.asarray(tp.joint_max)
        return Digit(
            name=name,
            joint_names=names,
            X_PJ0=homogeneous(g.rpy_to_R(j0.rpy), j0.xyz),
            lengths=lengths,
            radius=float(radius),
            axis=np.asarray(j0.axis, dtype=float),
            tendon=tp,
            table=np.maximum.accumulate(table, axis=0),
            table_points=None,
        )

    @classmethod
    def armar6_right(cls, **kwargs) -> HandModel:
        """The ARMAR-6 right hand (keyword arguments as in the constructor)."""
        return cls(**kwargs)

    @property
    def num_joints(self) -> int:
        return int(self._offsets[-1])

    # ------------------------------------------------------------------------- kinematics
    def digit_frames(self, digit: Digit, theta: np.ndarray) -> np.ndarray:
        """Link frames (..., n, 4, 4) in P of one digit at joint angles theta (..., n)."""
        theta = np.asarray(theta, dtype=float)
        R = rotations_about_axis(digit.axis, theta)  # (..., n, 3, 3)
        out = np.empty(theta.shape + (4, 4))
        X = np.broadcast_to(digit.X_PJ0, theta.shape[:-1] + (4, 4)).copy()
        for k in range(digit.n_joints):
            if k > 0:
                X[..., :3, 3] = X[..., :3, 3] + X[..., :3, 0] * digit.lengths[k - 1]
            X = X.copy()
            X[..., :3, :3] = X[..., :3, :3] @ R[..., k, :, :]
            out[..., k, :, :] = X
        return out

    def digit_points(self, digit: Digit, theta: np.ndarray) -> np.ndarray:
        """Sample points (..., n, s, 3) along each segment axis in P (s = samples_per_segment)."""
        F = self.digit_frames(digit, theta)
        t = np.linspace(0.0, 1.0, self.samples_per_segment)
        L = np.asarray(digit.lengths)
        along = F[..., :3, 0][..., None, :] * (L[:, None, None] * t[None, :, None])
        return F[..., :3, 3][..., None, :] + along

    def hand_points(self, theta) -> tuple[np.ndarray, np.ndarray]:
        """All segment sample points (..., 14·s, 3) in P at theta (..., 14), with radii."""
        theta = np.asarray(theta, dtype=float)
        pts, rad = [], []
        for i, d in enumerate(self.digits):
            th = theta[..., self._offsets[i] : self._offsets[i + 1]]
            p = self.digit_points(d, th)
            pts.append(p.reshape(p.shape[:-3] + (-1, 3)))
            rad.append(np.full(d.n_joints * self.samples_per_segment, d.radius))
        return np.concatenate(pts, axis=-2), np.concatenate(rad)

    def _open_points(self, theta=None) -> tuple[np.ndarray, np.ndarray]:
        """Palm samples and segment samples at joint angles ``theta`` ((14,) or (B, 14);
        default open), in P, with radii."""
        theta = np.zeros(self.num_joints) if theta is None else np.asarray(theta, dtype=float)
        pts, rad = self.hand_points(theta)
        palm = np.broadcast_to(self.palm_points, pts.shape[:-2] + self.palm_points.shape)
        p = np.concatenate([palm, pts], axis=-2)
        r = np.concatenate([np.zeros(len(self.palm_points)), rad])
        return p, r

    def preshape_steps(self, preshape, batch: int) -> np.ndarray:
        """Table steps (B, 5) of pre-shapes given as tendon closing fractions (B, 2) or (2,):
        (fingers, thumb) in [0, 1] (the "tendon %" of Fig 4.20 / 100); None = open."""
        K = len(self.digits[0].table)
        if preshape is None:
            return np.zeros((batch, len(self.digits)), dtype=int)
        f = np.asarray(preshape, dtype=float)
        f = np.broadcast_to(f, (batch, 2)) if f.shape in ((2,), (1, 2)) else f
        if f.shape != (batch, 2) or not np.all(np.isfinite(f)) or f.min() < 0 or f.max() > 1:
            raise ValueError(
                f"preshape: expected tendon fractions (fingers, thumb) in [0, 1], shape (2,) or "
                f"({batch}, 2), got {np.asarray(preshape).shape}"
            )
        k = np.rint(f * (K - 1)).astype(int)
        return np.concatenate([np.repeat(k[:, :1], len(self.digits) - 1, axis=1), k[:, 1:]], 1)

    def preshape_theta(self, preshape, batch: int = 1) -> np.ndarray:
        """Joint angles (B, 14) of pre-shapes (see :meth:`preshape_steps`), rad."""
        k = self.preshape_steps(preshape, batch)
        return np.concatenate([d.table[k[:, i]] for i, d in enumerate(self.digits)], axis=1)

    # ---------------------------------------------------------------------------- settle
    def settle(
        self,
        sdf: MeshSdf,
        X_OT,
        advance: bool,
        max_travel: float = 0.3,
        tolerance: float = 1e-3,
        min_step: float = 1e-3,
        max_iterations: int = 60,
        preshape=None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Moves open hands along their approach axis (TCP z) against the surface.

        Backs out until no palm sample and no open-finger capsule penetrates; with ``advance``
        then moves forward until the first touch (clearance below ``tolerance``), at most
        ``max_travel`` m, by sphere tracing with steps of at least ``min_step`` m (a step that
        ends inside backs off to the surface). Returns (X_OT settled (B, 4, 4), travel (B,) m,
        ok (B,) bool; ok is False where the hand still penetrates, or, with ``advance``,
        touched nothing). ``preshape``: the hands' pre-shapes (see :meth:`preshape_steps`).
        """
        X_OT = _check_poses("X_OT", X_OT)
        X_OP = X_OT @ pose_inverse(self.X_PT)
        R, o = X_OP[:, :3, :3], X_OP[:, :3, 3]
        if preshape is None:
            p_P, r = self._open_points()
            base = p_P @ np.swapaxes(R, 1, 2) + o[:, None, :]  # (B, k, 3)
        else:
            p_P, r = self._open_points(self.preshape_theta(preshape, len(X_OT)))
            base = p_P @ np.swapaxes(R, 1, 2) + o[:, None, :]
        a = X_OT[:, :3, 2]  # approach direction in O
        t = np.zeros(len(X_OT))

        def clearance(idx):
            pts = base[idx] + (t[idx, None] * a[idx])[:, None, :]
            return np.min(-sdf(pts) - r, axis=1)  # > 0 free, < 0 penetrating

        everyone = np.arange(len(t))
        c = clearance(everyone)
        for _ in range(max_iterations):  # back out (each point moves ≤ 1 per unit travel)
            bad = np.flatnonzero(c < 0)
            if len(bad) == 0:
                break
            t[bad] += c[bad] - 1e-4
            c[bad] = clearance(bad)
        ok = c >= 0
        if advance:
            touched = c < tolerance
            for _ in range(max_iterations):  # sphere tracing forwards, steps ≥ min_step
                go = np.flatnonzero(ok & ~touched & (t < max_travel))
                if len(go) == 0:
                    break
                step = np.minimum(np.maximum(c[go], min_step), max_travel - t[go] + 1e-9)
                t[go] += step
                c[go] = clearance(go)
                back = go[c[go] < 0]  # a minimum step went too deep: back off to the surface
                t[back] += c[back] - 1e-4
                if len(back):
                    c[back] = clearance(back)
                touched[go] |= c[go] < tolerance
            ok &= touched & (c >= 0) & (t <= max_travel + 1e-9)
        X_out = X_OT.copy()
        X_out[:, :3, 3] += t[:, None] * a
        return X_out, t, ok

    # ---------------------------------------------------------------------------- closing
    def close(
        self, sdf: MeshSdf, X_OT, advance: bool = False, preshape=None, **settle_kwargs
    ) -> ClosingResult:
        """Settles the pre-shaped hands at TCP poses X_OT (B, 4, 4) in the mesh frame and
        closes fingers and thumb on the surface (see the module docstring). ``preshape``:
        tendon fractions (fingers, thumb), (2,) or (B, 2), None = open."""
        X_OT, travel, valid = self.settle(
            sdf, X_OT, advance=advance, preshape=preshape, **settle_kwargs
        )
        B = len(X_OT)
        steps = self.preshape_steps(preshape, B)
        X_OP = X_OT @ pose_inverse(self.X_PT)
        R, o = X_OP[:, :3, :3], X_OP[:, :3, 3]
        theta = np.zeros((B, self.num_joints))
        nseg = self.num_joints
        C = nseg + self.max_palm_contacts
        cpts = np.zeros((B, C, 3))
        touch = np.zeros((B, C), dtype=bool)
        for i, d in enumerate(self.digits):
            th, hit = self._close_digit(sdf, d, R, o, steps[:, i])
            sl = slice(self._offsets[i], self._offsets[i + 1])
            theta[:, sl] = th
            touch[:, sl] = hit[0]
            cpts[:, sl] = hit[1]
        # Palm contacts: front-face samples within tolerance; at most max_palm_contacts.
        palm_W = self.palm_points @ np.swapaxes(R, 1, 2) + o[:, None, :]
        phi = sdf(palm_W)
        near = phi >= -self.palm_tolerance
        for b in np.flatnonzero(near.any(axis=1)):
            idx = np.flatnonzero(near[b])
            pick = _farthest_subset(palm_W[b, idx], self.max_palm_contacts, phi[b, idx])
            sel = idx[pick]
            touch[b, nseg : nseg + len(sel)] = True
            cpts[b, nseg : nseg + len(sel)] = palm_W[b, sel]
        points, normals = np.zeros_like(cpts), np.zeros_like(cpts)
        if np.any(touch):
            points[touch], normals[touch] = sdf.project(cpts[touch])
        return ClosingResult(
            X_OP=X_OP,
            X_OT=X_OT,
            travel=travel,
            theta=theta,
            points=points,
            normals=normals,
            mask=touch,
            links=self.links,
            valid=valid,
        )

    def _close_digit(self, sdf: MeshSdf, d: Digit, R: np.ndarray, o: np.ndarray, k_pre):
        """Closes one digit for all B hands from table steps ``k_pre`` (B,). Returns theta
        (B, n) and (touch (B, n) bool, deepest axis point per touching segment (B, n, 3) in O).
        Invariant: the free joints of hand b stand at table step ``start[b] − 1``."""
        B, n, K = len(R), d.n_joints, len(d.table)
        k_pre = np.asarray(k_pre, dtype=int)
        theta = d.table[k_pre].copy()
        blocked = np.full(B, -1)  # joints 0..blocked[b] are frozen
        start = k_pre + 1  # first table step still to try
        active = start < K
        touch = np.zeros((B, n), dtype=bool)
        deepest = np.zeros((B, n, 3))
        for _ in range(n + 1):
            act = np.flatnonzero(active)
            if len(act) == 0:
                break
            # Joint angles at the remaining steps for the active hands (frozen joints keep
            # theta); the first round uses the precomputed free-closing samples.
            k0 = int(start[act].min())
            th = np.broadcast_to(d.table[k0:], (len(act), K - k0, n)).copy()
            frozen = np.arange(n)[None, :] <= blocked[act][:, None]  # (A, n)
            if np.any(frozen):
                th = np.where(frozen[:, None, :], theta[act][:, None, :], th)
                pts = self.digit_points(d, th)  # (A, K', n, s, 3) in P
            else:
                pts = np.broadcast_to(d.table_points[k0:], (len(act),) + d.table_points[k0:].shape)
            Ra = np.swapaxes(R[act], 1, 2)
            pts_O = (pts.reshape(len(act), -1, 3) @ Ra + o[act][:, None, :]).reshape(pts.shape)
            pen = sdf(pts_O) + d.radius  # > 0 where the capsule reaches the surface
            seg_pen = pen.max(axis=-1)  # (A, K', n)
            free_seg = ~frozen  # frozen segments are already resting (or never touched)
            hit = (seg_pen >= 0) & free_seg[:, None, :]
            hit &= np.arange(k0, K)[None, :, None] >= start[act][:, None, None]
            any_hit = hit.any(axis=2)  # (A, K')
            has = any_hit.any(axis=1)
            k_hit = np.argmax(any_hit, axis=1)  # index into the window; step k0 + k_hit
            # Hands that touch nothing any more: finish on the table's last row.
            done = act[~has]
            theta[done] = th[~has, -1]
            active[done] = False
            a = np.flatnonzero(has)
            if len(a) == 0:
                continue
            b, k = act[a], k_hit[a]
            segs = hit[a, k]  # (H, n) segments touching at that step
            j = n - 1 - np.argmax(segs[:, ::-1], axis=1)  # most distal touching segment
            # All joints stand where they were before touching (step k − 1); those up to j
            # stay there, the distal ones continue from there.
            prev = th[a, np.maximum(k - 1, 0)]
            first = k == 0  # touching at the first step tried: stay where they stand
            prev[first] = theta[b[first]]
            theta[b] = prev
            touch[b] |= segs
            arg = np.argmax(pen[a, k], axis=-1)  # (H, n) deepest sample per segment
            q = np.take_along_axis(pts_O[a, k], arg[..., None, None], axis=2)[:, :, 0, :]
            deepest[b] = np.where(segs[..., None], q, deepest[b])
            blocked[b] = j
            start[b] = k0 + k
            active[b[j == n - 1]] = False
        return theta, (touch, deepest)


def _farthest_subset(points: np.ndarray, k: int, score: np.ndarray) -> np.ndarray:
    """Indices of up to k points: the best-scored first, then farthest-point sampling."""
    if len(points) <= k:
        return np.arange(len(points))
    chosen = [int(np.argmax(score))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    while len(chosen) < k:
        i = int(np.argmax(dist))
        chosen.append(i)
        dist = np.minimum(dist, np.linalg.norm(points - points[i], axis=1))
    return np.array(chosen)
