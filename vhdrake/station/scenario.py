"""The station's scenario: kw-only config dataclasses, loaded from YAML and checked.

A scenario (YAML; the shipped ones in ``vhdrake/station/scenarios/``) describes the plant
settings, the robot's posture and servo gains, the table, the one object (from
:mod:`vhdrake.objects`, by name or mesh path, placed resting on the table or at a pose), the
head RGB-D camera, the wrist F/T sensor, the hand and the arm controller. :func:`load_scenario`
applies the defaults, then a file, then a YAML text on top (the text overrides single fields
of the file), e.g.::

    load_scenario(filename=SCENARIO_DIR / "default.yaml", text="camera: {enabled: false}")

Frames: W is the world (z up, floor at z = 0). Units are given per field.
"""

import copy
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import SimulatorConfig
from pydrake.systems.sensors import CameraConfig as DrakeCameraConfig
from pydrake.systems.sensors import CameraInfo

from vhdrake.core import resources
from vhdrake.core.config_types import misfit_field
from vhdrake.robot import armar6 as A
from vhdrake.robot.hand_contact import HAND_CONTACTS

SCENARIO_DIR = resources.scenarios_dir()  # the default scenarios (vhdrake/station/scenarios)
HEAD_CAMERA_CLIPPING = (0.05, 10.0)  # m, near and far clipping planes of the head camera


def _default_plant_config() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(
        time_step=0.002,  # s (SAP; the hand actuator is explicit and stable up to ~2 ms)
        contact_model="hydroelastic_with_fallback",
        discrete_contact_approximation="sap",
    )


@dataclass(kw_only=True)
class RobotConfig:
    posture: str = "nominal"  # a name in vhdrake.robot.armar6.POSTURES
    joint_positions: dict[str, float] = field(default_factory=dict)  # overrides, rad or m
    arm_kp: float = 2000.0  # N·m/rad, PD gain of the arm joints' actuators
    arm_kd: float = 60.0  # N·m·s/rad
    torso_kp: float = 2.0e5  # N/m
    torso_kd: float = 5.0e3  # N·s/m
    neck_kp: float = 200.0  # N·m/rad
    neck_kd: float = 10.0  # N·m·s/rad
    gravity_compensation: bool = True  # feed-forward gravity torques on the actuated joints


@dataclass(kw_only=True)
class TableConfig:
    size: list[float] = field(default_factory=lambda: [0.6, 1.0, 0.05])  # m: depth x, width y,
    # thickness z
    top_height: float = 0.85  # m, height of the table top above the floor
    center_xy: list[float] = field(default_factory=lambda: [0.65, -0.1])  # m, world x, y
    friction: float = 0.6  # Coulomb coefficient


@dataclass(kw_only=True)
class ObjectConfig:
    name: str = "box"  # library name (primitive or YCB) or a path to an .obj/.stl/.ply mesh
    scale: float = 1.0  # uniform scale of the source geometry
    params: dict[str, list[float]] = field(default_factory=dict)  # primitive dimensions, m
    # (scalars as one-element lists, e.g. radius: [0.03])
    mass: float = 0.0  # kg; 0 = from the library's density
    resting: bool = True  # True: placed upright on the table top at xy/yaw_deg
    xy: list[float] = field(default_factory=lambda: [0.65, -0.15])  # m, world x, y
    yaw_deg: float = 0.0  # deg, rotation about world z
    xyz: list[float] = field(default_factory=lambda: [0.65, -0.15, 0.95])  # m, if not resting
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # deg, if not resting
    collision: str = "auto"  # meshes: auto/coacd/convex_hull (see vhdrake.objects.load)


@dataclass(kw_only=True)
class CameraConfig:
    enabled: bool = True  # add the head RGB-D camera
    width: int = 640  # px
    height: int = 480  # px
    fov_x_deg: float = 58.0  # deg, horizontal field of view
    min_depth: float = 0.35  # m, closer reads 0
    max_depth: float = 3.5  # m, farther reads inf
    rate_hz: float = 30.0  # Hz, rendering rate (zero-order hold)
    depth_noise_std_at_1m: float = 0.0  # m, depth noise std at 1 m, grows with z²
    dropout_probability: float = 0.0  # probability a valid depth pixel reads 0
    sample_color_and_label: bool = False  # also sample colour and label images at rate_hz
    # (otherwise they render on demand when evaluated)
    # True: the depth image is rendered once, at t = 0, and held for the whole run (for apps
    # that look once at the start, as the grasp pipeline's S1; later frames only cost time)
    snapshot: bool = False


