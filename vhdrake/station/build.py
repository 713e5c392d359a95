"""``MakeVhStation``: the simulated ARMAR-6 station Diagram for a :class:`Scenario`.

:func:`MakeVhStation` builds (names of the subsystems in brackets)::

    arm.X_WG_desired ─► CartesianNullspaceController ─► desired state ─► ┐
    hand.finger_command, hand.thumb_command ─► TendonHandActuator ─τ──► plant (SAP) ─► outputs
                                   gravity compensation (InverseDynamics) ─u─► ┘
    scene_graph ─► RgbdSensor (VTK/EGL) ─► depth ZOH (30 Hz) ─► DepthCameraNoise ─► head_camera.*
    plant reaction forces ─► WristForceTorqueSensor ─► wrist_ft.wrench

and returns it as a :class:`VhStation`, a Diagram with typed handles to its parts (plant,
scene graph, model instances, object model, scenario, noisy sensors).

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

Randomness: the sensors' noise seed is a numeric parameter of the context, by default
``scenario.random_seed``; :meth:`VhStation.set_noise_seed` sets it in one context, so the
same diagram runs any seed. (pydrake does not call Python overrides of
``SetRandomParameters``, so ``SetRandomContext`` leaves the seed at its default.)

Camera timing: the depth image is rendered every ``1/rate_hz`` s and held; the held image is
empty until the first sample, which the first simulation step takes (t = 0); with
``camera.snapshot`` that first sample is the only one (the grasp pipeline looks once). The
colour and label images render on demand when evaluated (set
``camera.sample_color_and_label`` to hold them too). RenderEngineVtk needs OBJ files with
vertex normals, which is how :mod:`vhdrake.objects` caches meshes.

Arm actuation: Drake PD-controlled joint actuators (implicit in SAP) take the controller's
[q_cmd; v_cmd]; the other actuated joints (torso, neck, left arm) hold the scenario posture;
gravity compensation is fed forward on the actuation input.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    Box,
    MakeRenderEngineVtk,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    RenderEngineVtkParams,
    Role,
    SceneGraph,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import (
    Frame,
    JointActuatorIndex,
    ModelInstanceIndex,
    PdControllerGains,
    RigidBody,
)
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import Adder, ConstantVectorSource, MatrixGain, ZeroOrderHold
from pydrake.systems.sensors import ImageDepth32F, ImageLabel16I, ImageRgba8U, RgbdSensor

from vhdrake import objects
from vhdrake.control.cartesian import CartesianGains
from vhdrake.robot import armar6 as A
from vhdrake.robot.hand_contact import make_hand_compliant
from vhdrake.station.scenario import (
    ObjectConfig,
    RobotConfig,
    Scenario,
    TableConfig,
    drake_camera_config,
    validate_scenario,
)
from vhdrake.systems.controllers.cartesian_nullspace_controller import CartesianNullspaceController
from vhdrake.systems.controllers.tendon_hand_actuator import TendonHandActuator, TendonMotorParams
from vhdrake.systems.sensors.depth_camera_noise import DepthCameraNoise
from vhdrake.systems.sensors.wrist_ft_sensor import WristForceTorqueSensor


@dataclass(frozen=True, kw_only=True)
class StationInfo:
    """What :func:`MakeVhStation` built, besides its ports (all owned by the station)."""

    scenario: Scenario  # the scenario it was built from (a copy taken at build time)
    robot_instance: ModelInstanceIndex  # ARMAR-6 in the plant
    object_instance: ModelInstanceIndex  # the one object in the plant
    object_model: objects.ObjectModel  # the object's geometry and mass (ground truth, frame O)
    object_body: RigidBody  # the object's body ("body"), its frame is O
    tcp_frame: Frame  # the right hand's "right_tcp" frame, what arm.X_WG_desired commands
    head_camera: RgbdSensor | None  # the head RGB-D sensor; None without the camera
    head_camera_depth_hold: ZeroOrderHold | None  # holds the depth image between renders


class VhStation(Diagram):
    """The station Diagram (ports: see :mod:`vhdrake.station.build`) with typed handles to its
    parts: :meth:`plant`, :meth:`scene_graph` (as Drake's ``RobotDiagram``) and :attr:`info`.
    Made by :func:`MakeVhStation`; add it to a larger diagram as any system
    (``builder.AddSystem(station)``)."""

    def __init__(
        self,
        builder: DiagramBuilder,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        info: StationInfo,
        noisy_sensors: tuple,
    ):
        super().__init__()
        builder.BuildInto(self)
        self.set_name("vh_station")
        self._plant, self._scene_graph, self._info = plant, scene_graph, info
        self._noisy_sensors = noisy_sensors  # systems with set_seed(context, seed), seed(context)

    def plant(self) -> MultibodyPlant:
        return self._plant

    def scene_graph(self) -> SceneGraph:
        return self._scene_graph

    @property
    def info(self) -> StationInfo:
        return self._info

    def set_noise_seed(self, context: Context, seed: int) -> None:
        """Sets the seed of every noisy sensor (head camera depth noise, wrist F/T noise) in the
        station's ``context`` (its own root context, or its subcontext inside a larger
        diagram). Each sensor's noise is a function of (seed, sample index); the default
        context has ``scenario.random_seed``."""
        for sensor in self._noisy_sensors:
            sensor.set_seed(self.GetMutableSubsystemContext(sensor, context), seed)

    def noise_seed(self, context: Context) -> int:
        """The noise seed in the station's ``context`` (see :meth:`set_noise_seed`)."""
        seeds = {s.seed(self.GetSubsystemContext(s, context)) for s in self._noisy_sensors}
        if len(seeds) != 1:
            raise RuntimeError(f"station: the noisy sensors have different seeds {sorted(seeds)}")
        return seeds.pop()


