#!/usr/bin/env python3
"""Generates ``armar6.sdf``: our own ARMAR-6 model, written from public facts (DESIGN §5).

Run ``python models/armar6/generate_armar6.py`` to regenerate ``armar6.sdf`` next to this file;
both files are kept in git.

Conventions (ArmarX-like robot root): the ``platform`` frame has x to the robot's right, y
forward and z up. The arms' centre frame on the torso is yawed 90° so that its x points
forward and its y to the robot's left. The left arm follows the DESIGN table; the right arm
mirrors it in y (local mirror of every frame: positions (x, -y, z), rpy (-r, p, -y), joint axes
(-ax, ay, -az)), so that the right arm at q is the mirror image of the left arm at q. The hand
is written for the right side (palm frame: x along the fingers, -y out of the palm face, z from
the pinky towards the index) and mirrored for the left.

Each wrist flange carries a weld ``{side}_wrist_ft_weld`` to the hand's palm body whose origin is
the flange; the frame ``{side}_wrist_ft_sensor`` coincides with it (the 6-axis F/T sensor). The
frame ``{side}_tcp`` is the tool centre point between fingers and thumb, z out of the palm face
(approach direction), x along the fingers. ``head_camera`` is the depth-camera frame in Drake's
camera convention (z optical axis, x right, y down in the image).

Collision geometry is made of primitives. Collisions are filtered between the links of each
arm chain (incl. torso and palm), and between each palm and its own digits; digits of a hand
collide with each other and everything collides with the environment.
"""

import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SIDES = ("left", "right")

ARM_JOINTS = ["Cla1", "Sho1", "Sho2", "Sho3", "Elb1", "Elb2", "Wri1", "Wri2"]
ARM_VELOCITY_LIMIT = 1.71  # rad/s
ARM_MASSES = [3.55, 3.04, 3.46, 3.31, 2.64, 2.72, 1.62, 0.53]  # kg, links 1..8
FINGERS = {  # name: (base in palm frame [m], segment lengths [m])
    "Index": ((0.145, 0.0, 0.039), (0.056, 0.032, 0.027)),
    "Middle": ((0.152, 0.0, 0.0075), (0.060, 0.039, 0.030)),
    "Ring": ((0.147, 0.0, -0.026), (0.055, 0.037, 0.030)),
    "Pinky": ((0.130, 0.0, -0.055), (0.046, 0.027, 0.026)),
}
# The thumb opposes the fingers: its base sits at the heel of the palm, 1.2 cm in front of the
# palm face, between the middle and ring fingers' planes; open, it points straight out of the
# palm (-y, 9 cm); closing rotates it about +z towards the fingertips (+x), across the palm, so
# an object in front of the palm is held between the thumb and the fingers' proximal segments.
# (Chosen over the earlier base at (0.081, -0.047, 0.040) opened 45°, which closed into the
# index finger's plane: on the true meshes of 12 training objects with the table, the truly
# good candidates (P(FC) > 0.8) went from 2 % to 18 %; docs/results/candidates.md, "Hand model".)
THUMB = ((0.030, -0.030, -0.012), (0.044, 0.045))
# Open thumb direction in the palm frame: rotated from the fingers (+x) by this angle towards
# the palm normal (-y); closing rotates it back about +z towards the fingertips (opposition).
THUMB_OPEN_ANGLE = math.pi / 2
FINGER_RADIUS = 0.009  # m
THUMB_RADIUS = 0.010  # m
FLANGE_OFFSET = 0.14  # m, along z of the Wri2 link
HAND_JOINT_LIMIT = math.pi / 2  # rad
HAND_JOINT_DAMPING = 2e-3  # N·m·s/rad (friction of the joints and the glove; damps the
# whiffletree modes in which one finger closes while another opens at equal tension)
PALM_MASS = 0.55  # kg (palm, F/T flange adapter and motors)
SEGMENT_DENSITY = 1200.0  # kg/m^3, finger segments (plastic shells with metal joints)
CONTINUOUS = None