@dataclass(kw_only=True)
class WristFtConfig:
    bias: list[float] = field(default_factory=lambda: [0.0] * 6)  # N, N·m [f; tau]
    noise_std: list[float] = field(default_factory=lambda: [0.0] * 6)  # N, N·m
    noise_rate_hz: float = 1000.0  # Hz, rate of new noise samples


@dataclass(kw_only=True)
class HandConfig:
    finger_command: float = 0.0  # initial finger tendon command, 0 (open) – 1 (closed)
    thumb_command: float = 0.0  # initial thumb tendon command, 0 – 1
    # N, force limit of each hand motor (finger and thumb); None: TendonMotorParams' default
    max_motor_force: float | None = None
    # hand–object contact: "point" (the model's rigid capsules and palm box) or "hydroelastic"
    # (compliant pads, vhdrake.robot.hand_contact)
    contact: str = "point"
    pad_modulus: float = 1.0e6  # Pa, hydroelastic modulus of the pads (contact "hydroelastic")
    pad_resolution: float = 0.004  # m, resolution hint of the pads' tetrahedral meshes


@dataclass(kw_only=True)
class ControllerConfig:
    period: float = 0.01  # s, update period of the Cartesian controller
    kp_position: float = 3.0  # 1/s
    kp_rotation: float = 3.0  # 1/s
    max_linear_speed: float = 0.25  # m/s
    max_angular_speed: float = 1.0  # rad/s
    damping: float = 0.01  # damped pseudo-inverse λ (dimensionless)
    p_N: float = 1.5  # null-space joint-limit avoidance gain (thesis eq 4.7, dimensionless)
    # rad: a joint this close to its limit and driven into it leaves the Jacobian; None: never
    limit_margin: float | None = 0.01
    include_torso: bool = False  # also drive the prismatic torso (9 joints, 3-D null space)
    # add the target pose's twist to the proportional term (no v / kp lag behind a moving target)
    feedforward: bool = True