def MakeVhStation(scenario: Scenario | None = None, meshcat: Meshcat | None = None) -> VhStation:
    """Builds the station for ``scenario`` (default :class:`Scenario`); draws into
    ``meshcat`` (under ``/vhdrake/station``) when given. See the module docstring for ports."""
    s = copy.deepcopy(Scenario() if scenario is None else scenario)
    validate_scenario(s)
    obj = _load_object(s.object)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(s.plant_config, builder)
    if plant.time_step() <= 0:
        raise ValueError("scenario: plant_config.time_step must be > 0 (discrete SAP plant)")
    robot = A.add_armar6(plant, posture=s.robot.posture)
    if s.robot.joint_positions:
        A.set_default_posture(plant, robot, s.robot.joint_positions)
    if s.hand.contact == "hydroelastic":
        make_hand_compliant(plant, scene_graph, robot, s.hand.pad_modulus, s.hand.pad_resolution)
    _add_table(plant, s.table)
    object_instance = objects.add_object_to_plant(
        plant, obj, name="object", X_WO=_object_pose(s.object, obj, s.table)
    )
    _set_pd_gains(plant, robot, s.robot)
    plant.Finalize()

    _add_arm_controller(builder, plant, robot, s)
    if s.robot.gravity_compensation:
        _add_gravity_compensation(builder, plant, robot)
    _add_hand(builder, plant, robot, s)
    ft = _add_wrist_ft(builder, plant, robot, s)
    noisy_sensors = (ft,)
    camera = depth_hold = None
    if s.camera.enabled:
        camera, depth_hold, noise = _add_head_camera(builder, plant, scene_graph, robot, s)
        noisy_sensors = (noise, ft)

    builder.ExportOutput(plant.get_state_output_port(), "plant.state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "plant.contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "plant.body_poses")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")

    if meshcat is not None:
        params = MeshcatVisualizerParams(prefix="vhdrake/station", role=Role.kIllustration)
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)

    info = StationInfo(
        scenario=s,
        robot_instance=robot,
        object_instance=object_instance,
        object_model=obj,
        object_body=plant.GetBodyByName("body", object_instance),
        tcp_frame=plant.GetFrameByName("right_tcp", robot),
        head_camera=camera,
        head_camera_depth_hold=depth_hold,
    )
    return VhStation(builder, plant, scene_graph, info, noisy_sensors)