def rpy_to_R(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def R_to_rpy(R):
    p = math.asin(-max(-1.0, min(1.0, R[2, 0])))
    if abs(math.cos(p)) > 1e-9:
        r = math.atan2(R[2, 1], R[2, 2])
        y = math.atan2(R[1, 0], R[0, 0])
    else:
        r = math.atan2(-R[1, 2], R[1, 1])
        y = 0.0
    return (r, p, y)


def rpy_z_along(d):
    """rpy whose rotated z axis points along d."""
    d = np.asarray(d, float) / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, d)
    s, c = np.linalg.norm(v), float(z @ d)
    if s < 1e-12:
        return (0.0, 0.0, 0.0) if c > 0 else (math.pi, 0.0, 0.0)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    ang = math.atan2(s, c)
    R = np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K
    return R_to_rpy(R)


class Geo:
    """A primitive with a pose in its link frame; kind in {box, capsule, cylinder, sphere}."""

    def __init__(
        self, kind, size, xyz=(0, 0, 0), rpy=(0, 0, 0), collide=True, color=None, visual=True
    ):
        self.kind, self.size, self.xyz, self.rpy = kind, size, tuple(xyz), tuple(rpy)
        self.collide, self.color = collide, color or (0.75, 0.75, 0.78, 1.0)
        self.visual = visual


def capsule_between(a, b, radius, collide=True, color=None, shrink=0.0):
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    L = float(np.linalg.norm(d))
    u = d / L
    a2, b2 = a + shrink * u, b - shrink * u
    length = max(float(np.linalg.norm(b2 - a2)) - 2 * radius, 1e-4)
    return Geo("capsule", (radius, length), (a2 + b2) / 2, rpy_z_along(d), collide, color)


class Link:
    def __init__(self, name, mass, com, inertia_shape, geos=()):
        """inertia_shape: ("cylinder", r, L, rpy) or ("box", (sx,sy,sz), rpy) or ("sphere", r)."""
        self.name, self.mass, self.com = name, mass, tuple(com)
        self.inertia_shape, self.geos = inertia_shape, list(geos)


class Joint:
    def __init__(
        self, name, kind, parent, child, xyz, rpy, axis=None, limit=None, vel=None, damping=0.0
    ):
        self.name, self.kind, self.parent, self.child = name, kind, parent, child
        self.xyz, self.rpy, self.axis = tuple(xyz), tuple(rpy), axis
        self.limit, self.vel, self.damping = limit, vel, damping


def mirror_xyz(p):
    return (p[0], -p[1], p[2])


def mirror_rpy(rpy):
    return (-rpy[0], rpy[1], -rpy[2])


def mirror_axis(a):
    return (-a[0], a[1], -a[2])


def mirror_link(link, rename):
    shape = link.inertia_shape
    if shape[0] == "cylinder":
        shape = ("cylinder", shape[1], shape[2], mirror_rpy(shape[3]))
    elif shape[0] == "box":
        shape = ("box", shape[1], mirror_rpy(shape[2]))
    geos = [
        Geo(g.kind, g.size, mirror_xyz(g.xyz), mirror_rpy(g.rpy), g.collide, g.color)
        for g in link.geos
    ]
    return Link(rename(link.name), link.mass, mirror_xyz(link.com), shape, geos)


def mirror_joint(j, rename):
    return Joint(
        rename(j.name),
        j.kind,
        rename(j.parent),
        rename(j.child),
        mirror_xyz(j.xyz),
        mirror_rpy(j.rpy),
        None if j.axis is None else mirror_axis(j.axis),
        j.limit,
        j.vel,
        j.damping,
    )


def inertia_tensor(mass, shape):
    if shape[0] == "cylinder":
        _, r, L, rpy = shape
        Ixx = mass * (3 * r * r + L * L) / 12
        I0 = np.diag([Ixx, Ixx, mass * r * r / 2])
    elif shape[0] == "box":
        _, (sx, sy, sz), rpy = shape
        I0 = mass / 12 * np.diag([sy * sy + sz * sz, sx * sx + sz * sz, sx * sx + sy * sy])
    else:
        _, r = shape
        rpy = (0, 0, 0)
        I0 = np.eye(3) * 0.4 * mass * r * r
    R = rpy_to_R(rpy)
    return R @ I0 @ R.T


# ----------------------------------------------------------------------------------- arm chain
ARM_DARK = (0.25, 0.27, 0.30, 1.0)
ARM_LIGHT = (0.82, 0.82, 0.85, 1.0)