@dataclass(kw_only=True)
class Scenario:
    random_seed: int = 0  # default seed of the sensors' noise, a numeric parameter of each
    # noisy sensor's context (VhStation.set_noise_seed changes it per context)
    plant_config: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    simulator_config: SimulatorConfig = field(default_factory=SimulatorConfig)  # Drake's
    # (integrator, target real-time rate, ...); apply with ApplySimulatorConfig
    robot: RobotConfig = field(default_factory=RobotConfig)
    table: TableConfig = field(default_factory=TableConfig)
    object: ObjectConfig = field(default_factory=ObjectConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    wrist_ft: WristFtConfig = field(default_factory=WristFtConfig)
    hand: HandConfig = field(default_factory=HandConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)


def load_scenario(
    filename: str | Path | None = None,
    text: str | None = None,
    *,
    child_name: str | None = None,
    defaults: Scenario | None = None,
) -> Scenario:
    """Loads a :class:`Scenario`: ``defaults`` (default ``Scenario()``), then the YAML file
    ``filename``, then the YAML string ``text`` on top; either or both may be given (neither
    returns the defaults). A field the text sets replaces the file's; maps (e.g.
    ``object.params``) merge key by key. Unknown or malformed entries raise ``ValueError``
    naming the source; a missing file raises ``FileNotFoundError``."""
    scenario = Scenario() if defaults is None else copy.deepcopy(defaults)
    kw = {} if child_name is None else {"child_name": child_name}
    sources = []
    if filename is not None:
        if not Path(filename).is_file():
            raise FileNotFoundError(f"scenario file {filename} does not exist")
        sources.append((f"scenario file {filename}", {"filename": str(filename)}))
    if text is not None and text.strip():  # an empty overlay changes nothing
        sources.append(("scenario text", {"data": text}))
    for source, where in sources:
        try:
            scenario = yaml_load_typed(schema=Scenario, defaults=scenario, **where, **kw)
        except Exception as e:  # yaml / schema errors come as RuntimeError, yaml.YAMLError, ...
            raise ValueError(f"{source} is malformed: {_misfit(where, kw) or e}") from e
    validate_scenario(scenario)
    return scenario


def validate_scenario(s: Scenario) -> None:
    """Checks values the YAML schema cannot (sizes, ranges); raises ValueError naming the
    field."""

    def need(cond, what):
        if not cond:
            raise ValueError(f"scenario: {what}")

    need(s.plant_config.time_step > 0, "plant_config.time_step must be > 0 (discrete SAP plant)")
    need(len(s.table.size) == 3 and min(s.table.size) > 0, "table.size must be 3 positive m")
    need(len(s.table.center_xy) == 2, "table.center_xy must have 2 entries (m)")
    need(len(s.object.xy) == 2, "object.xy must have 2 entries (m)")
    need(len(s.object.xyz) == 3, "object.xyz must have 3 entries (m)")
    need(len(s.object.rpy_deg) == 3, "object.rpy_deg must have 3 entries (deg)")
    need(s.object.scale > 0, "object.scale must be > 0")
    need(s.object.mass >= 0, "object.mass must be >= 0 (0 = from density)")
    need(s.camera.width > 0 and s.camera.height > 0, "camera.width/height must be > 0")
    need(0 < s.camera.fov_x_deg < 180, "camera.fov_x_deg must be in (0, 180)")
    need(0 < s.camera.min_depth < s.camera.max_depth, "camera depth range must be 0 < min < max")
    need(s.camera.rate_hz > 0, "camera.rate_hz must be > 0")
    need(len(s.wrist_ft.bias) == 6, "wrist_ft.bias must have 6 entries")
    need(len(s.wrist_ft.noise_std) == 6, "wrist_ft.noise_std must have 6 entries")
    for name in ("finger_command", "thumb_command"):
        v = getattr(s.hand, name)
        need(0.0 <= v <= 1.0, f"hand.{name} must be in [0, 1], got {v}")
    f = s.hand.max_motor_force
    need(f is None or f > 0, f"hand.max_motor_force must be > 0 N or null, got {f}")
    need(
        s.hand.contact in HAND_CONTACTS,
        f"hand.contact must be one of {HAND_CONTACTS}, got {s.hand.contact!r}",
    )
    need(s.hand.pad_modulus > 0, f"hand.pad_modulus must be > 0 Pa, got {s.hand.pad_modulus}")
    r = s.hand.pad_resolution
    need(r > 0, f"hand.pad_resolution must be > 0 m, got {r}")
    need(s.controller.period > 0, "controller.period must be > 0")
    need(s.random_seed >= 0, f"random_seed must be >= 0, got {s.random_seed}")
    A.posture_dict(s.robot.posture)  # raises on unknown posture names


def _misfit(where: dict, kw: dict) -> str | None:
    """The scenario field whose value has the wrong type in a source (``{"data": text}`` or
    ``{"filename": f}``), as :func:`~vhdrake.core.config_types.misfit_field` words it."""
    try:
        text = where["data"] if "data" in where else Path(where["filename"]).read_text()
        data = yaml.safe_load(text)
    except (OSError, yaml.YAMLError):
        return None  # not YAML at all: Drake's message says where
    if "child_name" in kw and isinstance(data, dict):
        data = data.get(kw["child_name"])
    return misfit_field(Scenario, data)


def scenario_to_yaml(s: Scenario) -> str:
    """The YAML text of ``s`` (every field; :func:`load_scenario` reads it back)."""
    return yaml_dump_typed(s)


def drake_camera_config(cfg: CameraConfig) -> DrakeCameraConfig:
    """Drake's ``CameraConfig`` of the head camera (intrinsics, clipping, depth range, renderer
    and rate); its ``MakeCameras()`` are the station's render cameras. The station does not use
    ``ApplyCameraConfig``: that samples colour and label with the depth at ``fps`` (three
    renders a frame), while the station samples only the depth, adds noise after the hold and
    renders colour and label on demand (the robot self-filter reads the label)."""
    return DrakeCameraConfig(
        name="head_camera",
        width=cfg.width,
        height=cfg.height,
        focal=DrakeCameraConfig.FovDegrees(x=cfg.fov_x_deg),  # square pixels, centred
        clipping_near=HEAD_CAMERA_CLIPPING[0],
        clipping_far=HEAD_CAMERA_CLIPPING[1],
        z_near=cfg.min_depth,
        z_far=cfg.max_depth,
        renderer_name="vtk",
        fps=cfg.rate_hz,
        rgb=True,
        depth=True,
        label=True,
    )


def camera_info(cfg: CameraConfig) -> CameraInfo:
    """The head camera's intrinsics (px) for ``cfg``: square pixels, principal point at the
    image centre, focal length from ``fov_x_deg`` (as the render cameras)."""
    return drake_camera_config(cfg).MakeCameras()[1].core().intrinsics()


__all__ = [
    "SCENARIO_DIR",
    "CameraConfig",
    "ControllerConfig",
    "HandConfig",
    "ObjectConfig",
    "RobotConfig",
    "Scenario",
    "TableConfig",
    "WristFtConfig",
    "camera_info",
    "drake_camera_config",
    "load_scenario",
    "scenario_to_yaml",
    "validate_scenario",
]