def fix_station_inputs(
    station: VhStation,
    context: Context,
    X_WG_desired: RigidTransform | None = None,
    finger_command: float | None = None,
    thumb_command: float | None = None,
    preshape=None,
) -> RigidTransform:
    """Fixes the station's exported inputs in the station's ``context`` (its own root context,
    or its subcontext inside a larger diagram): the desired right TCP pose (default: the
    current pose, i.e. hold) and the hand commands (default: the scenario's).
    ``preshape``: a grasp candidate's pre-shape, tendon fractions (fingers, thumb) in [0, 1]
    (``GraspCandidate.preshape_tendon``); they are the tendon commands that hold the hand in
    that pre-shape (the kinematic hand's pre-shape is the free closing at that tendon
    shortening), used where ``finger_command`` / ``thumb_command`` are not given.
    Returns the fixed X_WG_desired."""
    plant = station.plant()
    if X_WG_desired is None:
        pctx = station.GetSubsystemContext(plant, context)
        X_WG_desired = station.info.tcp_frame.CalcPoseInWorld(pctx)
    hand = station.info.scenario.hand
    fc, tc = hand.finger_command, hand.thumb_command
    if preshape is not None:
        pre = np.asarray(preshape, dtype=float).reshape(-1)
        if pre.shape != (2,) or not np.all((pre >= 0) & (pre <= 1)):
            raise ValueError(
                f"preshape: expected tendon fractions (fingers, thumb) in [0, 1], got {preshape!r}"
            )
        fc, tc = float(pre[0]), float(pre[1])
    fc = fc if finger_command is None else finger_command
    tc = tc if thumb_command is None else thumb_command
    station.GetInputPort("arm.X_WG_desired").FixValue(context, AbstractValue.Make(X_WG_desired))
    station.GetInputPort("hand.finger_command").FixValue(context, [fc])
    station.GetInputPort("hand.thumb_command").FixValue(context, [tc])
    return X_WG_desired


# ------------------------------------------------------------------------------ the parts
def _load_object(cfg: ObjectConfig) -> objects.ObjectModel:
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


def _add_table(plant: MultibodyPlant, cfg: TableConfig) -> None:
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


def _set_pd_gains(plant: MultibodyPlant, instance, cfg: RobotConfig) -> None:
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


def _add_arm_controller(builder: DiagramBuilder, plant: MultibodyPlant, robot, s: Scenario):
    """Cartesian controller → desired state of the robot's PD-controlled actuators (the arm's
    joints from the controller, the others holding the default posture)."""
    arm_names = A.arm_joint_names("right")
    if s.controller.include_torso:
        arm_names = [A.TORSO_JOINT] + arm_names
    tcp = plant.GetFrameByName("right_tcp", robot)
    gains = CartesianGains(
        kp_position=s.controller.kp_position,
        kp_rotation=s.controller.kp_rotation,
        max_linear_speed=s.controller.max_linear_speed,
        max_angular_speed=s.controller.max_angular_speed,
        damping=s.controller.damping,
        p_N=s.controller.p_N,
        limit_margin=s.controller.limit_margin,
        feedforward=s.controller.feedforward,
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


def _add_gravity_compensation(builder: DiagramBuilder, plant: MultibodyPlant, robot) -> None:
    """Gravity compensation fed forward on the robot's actuators (u = B-selection of -τ_g)."""
    gc = builder.AddSystem(
        InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation)
    )
    gc.set_name("gravity_compensation")
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(robot)]
    B = np.zeros((len(actuators), plant.num_velocities()))
    for k, act in enumerate(actuators):
        B[k, act.joint().velocity_start()] = 1.0
    to_u = builder.AddSystem(MatrixGain(B))
    to_u.set_name("gravity_to_actuation")
    builder.Connect(plant.get_state_output_port(), gc.get_input_port_estimated_state())
    builder.Connect(gc.get_output_port_generalized_force(), to_u.get_input_port())
    builder.Connect(to_u.get_output_port(), plant.get_actuation_input_port(robot))