def left_arm(torso_link):
    """Left arm chain (links, joints); names use the prefix ArmL."""
    sho = (0.0, 0.28978, 0.07765)
    elb = (0.0, -0.055, 0.409)
    wri = (0.0, 0.0, 0.364)
    spec = [  # (joint, xyz, rpy, axis, limit, link mass, link inertia shape, geos)
        ("Cla1", (0, 0.09, 0), (0, 0, 0), (0, 0, 1), (-1.396, 1.396)),
        ("Sho1", sho, (0, 0, 0), (0, 0.966, 0.259), CONTINUOUS),
        ("Sho2", (0, 0, 0), (-math.pi / 2, 0, 0), (1, 0, 0), (-0.24, 3.1)),
        ("Sho3", (0, 0, 0), (0, math.pi / 2, math.pi / 2), (0, 0, 1), CONTINUOUS),
        ("Elb1", elb, (0, 0, 0), (1, 0, 0), (0.0, 2.51)),
        ("Elb2", (0, 0, 0), (0, 0, 0), (0, 0, 1), CONTINUOUS),
        ("Wri1", wri, (0, 0, 0), (0, -1, 0), (-0.64, 0.64)),
        ("Wri2", (0, 0, 0), (0, 0, math.pi / 2), (0, -1, 0), (-1.52, 1.52)),
    ]
    mid = lambda p: tuple(0.5 * np.asarray(p))  # noqa: E731
    inertia = [
        ("cylinder", 0.05, 0.30, rpy_z_along(sho)),
        mid(sho),
        ("sphere", 0.07),
        (0, 0, 0),
        ("sphere", 0.07),
        (0, 0, 0),
        ("cylinder", 0.055, 0.41, rpy_z_along(elb)),
        mid(elb),
        ("sphere", 0.06),
        (0, 0, 0),
        ("cylinder", 0.05, 0.36, (0, 0, 0)),
        mid(wri),
        ("sphere", 0.05),
        (0, 0, 0),
        ("cylinder", 0.04, 0.14, (0, 0, 0)),
        (0, 0, 0.07),
    ]
    geos = [
        [capsule_between((0, 0, 0), sho, 0.055, color=ARM_DARK)],
        [],
        [Geo("sphere", (0.075,), color=ARM_DARK)],
        [capsule_between((0, 0, 0.0), elb, 0.058, color=ARM_LIGHT, shrink=0.0)],
        [],
        [capsule_between((0, 0, 0.0), wri, 0.05, color=ARM_LIGHT)],
        [],
        [Geo("cylinder", (0.04, 0.10), (0, 0, 0.08), collide=True, color=ARM_DARK)],
    ]
    links, joints = [], []
    parent = torso_link
    for k, (jn, xyz, rpy, axis, limit) in enumerate(spec):
        lname = f"ArmL{k + 1}_{jn}_link"
        shape, com = inertia[2 * k], inertia[2 * k + 1]
        links.append(Link(lname, ARM_MASSES[k], com, shape, geos[k]))
        parent_frame = "arms_centre" if k == 0 else parent
        joints.append(
            Joint(
                f"ArmL{k + 1}_{jn}",
                "revolute",
                parent_frame,
                lname,
                xyz,
                rpy,
                axis,
                limit,
                ARM_VELOCITY_LIMIT,
                damping=0.5,
            )
        )
        parent = lname
    return links, joints


# ---------------------------------------------------------------------------------------- hand
HAND_GREY = (0.15, 0.15, 0.17, 1.0)
DIGIT_COLOR = (0.30, 0.30, 0.33, 1.0)


def segment_link(name, length, radius):
    mass = SEGMENT_DENSITY * math.pi * radius**2 * length
    rpy = (0, math.pi / 2, 0)  # cylinder axis along x
    # Collision: a capsule. Visual: a box of the same extent -- the renderer tessellates
    # capsules finely, and 28 curled capsules in view triple the depth camera's frame time.
    geo = capsule_between((0, 0, 0), (length, 0, 0), radius, color=DIGIT_COLOR)
    geo.visual = False
    box = Geo(
        "box",
        (length, 2 * radius, 2 * radius),
        (length / 2, 0, 0),
        collide=False,
        color=DIGIT_COLOR,
    )
    return Link(name, mass, (length / 2, 0, 0), ("cylinder", radius, length, rpy), [geo, box])


