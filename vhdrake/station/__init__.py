"""The simulated ARMAR-6 station: scenario dataclasses and ``MakeVhStation``.

A scenario (YAML under ``apps/scenarios/``, loaded with :func:`load_scenario`) describes the
plant settings, the robot's posture and servo gains, the table, the one object (from
:mod:`vhdrake.objects`, by name or mesh path, placed resting on the table or at a pose), the head
RGB-D camera, the wrist F/T sensor, the hand and the arm controller. :func:`MakeVhStation` builds
the Diagram::

    arm.X_WG_desired ─► CartesianNullspaceController ─► desired state ─► ┐
    hand.finger_command, hand.thumb_command ─► TendonHandActuator ─τ──► plant (SAP) ─► outputs
                                   gravity compensation (InverseDynamics) ─u─► ┘
    scene_graph ─► RgbdSensor (VTK/EGL) ─► depth ZOH (30 Hz) ─► DepthCameraNoise ─► head_camera.*
    plant reaction forces ─► WristForceTorqueSensor ─► wrist_ft.wrench

Exported input ports: ``arm.X_WG_desired`` (abstract RigidTransform, world pose of the right
``right_tcp`` frame), ``hand.finger_command``, ``hand.thumb_command`` (vector(1), 0–1).
:func:`fix_station_inputs` fixes them (by default: hold the current hand pose, commands from the
scenario).

Exported output ports: ``plant.state``, ``plant.contact_results``, ``plant.body_poses``,
``query_object``, ``arm.desired_state``, ``arm.twist_command``, ``hand.tendon_state``,
``hand.tendon_tension``, ``wrist_ft.wrench`` and, with the camera enabled,
``head_camera.rgb_image``, ``head_camera.depth_image`` (ImageDepth32F, m),
``head_camera.label_image`` and ``head_camera.X_WC`` (abstract RigidTransform of the camera
frame C: z optical axis, x right, y down).

Named subsystems: ``plant``, ``scene_graph``, ``arm_controller``, ``hand_actuator``,
``wrist_ft_sensor``, ``head_camera`` (the RgbdSensor), ``head_camera_depth_hold``,
``head_camera_noise``, ``gravity_compensation``.

Camera timing: the depth image is rendered every ``1/rate_hz`` s and held; the held image is
empty until the first sample, which the first simulation step takes (t = 0). The colour and
label images render on demand when evaluated (set ``camera.sample_color_and_label`` to hold
them too). Known limitation: RenderEngineVtk rejects OBJ files without vertex normals, which
is how :mod:`vhdrake.objects` currently caches YCB meshes; use primitives in camera scenes.

Arm actuation: Drake PD-controlled joint actuators (implicit in SAP) take the controller's
[q_cmd; v_cmd]; the other actuated joints (torso, neck, left arm) hold the scenario posture;
gravity compensation is fed forward on the actuation input.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.common.yaml import yaml_load_typed
from pydrake.geometry import (
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    Role,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, MatrixGain, ZeroOrderHold
from pydrake.systems.sensors import (
    CameraInfo,
    ImageDepth32F,
    ImageLabel16I,
    ImageRgba8U,
    RgbdSensor,
)

from vhdrake import objects
from vhdrake.control.cartesian import CartesianGains
from vhdrake.robot import armar6 as A
from vhdrake.systems.controllers.cartesian_nullspace_controller import CartesianNullspaceController
from vhdrake.systems.controllers.tendon_hand_actuator import TendonHandActuator
from vhdrake.systems.sensors.depth_camera_noise import DepthCameraNoise
from vhdrake.systems.sensors.wrist_ft_sensor import WristForceTorqueSensor

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "apps" / "scenarios"


# --------------------------------------------------------------------------------- scenario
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


@dataclass(kw_only=True)
class WristFtConfig:
    bias: list[float] = field(default_factory=lambda: [0.0] * 6)  # N, N·m [f; tau]
    noise_std: list[float] = field(default_factory=lambda: [0.0] * 6)  # N, N·m
    noise_rate_hz: float = 1000.0  # Hz, rate of new noise samples


@dataclass(kw_only=True)
class HandConfig:
    finger_command: float = 0.0  # initial finger tendon command, 0 (open) – 1 (closed)
    thumb_command: float = 0.0  # initial thumb tendon command, 0 – 1


@dataclass(kw_only=True)
class ControllerConfig:
    period: float = 0.01  # s, update period of the Cartesian controller
    kp_position: float = 3.0  # 1/s
    kp_rotation: float = 3.0  # 1/s
    max_linear_speed: float = 0.25  # m/s
    max_angular_speed: float = 1.0  # rad/s
    damping: float = 0.01  # damped pseudo-inverse λ
    p_N: float = 1.5  # null-space joint-limit avoidance gain (eq 4.7)
    include_torso: bool = False  # also drive the prismatic torso (9 joints, 3-D null space)


@dataclass(kw_only=True)
class Scenario:
    random_seed: int = 0  # seeds the sensors' noise
    plant_config: MultibodyPlantConfig = field(default_factory=_default_plant_config)
    robot: RobotConfig = field(default_factory=RobotConfig)
    table: TableConfig = field(default_factory=TableConfig)
    object: ObjectConfig = field(default_factory=ObjectConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    wrist_ft: WristFtConfig = field(default_factory=WristFtConfig)
    hand: HandConfig = field(default_factory=HandConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)


def load_scenario(
    filename: str | Path | None = None, data: str | None = None, child_name: str | None = None
) -> Scenario:
    """Loads a :class:`Scenario` from a YAML file or string (exactly one); unknown or
    malformed entries raise ``ValueError`` naming the source."""
    if (filename is None) == (data is None):
        raise ValueError("load_scenario: give exactly one of filename or data")
    source = f"scenario file {filename}" if filename is not None else "scenario text"
    if filename is not None and not Path(filename).is_file():
        raise FileNotFoundError(f"{source} does not exist")
    try:
        kw = {"filename": str(filename)} if filename is not None else {"data": data}
        if child_name is not None:
            kw["child_name"] = child_name
        scenario = yaml_load_typed(schema=Scenario, **kw)
    except Exception as e:  # yaml / schema errors come as RuntimeError, yaml.YAMLError, ...
        raise ValueError(f"{source} is malformed: {e}") from e
    validate_scenario(scenario)
    return scenario


def validate_scenario(s: Scenario) -> None:
    """Checks values the YAML schema cannot (sizes, ranges); raises ValueError."""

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
    need(s.controller.period > 0, "controller.period must be > 0")
    A.posture_dict(s.robot.posture)  # raises on unknown posture names


def scenario_to_yaml(s: Scenario) -> str:
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(s)


# ------------------------------------------------------------------------------------ build
def _load_object(cfg: ObjectConfig):
    params = {}
    for k, v in cfg.params.items():
        params[k] = v[0] if len(v) == 1 else list(v)
    kw = dict(params)
    if cfg.mass > 0:
        kw["mass"] = cfg.mass
    try:
        return objects.load(cfg.name, scale=cfg.scale, collision=cfg.collision, **kw)
    except (ValueError, FileNotFoundError) as e:
        raise ValueError(f"scenario object.name={cfg.name!r}: {e}") from e


def _object_pose(cfg: ObjectConfig, obj, table: TableConfig) -> RigidTransform:
    if cfg.resting:
        return objects.resting_pose(
            obj, x=cfg.xy[0], y=cfg.xy[1], z_surface=table.top_height, yaw=np.radians(cfg.yaw_deg)
        )
    return RigidTransform(RollPitchYaw(np.radians(cfg.rpy_deg)), cfg.xyz)


def _add_table(plant: MultibodyPlant, cfg: TableConfig):
    sx, sy, sz = cfg.size
    X_WT = RigidTransform([cfg.center_xy[0], cfg.center_xy[1], cfg.top_height - sz / 2])
    shape = Box(sx, sy, sz)
    props = ProximityProperties()
    AddContactMaterial(friction=CoulombFriction(cfg.friction, cfg.friction), properties=props)
    AddRigidHydroelasticProperties(props)
    plant.RegisterCollisionGeometry(plant.world_body(), X_WT, shape, "table_top", props)
    plant.RegisterVisualGeometry(
        plant.world_body(), X_WT, shape, "table_top_visual", np.array([0.55, 0.42, 0.3, 1.0])
    )
    # Legs (visual only).
    for dx in (-1, 1):
        for dy in (-1, 1):
            X = RigidTransform(
                [
                    cfg.center_xy[0] + dx * (sx / 2 - 0.04),
                    cfg.center_xy[1] + dy * (sy / 2 - 0.04),
                    (cfg.top_height - sz) / 2,
                ]
            )
            plant.RegisterVisualGeometry(
                plant.world_body(),
                X,
                Box(0.04, 0.04, cfg.top_height - sz),
                f"table_leg_{dx}_{dy}",
                np.array([0.4, 0.3, 0.2, 1.0]),
            )


def _set_pd_gains(plant: MultibodyPlant, instance, cfg: RobotConfig):
    # (GetJointActuatorIndices(instance) is empty before Finalize(); walk all actuators.)
    for i in range(plant.num_actuators()):
        act = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if act.model_instance() != instance:
            continue
        name = act.joint().name()
        if name == A.TORSO_JOINT:
            gains = PdControllerGains(p=cfg.torso_kp, d=cfg.torso_kd)
        elif name in A.NECK_JOINTS:
            gains = PdControllerGains(p=cfg.neck_kp, d=cfg.neck_kd)
        else:
            gains = PdControllerGains(p=cfg.arm_kp, d=cfg.arm_kd)
        act.set_controller_gains(gains)


def camera_info(cfg: CameraConfig) -> CameraInfo:
    fov_y = 2 * np.arctan(np.tan(np.radians(cfg.fov_x_deg) / 2) * cfg.height / cfg.width)
    return CameraInfo(cfg.width, cfg.height, fov_y)


def MakeVhStation(scenario: Scenario | None = None, meshcat: Meshcat | None = None) -> Diagram:
    """Builds the station Diagram for ``scenario`` (default :class:`Scenario`); draws into
    ``meshcat`` (under ``/vhdrake/station``) when given. See the module docstring for ports."""
    s = Scenario() if scenario is None else scenario
    validate_scenario(s)
    obj = _load_object(s.object)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(s.plant_config, builder)
    if plant.time_step() <= 0:
        raise ValueError("scenario: plant_config.time_step must be > 0 (discrete SAP plant)")
    robot = A.add_armar6(plant, posture=s.robot.posture)
    if s.robot.joint_positions:
        A.set_default_posture(plant, robot, s.robot.joint_positions)
    _add_table(plant, s.table)
    object_instance = objects.add_object_to_plant(
        plant, obj, name="object", X_WO=_object_pose(s.object, obj, s.table)
    )
    _set_pd_gains(plant, robot, s.robot)
    plant.Finalize()

    nv = plant.num_velocities()
    arm_names = A.arm_joint_names("right")
    if s.controller.include_torso:
        arm_names = [A.TORSO_JOINT] + arm_names
    tcp = plant.GetFrameByName("right_tcp", robot)

    # Arm controller → desired state of the robot's PD-controlled actuators.
    gains = CartesianGains(
        kp_position=s.controller.kp_position,
        kp_rotation=s.controller.kp_rotation,
        max_linear_speed=s.controller.max_linear_speed,
        max_angular_speed=s.controller.max_angular_speed,
        damping=s.controller.damping,
        p_N=s.controller.p_N,
    )
    controller = builder.AddSystem(
        CartesianNullspaceController(plant, arm_names, tcp, gains, period=s.controller.period)
    )
    controller.set_name("arm_controller")
    builder.Connect(plant.get_state_output_port(), controller.plant_state_input_port())
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(robot)]
    n_act = len(actuators)
    q_default = plant.GetDefaultPositions()
    hold = np.zeros(2 * n_act)
    select = np.zeros((2 * n_act, 2 * len(arm_names)))
    for k, act in enumerate(actuators):
        joint = act.joint()
        hold[k] = q_default[joint.position_start()]
        if joint.name() in arm_names:
            a = arm_names.index(joint.name())
            hold[k] = 0.0
            select[k, a] = 1.0
            select[n_act + k, len(arm_names) + a] = 1.0
    hold_src = builder.AddSystem(ConstantVectorSource(hold))
    hold_src.set_name("hold_posture")
    arm_to_all = builder.AddSystem(MatrixGain(select))
    arm_to_all.set_name("arm_desired_state_selector")
    desired = builder.AddSystem(Adder(2, 2 * n_act))
    desired.set_name("desired_state")
    builder.Connect(controller.desired_state_output_port(), arm_to_all.get_input_port())
    builder.Connect(arm_to_all.get_output_port(), desired.get_input_port(0))
    builder.Connect(hold_src.get_output_port(), desired.get_input_port(1))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(robot))
    builder.ExportInput(controller.X_WG_desired_input_port(), "arm.X_WG_desired")
    builder.ExportOutput(controller.desired_state_output_port(), "arm.desired_state")
    builder.ExportOutput(controller.twist_command_output_port(), "arm.twist_command")

    # Gravity compensation feed-forward on the robot's actuators (u = Bᵀ-selection of -τ_g).
    if s.robot.gravity_compensation:
        gc = builder.AddSystem(
            InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation)
        )
        gc.set_name("gravity_compensation")
        B = np.zeros((n_act, nv))
        for k, act in enumerate(actuators):
            B[k, act.joint().velocity_start()] = 1.0
        to_u = builder.AddSystem(MatrixGain(B))
        to_u.set_name("gravity_to_actuation")
        builder.Connect(plant.get_state_output_port(), gc.get_input_port_estimated_state())
        builder.Connect(gc.get_output_port_generalized_force(), to_u.get_input_port())
        builder.Connect(to_u.get_output_port(), plant.get_actuation_input_port(robot))

    # Hand.
    hand = builder.AddSystem(
        TendonHandActuator(plant, "right", period=s.plant_config.time_step, model_instance=robot)
    )
    hand.set_name("hand_actuator")
    builder.Connect(plant.get_state_output_port(), hand.plant_state_input_port())
    builder.Connect(
        hand.generalized_force_output_port(), plant.get_applied_generalized_force_input_port()
    )
    builder.ExportInput(hand.finger_command_input_port(), "hand.finger_command")
    builder.ExportInput(hand.thumb_command_input_port(), "hand.thumb_command")
    builder.ExportOutput(hand.tendon_state_output_port(), "hand.tendon_state")
    builder.ExportOutput(hand.tendon_tension_output_port(), "hand.tendon_tension")

    # Wrist F/T.
    weld = plant.GetJointByName(A.weld_joint_name("right"), robot)
    ft = builder.AddSystem(
        WristForceTorqueSensor(
            plant,
            weld,
            plant.GetFrameByName("right_wrist_ft_sensor", robot),
            bias=s.wrist_ft.bias,
            noise_std=s.wrist_ft.noise_std,
            noise_rate_hz=s.wrist_ft.noise_rate_hz,
            seed=s.random_seed,
        )
    )
    ft.set_name("wrist_ft_sensor")
    builder.Connect(plant.get_reaction_forces_output_port(), ft.reaction_forces_input_port())
    builder.ExportOutput(ft.wrench_output_port(), "wrist_ft.wrench")

    # Head camera.
    if s.camera.enabled:
        scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
        C = plant.GetFrameByName("head_camera", robot)
        core = RenderCameraCore(
            "vtk", camera_info(s.camera), ClippingRange(0.05, 10.0), RigidTransform()
        )
        sensor = RgbdSensor(
            parent_id=plant.GetBodyFrameIdOrThrow(C.body().index()),
            X_PB=C.GetFixedPoseInBodyFrame(),
            color_camera=ColorRenderCamera(core, False),
            depth_camera=DepthRenderCamera(
                core, DepthRange(s.camera.min_depth, s.camera.max_depth)
            ),
        )
        camera = builder.AddSystem(sensor)
        camera.set_name("head_camera")
        builder.Connect(scene_graph.get_query_output_port(), camera.query_object_input_port())
        # Only the depth image is sampled (rendered every 1/rate_hz s and held): it feeds the
        # perception pipeline. Colour and label images render on demand when evaluated (each
        # render costs about as much as a depth frame, so sampling them all triples the cost).
        period = 1.0 / s.camera.rate_hz
        depth_hold = builder.AddSystem(ZeroOrderHold(period, AbstractValue.Make(ImageDepth32F())))
        depth_hold.set_name("head_camera_depth_hold")
        builder.Connect(camera.depth_image_32F_output_port(), depth_hold.get_input_port())
        noise = builder.AddSystem(
            DepthCameraNoise(
                s.camera.depth_noise_std_at_1m,
                s.camera.dropout_probability,
                s.camera.rate_hz,
                seed=s.random_seed,
            )
        )
        noise.set_name("head_camera_noise")
        builder.Connect(depth_hold.get_output_port(), noise.depth_image_input_port())
        color_port, label_port = camera.color_image_output_port(), camera.label_image_output_port()
        if s.camera.sample_color_and_label:
            holds = []
            for port, value in ((color_port, ImageRgba8U()), (label_port, ImageLabel16I())):
                hold = builder.AddSystem(ZeroOrderHold(period, AbstractValue.Make(value)))
                hold.set_name(f"head_camera_{port.get_name()}_hold")
                builder.Connect(port, hold.get_input_port())
                holds.append(hold.get_output_port())
            color_port, label_port = holds
        builder.ExportOutput(color_port, "head_camera.rgb_image")
        builder.ExportOutput(noise.depth_image_output_port(), "head_camera.depth_image")
        builder.ExportOutput(label_port, "head_camera.label_image")
        builder.ExportOutput(camera.body_pose_in_world_output_port(), "head_camera.X_WC")

    builder.ExportOutput(plant.get_state_output_port(), "plant.state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "plant.contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "plant.body_poses")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")

    if meshcat is not None:
        params = MeshcatVisualizerParams(prefix="vhdrake/station", role=Role.kIllustration)
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)

    diagram = builder.Build()
    diagram.set_name("vh_station")
    diagram.scenario = s  # for apps and tests (not used by the systems)
    diagram.object_model = obj
    diagram.object_instance = object_instance
    diagram.robot_instance = robot
    return diagram


def station_plant(station: Diagram) -> MultibodyPlant:
    return station.GetSubsystemByName("plant")


def fix_station_inputs(
    station: Diagram,
    context,
    X_WG_desired: RigidTransform | None = None,
    finger_command: float | None = None,
    thumb_command: float | None = None,
) -> RigidTransform:
    """Fixes the station's exported inputs in the station's ``context`` (its own root context,
    or its subcontext inside a larger diagram): the desired right TCP pose (default: the
    current pose, i.e. hold) and the hand commands (default: the scenario's).
    Returns the fixed X_WG_desired."""
    plant = station_plant(station)
    pctx = station.GetSubsystemContext(plant, context)
    if X_WG_desired is None:
        X_WG_desired = plant.GetFrameByName("right_tcp").CalcPoseInWorld(pctx)
    s = getattr(station, "scenario", Scenario())
    fc = s.hand.finger_command if finger_command is None else finger_command
    tc = s.hand.thumb_command if thumb_command is None else thumb_command
    station.GetInputPort("arm.X_WG_desired").FixValue(context, AbstractValue.Make(X_WG_desired))
    station.GetInputPort("hand.finger_command").FixValue(context, [fc])
    station.GetInputPort("hand.thumb_command").FixValue(context, [tc])
    return X_WG_desired


__all__ = [
    "CameraConfig",
    "ControllerConfig",
    "HandConfig",
    "MakeVhStation",
    "ObjectConfig",
    "RobotConfig",
    "Scenario",
    "TableConfig",
    "WristFtConfig",
    "fix_station_inputs",
    "load_scenario",
    "scenario_to_yaml",
    "station_plant",
    "validate_scenario",
]