def _add_hand(builder: DiagramBuilder, plant: MultibodyPlant, robot, s: Scenario) -> None:
    force = s.hand.max_motor_force
    motor = None if force is None else TendonMotorParams(max_motor_force=force)
    hand = builder.AddSystem(
        TendonHandActuator(
            plant,
            "right",
            period=s.plant_config.time_step,
            model_instance=robot,
            finger_motor=motor,
            thumb_motor=motor,
        )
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


def _add_wrist_ft(
    builder: DiagramBuilder, plant: MultibodyPlant, robot, s: Scenario
) -> WristForceTorqueSensor:
    weld = plant.GetJointByName(A.weld_joint_name("right"), robot)
    ft = builder.AddSystem(
        WristForceTorqueSensor(
            plant,
            weld,
            plant.GetFrameByName("right_wrist_ft_sensor", robot),
            bias=s.wrist_ft.bias,
            noise_std=s.wrist_ft.noise_std,
            noise_rate_hz=s.wrist_ft.noise_rate_hz,
            default_seed=s.random_seed,
        )
    )
    ft.set_name("wrist_ft_sensor")
    builder.Connect(plant.get_reaction_forces_output_port(), ft.reaction_forces_input_port())
    builder.ExportOutput(ft.wrench_output_port(), "wrist_ft.wrench")
    return ft


SNAPSHOT_PERIOD = 1e9  # s, the depth hold's period with camera.snapshot: one sample, at t = 0


def _add_head_camera(
    builder: DiagramBuilder, plant: MultibodyPlant, scene_graph: SceneGraph, robot, s: Scenario
) -> tuple[RgbdSensor, ZeroOrderHold, DepthCameraNoise]:
    """The head RGB-D camera: depth rendered every 1/rate_hz s (with ``camera.snapshot`` once,
    at t = 0), held and made noisy; colour and label on demand (or held too, with
    ``camera.sample_color_and_label``)."""
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    C = plant.GetFrameByName("head_camera", robot)
    color_camera, depth_camera = drake_camera_config(s.camera).MakeCameras()
    camera = builder.AddSystem(
        RgbdSensor(
            parent_id=plant.GetBodyFrameIdOrThrow(C.body().index()),
            X_PB=C.GetFixedPoseInBodyFrame(),
            color_camera=color_camera,
            depth_camera=depth_camera,
        )
    )
    camera.set_name("head_camera")
    builder.Connect(scene_graph.get_query_output_port(), camera.query_object_input_port())
    # Only the depth image is sampled (rendered every 1/rate_hz s and held): it feeds the
    # perception pipeline. Colour and label images render on demand when evaluated (each
    # render costs about as much as a depth frame, so sampling them all triples the cost).
    period = 1.0 / s.camera.rate_hz
    depth_period = SNAPSHOT_PERIOD if s.camera.snapshot else period
    depth_hold = builder.AddSystem(ZeroOrderHold(depth_period, AbstractValue.Make(ImageDepth32F())))
    depth_hold.set_name("head_camera_depth_hold")
    builder.Connect(camera.depth_image_32F_output_port(), depth_hold.get_input_port())
    noise = builder.AddSystem(
        DepthCameraNoise(
            s.camera.depth_noise_std_at_1m,
            s.camera.dropout_probability,
            s.camera.rate_hz,
            default_seed=s.random_seed,
        )
    )
    noise.set_name("head_camera_noise")
    builder.Connect(depth_hold.get_output_port(), noise.depth_image_input_port())
    color_port: OutputPort = camera.color_image_output_port()
    label_port: OutputPort = camera.label_image_output_port()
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
    return camera, depth_hold, noise


__all__ = ["MakeVhStation", "StationInfo", "VhStation", "fix_station_inputs"]