def right_hand(flange_link):
    """Right hand: palm welded at the flange, 4 fingers x 3 joints, thumb x 2."""
    links, joints, frames = [], [], []
    palm = "HandR_palm"
    # Palm frame in the flange frame: x_palm = z_flange (along the forearm),
    # y_palm = x_flange, z_palm = y_flange (the Wri2 axis lies along -z_palm).
    R = np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]], float)
    palm_geos = [
        Geo("box", (0.11, 0.036, 0.12), (0.075, 0.0, -0.008), color=HAND_GREY),
        Geo(
            "cylinder",
            (0.04, 0.02),
            (0.01, 0, 0),
            (0, math.pi / 2, 0),
            collide=False,
            color=(0.6, 0.6, 0.65, 1.0),
        ),
    ]
    links.append(
        Link(
            palm, PALM_MASS, (0.07, 0.0, -0.008), ("box", (0.11, 0.036, 0.12), (0, 0, 0)), palm_geos
        )
    )
    joints.append(
        Joint("ArmR_wrist_ft_weld", "fixed", flange_link, palm, (0, 0, FLANGE_OFFSET), R_to_rpy(R))
    )
    frames.append(("right_wrist_ft_sensor", palm, (0, 0, 0), (0, 0, 0)))
    frames.append(("right_tcp", palm, (0.14, -0.06, -0.005), (math.pi / 2, 0, 0)))
    for fname, (base, segs) in FINGERS.items():
        parent = palm
        for k, length in enumerate(segs):
            lname = f"HandR_{fname}{k + 1}_link"
            links.append(segment_link(lname, length, FINGER_RADIUS))
            xyz = base if k == 0 else (segs[k - 1], 0, 0)
            joints.append(
                Joint(
                    f"HandR_{fname}{k + 1}",
                    "revolute",
                    parent,
                    lname,
                    xyz,
                    (0, 0, 0),
                    (0, 0, -1),
                    (0.0, HAND_JOINT_LIMIT),
                    10.0,
                    damping=HAND_JOINT_DAMPING,
                )
            )
            parent = lname
    base, segs = THUMB
    parent = palm
    for k, length in enumerate(segs):
        lname = f"HandR_Thumb{k + 1}_link"
        links.append(segment_link(lname, length, THUMB_RADIUS))
        xyz, rpy = (base, (0, 0, -THUMB_OPEN_ANGLE)) if k == 0 else ((segs[k - 1], 0, 0), (0, 0, 0))
        joints.append(
            Joint(
                f"HandR_Thumb{k + 1}",
                "revolute",
                parent,
                lname,
                xyz,
                rpy,
                (0, 0, 1),
                (0.0, HAND_JOINT_LIMIT),
                10.0,
                damping=HAND_JOINT_DAMPING,
            )
        )
        parent = lname
    return links, joints, frames


