"""Kinematic ARMAR-6 right hand for grasp planning: vectorised closing against a mesh SDF.

The geometry is read from the model generator ``models/armar6/generate_armar6.py`` (the same
numbers that make ``armar6.sdf``), so the planning hand and the simulated hand agree:

* palm frame P (the body ``HandR_palm``): x along the fingers, −y out of the palm face, z from
  the pinky towards the index. The palm is a box; its front face (y = −half depth) is sampled.
* ``right_tcp`` frame T: z out of the palm face (the approach direction), x along the fingers.
* four fingers × 3 joints and the thumb × 2; each segment is its ``armar6.sdf`` collision
  capsule on the link's x axis, caps within the segment (radius 9 mm, thumb 10 mm); θ ∈ [0, π/2].

Closing follows the tendon model (:mod:`vhdrake.control.tendon`): at tendon tension F every
free joint sits at its balance angle θ_i(F) (proximal joints leave their stop first), and a
joint that is blocked stays while the others go on. We step F through the free-closing table
(``n_steps`` shortenings from 0 to 1). When a segment touches the object (the capsule reaches
the surface: φ(axis point) ≥ −radius, φ positive inside) its joint and all joints proximal to
it are blocked (pushing further would push the segment into the object); the distal joints
continue (adaptive wrapping). Digits do not collide with each other or the palm (kinematic
model). Each closing is processed for a whole batch of hand poses at once; per digit there are
at most ``n_joints`` rounds, each one finding every hand's next stop in one compiled pass
(:func:`~vhdrake.grasping.closing.first_stops`) that stops at the first touching step.

Before closing, :meth:`HandModel.settle` moves the open hand along its approach axis: back out
until nothing penetrates (the robot stops on contact), and, for planning, forward until the
first contact ("move in until the palm touches", §4.2.4); both by sphere tracing on the SDF.
With a ``support`` (:class:`~vhdrake.grasping.support.SupportPlane`, the table top) the hand
also keeps out of it: settling backs the open hand (palm, wrist cylinder, proximal segments;
all digits without ``support_deflect``) out of the table; a digit whose distal segment meets
it slides on (``support_slide``, :func:`~vhdrake.grasping.closing.slide_on_support`).

Public API: :class:`HandModel` (``HandModel.armar6_right()``), :class:`ClosingResult` (from
:mod:`vhdrake.grasping.closing`).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util

import numpy as np

from vhdrake.control.tendon import finger_params, quasi_static_closing, thumb_params
from vhdrake.core import resources
from vhdrake.core.rotations import rotations_about_axis
from vhdrake.core.transforms import homogeneous, pose_inverse
from vhdrake.grasping.closing import (
    ClosingResult,
    Digit,
    check_poses,
    farthest_subset,
    first_stops,
    segment_axes,
    slide_on_support,
    support_grid,
)
from vhdrake.grasping.sdf import MeshSdf
from vhdrake.grasping.support import SupportPlane
from vhdrake.robot.armar6 import FINGER_NAMES, finger_joint_names, thumb_joint_names

_GENERATOR = resources.armar6_generator()


@functools.cache
def _generator():
    """The ARMAR-6 model generator as a module (its constants and ``right_hand``)."""
    spec = importlib.util.spec_from_file_location("_vhdrake_generate_armar6", _GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
        wrist_radius: float = 0.04,
        wrist_cylinder: bool = True,
        support_slide: bool = True,
        support_deflect: bool = False,
        support_levels: int = 8,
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
        self.support_slide = bool(support_slide)
        # ``support_deflect``: only the palm and proximal segments of the open hand stop there
        self.support_deflect = bool(support_deflect)
        seg0 = [
            np.repeat(np.arange(d.n_joints) == 0, self.samples_per_segment) for d in self.digits
        ]
        self._rigid = np.concatenate([np.ones(palm_grid[0] * palm_grid[1], dtype=bool), *seg0])
        self.support_levels = int(support_levels)
        self._grids = {d.name: support_grid(d.table, self.support_levels) for d in self.digits}
        self._grid_points = {d.name: self.digit_points(d, self._grids[d.name]) for d in self.digits}
        # Palm front face samples (y = min), inset by 5 mm from the edges.
        c, h = self.palm_center, self.palm_half
        xs = np.linspace(c[0] - h[0] + 0.005, c[0] + h[0] - 0.005, palm_grid[0])
        zs = np.linspace(c[2] - h[2] + 0.005, c[2] + h[2] - 0.005, palm_grid[1])
        X, Z = np.meshgrid(xs, zs, indexing="ij")
        self.palm_points = np.stack([X.ravel(), np.full(X.size, c[1] - h[1]), Z.ravel()], axis=1)
        # Checked against the support only: the palm box's corners and the wrist behind the
        # flange. ``wrist_cylinder``: armar6.sdf's collision cylinder of ArmR8_Wri2_link
        # (radius ``wrist_radius`` m on the palm's x axis, x = −0.11 … −0.01 m: its two end
        # discs) and the wrist joints' centre (x = −0.14 m, where the forearm capsule ends);
        # otherwise spheres of ``wrist_radius`` m at x = 0, −0.07, −0.14 m.
        corners = c + h * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        self.wrist_cylinder = bool(wrist_cylinder)
        if self.wrist_cylinder:
            wrist = np.array([[-0.11, 0, 0], [-0.01, 0, 0], [-0.14, 0, 0]])
            radii = [wrist_radius, wrist_radius, 0.0]
        else:
            wrist = np.array([[0.0, 0, 0], [-0.07, 0, 0], [-0.14, 0, 0]])
            radii = [wrist_radius] * 3
        self.support_points = np.vstack([corners, wrist])
        self.support_radii = np.r_[np.zeros(8), np.asarray(radii, dtype=float)]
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
        """Sample points (..., n, s, 3) on each segment's capsule axis (``segment_axes``), in P."""
        F, t = self.digit_frames(digit, theta), np.linspace(0.0, 1.0, self.samples_per_segment)
        start, axis = segment_axes(digit)
        along = start[:, None, None] + axis[:, None, None] * t[None, :, None]
        return F[..., :3, 3][..., None, :] + F[..., :3, 0][..., None, :] * along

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

    def support_clearance_radii(self, R, support: SupportPlane) -> np.ndarray:
        """How far (B, len(support_points)) the hand reaches below each support point towards
        the support, m, for palm rotations R (B, 3, 3) in the support's frame: the wrist
        cylinder's end discs reach ``wrist_radius · sin(angle between its axis and the
        normal)`` below their centres."""
        r = np.broadcast_to(self.support_radii, (len(R), len(self.support_radii))).copy()
        if self.wrist_cylinder:
            along = np.einsum("bj,j->b", R[:, :, 0], support.normal)  # palm x · normal
            r[:, 8:10] *= np.sqrt(np.clip(1.0 - along**2, 0.0, 1.0))[:, None]
        return r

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
        support: SupportPlane | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Moves open hands along their approach axis (TCP z) against the surface.

        Backs out until no palm sample and no open-finger capsule penetrates; with ``advance``
        then moves forward until the first touch (clearance below ``tolerance``), at most
        ``max_travel`` m, by sphere tracing with steps of at least ``min_step`` m (a step that
        ends inside backs off to the surface). Returns (X_OT settled (B, 4, 4), travel (B,) m,
        ok (B,) bool; ok is False where the hand still penetrates, or, with ``advance``,
        touched nothing). ``preshape``: the hands' pre-shapes (see :meth:`preshape_steps`);
        ``support``: the table, an obstacle (not a touch) in the mesh's frame.
        """
        X_OT = check_poses("X_OT", X_OT)
        X_OP = X_OT @ pose_inverse(self.X_PT)
        R, o = X_OP[:, :3, :3], X_OP[:, :3, 3]
        th = None if preshape is None else self.preshape_theta(preshape, len(X_OT))
        p_P, r = self._open_points(th)
        base = p_P @ np.swapaxes(R, 1, 2) + o[:, None, :]  # (B, k, 3)
        a = X_OT[:, :3, 2]  # approach direction in O
        t = np.zeros(len(X_OT))
        if support is not None:
            extra = self.support_points @ np.swapaxes(R, 1, 2) + o[:, None, :]
            rigid = self._rigid if self.support_deflect else slice(None)
            h0 = support.height(np.concatenate([base[:, rigid], extra], axis=1))
            h0 -= np.concatenate(
                [
                    np.broadcast_to(r[rigid], h0.shape[:1] + r[rigid].shape),
                    self.support_clearance_radii(R, support),
                ],
                axis=1,
            )
            rate = a @ support.normal  # height gained per unit travel

        def clearance(idx):
            pts = base[idx] + (t[idx, None] * a[idx])[:, None, :]
            c = np.min(-sdf(pts) - r, axis=1)  # > 0 free, < 0 penetrating
            if support is not None:
                c = np.minimum(c, np.min(h0[idx], axis=1) + t[idx] * rate[idx])
            return c

        everyone = np.arange(len(t))
        c = clearance(everyone)
        stuck = np.zeros(len(t), dtype=bool)
        for _ in range(max_iterations):  # back out (each point moves ≤ 1 per unit travel)
            bad = np.flatnonzero((c < 0) & ~stuck)
            if len(bad) == 0:
                break
            t[bad] += c[bad] - 1e-4
            c[bad] = clearance(bad)
            if support is not None:  # backing out goes deeper into the table: give up
                stuck[bad[t[bad] < -max_travel]] = True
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
        self,
        sdf: MeshSdf,
        X_OT,
        advance: bool = False,
        preshape=None,
        support: SupportPlane | None = None,
        **settle_kwargs,
    ) -> ClosingResult:
        """Settles the pre-shaped hands at TCP poses X_OT (B, 4, 4) in the mesh frame and
        closes fingers and thumb on the surface (see the module docstring). ``preshape``:
        tendon fractions (fingers, thumb), (2,) or (B, 2), None = open; ``support``: the
        table in the mesh's frame (None: no table)."""
        X_OT, travel, valid = self.settle(
            sdf, X_OT, advance=advance, preshape=preshape, support=support, **settle_kwargs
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
            th, hit = self._close_digit(sdf, d, R, o, steps[:, i], support)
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
            pick = farthest_subset(palm_W[b, idx], self.max_palm_contacts, phi[b, idx])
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

    def _close_digit(self, sdf: MeshSdf, d: Digit, R, o, k_pre, support=None):
        """Closes one digit for all B hands from table steps ``k_pre`` (B,). Returns theta
        (B, n) and (touch (B, n) bool, deepest axis point per touching segment (B, n, 3) in O).
        A segment that reaches the ``support`` stops like one on the object, without contact;
        with ``support_slide`` a digit whose first stop is the table slides along it instead
        (:func:`~vhdrake.grasping.closing.slide_on_support`).
        Invariant: the free joints of hand b stand at table step ``start[b] − 1``."""
        B, n, K = len(R), d.n_joints, len(d.table)
        k_pre = np.asarray(k_pre, dtype=int)
        theta = d.table[k_pre].copy()
        blocked = np.full(B, -1)  # joints 0..blocked[b] are frozen
        start = k_pre + 1  # first table step still to try
        active = start < K
        touch = np.zeros((B, n), dtype=bool)
        deepest = np.zeros((B, n, 3))
        slide_b, slide_k = [], []  # hands whose digit first meets the table, and the step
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
                pts = d.table_points[None, k0:]  # the same samples for every hand
            free_seg = ~frozen  # frozen segments are already resting (or never touched)
            k_stop, stopped, on_object, deepest_O = first_stops(
                pts, R[act], o[act], start[act] - k0, free_seg, d.radius, sdf, support
            )
            has = k_stop >= 0
            k_hit = np.maximum(k_stop, 0)  # index into the window; step k0 + k_hit
            # Hands that touch nothing any more: finish on the table's last row.
            done = act[~has]
            theta[done] = th[~has, -1]
            active[done] = False
            a = np.flatnonzero(has)
            if len(a) == 0:
                continue
            b, k = act[a], k_hit[a]
            segs = stopped[a]  # (H, n) segments stopped at that step (object or table)
            obj = on_object[a]  # object contacts
            if support is not None and self.support_slide:
                # only the table, by a distal segment, nothing frozen yet: slide on it
                sl = ~obj.any(axis=1) & (blocked[b] < 0) & ~segs[:, 0]
                slide_b.append(b[sl])
                slide_k.append(k0 + k[sl])
                active[b[sl]] = False
                a, b, k, segs, obj = a[~sl], b[~sl], k[~sl], segs[~sl], obj[~sl]
            j = n - 1 - np.argmax(segs[:, ::-1], axis=1)  # most distal touching segment
            segs = obj
            # All joints stand where they were before touching (step k − 1); those up to j
            # stay there, the distal ones continue from there.
            prev = th[a, np.maximum(k - 1, 0)]
            first = k == 0  # touching at the first step tried: stay where they stand
            prev[first] = theta[b[first]]
            theta[b] = prev
            touch[b] |= segs
            deepest[b] = np.where(segs[..., None], deepest_O[a], deepest[b])
            blocked[b] = j
            start[b] = k0 + k
            active[b[j == n - 1]] = False
        if slide_b and len(sb := np.concatenate(slide_b)):
            sk = np.concatenate(slide_k)
            g, gp = self._grids[d.name], self._grid_points[d.name]
            th_s, t, q = slide_on_support(
                g, gp, d.table, d.radius, sdf, R[sb], o[sb], support, sk, self.support_levels
            )
            theta[sb], touch[sb], deepest[sb] = th_s, t, q
        return theta, (touch, deepest)