# ---------------------------------------------------------------------------------------- body
def body():
    links = [
        Link(
            "platform",
            80.0,
            (0, 0, 0.35),
            ("box", (0.6, 0.6, 0.7), (0, 0, 0)),
            [
                Geo("box", (0.6, 0.6, 0.70), (0, 0, 0.35), color=(0.35, 0.35, 0.38, 1.0)),
                Geo("box", (0.16, 0.16, 0.45), (0, -0.12, 0.93), color=(0.5, 0.5, 0.55, 1.0)),
            ],
        ),
        Link(
            "torso",
            15.0,
            (0, 0, -0.05),
            ("box", (0.3, 0.3, 0.4), (0, 0, 0)),
            [Geo("box", (0.32, 0.26, 0.36), (0, -0.02, -0.12), color=ARM_LIGHT)],
        ),
        Link(
            "Neck_1_Yaw_link",
            0.6,
            (0, 0, 0.04),
            ("cylinder", 0.04, 0.08, (0, 0, 0)),
            [Geo("cylinder", (0.04, 0.08), (0, 0, -0.04), color=ARM_DARK)],
        ),
        Link(
            "Neck_2_Pitch_link",
            2.0,
            (0, 0.1, 0.12),
            ("box", (0.22, 0.24, 0.24), (0, 0, 0)),
            [
                Geo("box", (0.20, 0.22, 0.22), (0, 0.09, 0.13), color=ARM_LIGHT),
                Geo(
                    "box",
                    (0.18, 0.04, 0.04),
                    (0.0, 0.230, 0.193),
                    collide=False,
                    color=(0.05, 0.05, 0.05, 1.0),
                ),
            ],
        ),
    ]
    joints = [
        Joint(
            "TorsoJoint",
            "prismatic",
            "platform",
            "torso",
            (0, 0, 1.195),
            (0, 0, 0),
            (0, 0, 1),
            (-0.365, 0.0),
            0.3,
            damping=50.0,
        ),
        Joint(
            "Neck_1_Yaw",
            "revolute",
            "torso",
            "Neck_1_Yaw_link",
            (0, 0, 0.10 + 0.2685),
            (0, 0, 0),
            (0, 0, 1),
            (-1.0, 1.0),
            1.0,
            damping=0.5,
        ),
        Joint(
            "Neck_2_Pitch",
            "revolute",
            "Neck_1_Yaw_link",
            "Neck_2_Pitch_link",
            (0, 0, 0),
            (0, 0, 0),
            (1, 0, 0),
            (-0.8, 0.8),
            1.0,
            damping=0.5,
        ),
    ]
    frames = [
        ("arms_centre", "torso", (0, 0, 0.10), (0, 0, math.pi / 2)),
        # Camera: z along the head's forward (+y), x right (+x), y down (-z).
        ("head_camera", "Neck_2_Pitch_link", (0.033, 0.248, 0.193), (-math.pi / 2, 0, 0)),
    ]
    return links, joints, frames


def build():
    links, joints, frames = body()
    la_links, la_joints = left_arm("torso")
    rh_links, rh_joints, rh_frames = right_hand("ArmR8_Wri2_link")

    def to_right(n):
        return n.replace("ArmL", "ArmR")

    def to_left(n):
        return n.replace("HandR", "HandL").replace("ArmR", "ArmL").replace("right", "left")

    ra_links = [mirror_link(x, to_right) for x in la_links]
    ra_joints = [mirror_joint(j, to_right) for j in la_joints]
    for j in ra_joints:  # clavicle hangs off the (unmirrored) arms' centre frame
        j.parent = "arms_centre" if j.parent == "arms_centre" else j.parent
    lh_links = [mirror_link(x, to_left) for x in rh_links]
    lh_joints = [mirror_joint(j, to_left) for j in rh_joints]
    lh_frames = [(to_left(n), to_left(a), mirror_xyz(p), mirror_rpy(r)) for n, a, p, r in rh_frames]
    links += la_links + ra_links + lh_links + rh_links
    joints += la_joints + ra_joints + lh_joints + rh_joints
    frames += lh_frames + rh_frames
    return links, joints, frames


# ------------------------------------------------------------------------------------ emit SDF
def f(v):
    return " ".join(f"{x:.10g}" for x in v)


def geometry_xml(g):
    if g.kind == "box":
        return f"<box><size>{f(g.size)}</size></box>"
    if g.kind == "sphere":
        return f"<sphere><radius>{g.size[0]:.6g}</radius></sphere>"
    tag = g.kind
    return f"<{tag}><radius>{g.size[0]:.6g}</radius><length>{g.size[1]:.6g}</length></{tag}>"


def link_xml(link, pose_parent, xyz, rpy):
    I = inertia_tensor(link.mass, link.inertia_shape)
    out = [f'    <link name="{link.name}">']
    if pose_parent is not None:
        out.append(f'      <pose relative_to="{pose_parent}">{f(xyz)} {f(rpy)}</pose>')
    out += [
        "      <inertial>",
        f"        <pose>{f(link.com)} 0 0 0</pose>",
        f"        <mass>{link.mass:.6g}</mass>",
        "        <inertia>",
        f"          <ixx>{I[0, 0]:.6g}</ixx><ixy>{I[0, 1]:.6g}</ixy><ixz>{I[0, 2]:.6g}</ixz>",
        f"          <iyy>{I[1, 1]:.6g}</iyy><iyz>{I[1, 2]:.6g}</iyz><izz>{I[2, 2]:.6g}</izz>",
        "        </inertia>",
        "      </inertial>",
    ]
    for k, g in enumerate(link.geos):
        pose = f"<pose>{f(g.xyz)} {f(g.rpy)}</pose>"
        if g.visual:
            out += [
                f'      <visual name="visual_{k}">{pose}',
                f"        <geometry>{geometry_xml(g)}</geometry>",
                f"        <material><diffuse>{f(g.color)}</diffuse></material>",
                "      </visual>",
            ]
        if g.collide:
            out += [
                f'      <collision name="collision_{k}">{pose}',
                f"        <geometry>{geometry_xml(g)}</geometry>",
                "      </collision>",
            ]
    out.append("    </link>")
    return out


def joint_xml(j):
    out = [
        f'    <joint name="{j.name}" type="{j.kind}">',
        f"      <parent>{j.parent}</parent>",
        f"      <child>{j.child}</child>",
    ]
    if j.kind != "fixed":
        out.append(f"      <axis><xyz>{f(j.axis)}</xyz>")
        lim = j.limit if j.limit is not None else (-1e16, 1e16)
        effort = 0 if j.name.startswith("Hand") else 1000
        out.append(
            f"        <limit><lower>{lim[0]:.10g}</lower><upper>{lim[1]:.10g}</upper>"
            f"<effort>{effort}</effort><velocity>{j.vel:.6g}</velocity></limit>"
        )
        out.append(f"        <dynamics><damping>{j.damping:.6g}</damping></dynamics>")
        out.append("      </axis>")
    out.append("    </joint>")
    return out


def emit():
    links, joints, frames = build()
    child_joint = {j.child: j for j in joints}
    frame_names = {n for n, *_ in frames}
    lines = [
        '<?xml version="1.0"?>',
        "<!-- Generated by generate_armar6.py; do not edit by hand. -->",
        '<sdf version="1.9">',
        '  <model name="armar6">',
    ]
    for link in links:
        j = child_joint.get(link.name)
        if j is None:
            lines += link_xml(link, None, None, None)
        else:
            lines += link_xml(link, j.parent, j.xyz, j.rpy)
    for n, attached, xyz, rpy in frames:
        lines.append(
            f'    <frame name="{n}" attached_to="{attached}">'
            f'<pose relative_to="{attached}">{f(xyz)} {f(rpy)}</pose></frame>'
        )
    for j in joints:
        assert j.parent in frame_names or any(x.name == j.parent for x in links), j.parent
        lines += joint_xml(j)
    # Collision filters.
    for side, A, H in (("left", "ArmL", "HandL"), ("right", "ArmR", "HandR")):
        arm = ["torso"] + [x.name for x in links if x.name.startswith(A)] + [f"{H}_palm"]
        lines.append(f'    <drake:collision_filter_group name="{side}_arm_chain">')
        lines += [f"      <drake:member>{m}</drake:member>" for m in arm]
        lines.append(
            f"      <drake:ignored_collision_filter_group>{side}_arm_chain"
            "</drake:ignored_collision_filter_group>"
        )
        lines.append("    </drake:collision_filter_group>")
        digits = [x.name for x in links if x.name.startswith(H) and x.name != f"{H}_palm"]
        lines.append(f'    <drake:collision_filter_group name="{side}_digits">')
        lines += [f"      <drake:member>{m}</drake:member>" for m in digits]
        lines.append("    </drake:collision_filter_group>")
        lines.append(f'    <drake:collision_filter_group name="{side}_palm">')
        lines.append(f"      <drake:member>{H}_palm</drake:member>")
        lines.append(
            f"      <drake:ignored_collision_filter_group>{side}_digits"
            "</drake:ignored_collision_filter_group>"
        )
        lines.append("    </drake:collision_filter_group>")
    lines.append('    <drake:collision_filter_group name="body">')
    lines += [
        f"      <drake:member>{m}</drake:member>"
        for m in ("platform", "torso", "Neck_1_Yaw_link", "Neck_2_Pitch_link")
    ]
    lines.append(
        "      <drake:ignored_collision_filter_group>body</drake:ignored_collision_filter_group>"
    )
    lines.append("    </drake:collision_filter_group>")
    lines += ["  </model>", "</sdf>", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    (HERE / "armar6.sdf").write_text(emit())
    print(f"wrote {HERE / 'armar6.sdf'}")
