"""Training data of the learned grasp metric (issue 12 §1): one labelled scene per task.

A scene is one object of the **training split** (:func:`training_pool`: ``TRAINING_SET_YCB``
plus the primitives with random dimensions; :func:`check_training_object` refuses every test
and robot-validation object), scaled by a random factor in ``1 ± scale_range`` (quantised to
``scale_step`` so a worker can reuse the ground-truth SDF of a repeated object and scale),
resting upright on the station table at a random yaw. The head camera's render gives the S1
cloud, the shared next-best-touch planner adds 0…``max_touches`` S2 touches (uniform, executed
geometrically), one GPIS fuses both (with ``priors``: the scene priors of ``bench_fusion
--priors`` — the estimate cut at the table, support contacts, the camera's free space — as
``CandidateTask(priors=True)``), S4 plans the candidates on its mesh and each candidate gets
its P(FC) on the ground truth with the table (``n_samples`` perturbations) and the planner's
ε. The worker writes the scene atomically (:mod:`vhdrake.experiments.grasp_data_store`) with
a dense feature lattice (:func:`feature_lattice`) and returns only timings to the runner.

Seeds: the scene's draw (object, scale, dimensions, yaw, touches) comes from
``default_rng([root_seed, index, 0])`` and its sensing, planning and labels from
``default_rng([root_seed, index, 1])``, so any scene regenerates alone, in any order and on
any worker (BLAS pinned to one thread).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from vhdrake import objects
from vhdrake.core import resources
from vhdrake.core.contact import contacts_to_arrays
from vhdrake.experiments import grasp_data_store as store
from vhdrake.experiments.candidate_worker import planner_params, single_thread_blas
from vhdrake.experiments.tasks import Task
from vhdrake.exploration.visuo_haptic import explore_geometric
from vhdrake.grasping.candidates import candidate_poses, candidate_preshapes, plan_candidates
from vhdrake.grasping.hand import HandModel
from vhdrake.grasping.quality import force_closure_labels
from vhdrake.grasping.sdf import MeshSdf, mesh_centre
from vhdrake.grasping.support import SupportPlane
from vhdrake.learning.features import feature_lattice
from vhdrake.objects.primitives import PRIMITIVE_DEFAULTS, primitive_dims
from vhdrake.station.grasp_scene import SENSING_XY, free_space_evidence, look_at, prior_gpis
from vhdrake.surface.estimate import GpisParams, estimate_surface

DIM_RANGE = (0.7, 1.4)  # random primitive dimensions: factor on each default dimension
NEAR_VALIDATION = 0.15  # a primitive within 15 % of a robot-validation primitive is refused
STAGES = ("render_s1", "s2", "gpis", "s4", "gt_sdf", "labels", "lattice", "write")


def _held_out_ycb() -> set[str]:
    val = {s.name for s in objects.ROBOT_VALIDATION_SET.values() if s.name[0].isdigit()}
    return set(objects.TEST_SET_YCB) | val


def _validation_primitives() -> list[tuple[str, np.ndarray]]:
    out = []
    for spec in objects.ROBOT_VALIDATION_SET.values():
        if spec.name in objects.PRIMITIVES:
            dims = primitive_dims(spec.name, spec.scale, dict(spec.params))
            out.append((spec.name, np.sort(np.hstack([np.ravel(v) for v in dims.values()]))))
    return out


def check_training_object(name: str, scale: float = 1.0, params: dict | None = None) -> None:
    """Raise ValueError unless ``name`` (scaled, with primitive ``params``) is in the training
    split: a YCB name of ``TRAINING_SET_YCB`` (never a test or robot-validation object), or a
    primitive whose sorted dimensions are not all within ``NEAR_VALIDATION`` of a
    robot-validation primitive of the same kind (the multimeter / screw-box boxes, the
    aluminium profile)."""
    if name in objects.PRIMITIVES:
        dims = primitive_dims(name, scale, dict(params or {}))
        d = np.sort(np.hstack([np.ravel(v) for v in dims.values()]))
        for kind, ref in _validation_primitives():
            if (
                kind == name
                and len(ref) == len(d)
                and np.all(np.abs(d / ref - 1) < NEAR_VALIDATION)
            ):
                raise ValueError(f"object: {name} {dims} is a robot-validation object's shape")
        return
    if name in _held_out_ycb():
        raise ValueError(f"object: {name!r} is a test or robot-validation object, never trained")
    if name not in objects.TRAINING_SET_YCB:
        raise ValueError(f"object: {name!r} is not in the training split (TRAINING_SET_YCB)")


def training_pool(names=None) -> tuple[str, ...]:
    """Object names scenes are drawn from: ``names`` (YCB names/ids/short names or primitive
    kinds, each checked by :func:`check_training_object`) or, for None, ``TRAINING_SET_YCB``
    plus every primitive kind."""
    if names is None:
        return tuple(objects.TRAINING_SET_YCB) + tuple(objects.PRIMITIVES)
    out = []
    for raw in names:
        key = str(raw).strip().lower()
        name = key if key in objects.PRIMITIVES else objects.resolve_ycb_name(str(raw).strip())
        check_training_object(name)
        out.append(name)
    if not out:
        raise ValueError("objects: expected at least one training object")
    return tuple(dict.fromkeys(out))


@functools.cache
def label_hand_digest() -> str:
    """First 12 hex digits of a SHA-256 over the planning hand the labels close
    (:class:`~vhdrake.grasping.hand.HandModel`): every digit's capsule-axis samples along its
    free closing and its radius, the palm and support points, the TCP pose (rounded to 1 µm).
    It changes when the label model's hand does, also where ``armar6.sdf`` stays the same."""
    hand = HandModel()
    parts = [hand.X_PT, hand.palm_points, hand.support_points, hand.support_radii]
    for d in hand.digits:
        parts += [d.table_points, [d.radius]]
    h = hashlib.sha256()
    for a in parts:
        h.update((np.round(np.asarray(a, dtype=float), 6) + 0.0).tobytes())  # + 0.0: no −0
    return h.hexdigest()[:12]


@dataclass(frozen=True, kw_only=True)
class GraspDataConfig:
    """What a dataset is generated with (its hash goes into the manifest; units in comments)."""

    root_seed: int = 0  # seeds every scene with its index (no unit)
    num_candidates: int = 800  # S4 candidates per scene (count)
    n_samples: int = 16  # pose perturbations per P(FC) label (count)
    max_touches: int = 5  # S2 touches drawn uniformly from 0…max_touches (count)
    scale_range: float = 0.2  # object scale drawn from 1 ± scale_range (fraction)
    scale_step: float = 0.05  # scale quantised to this step (0: continuous)
    lattice: int = 64  # feature lattice points per axis (count)
    margin: float = 0.15  # lattice margin around the fused points' bounding box, m
    priors: bool = True  # scene priors in S2 and the GPIS (see the module docstring)
    objects: tuple[str, ...] | None = None  # training objects; None: the full training split
    planner: dict | None = None  # PlannerParams overrides (their units); None: defaults
    # the robot model the labels close the hand of (armar6.sdf's digest): a changed hand is a
    # new dataset, never resumed into an old one
    robot_model: str = field(default_factory=resources.armar6_digest)
    # the planning hand the labels close (``label_hand_digest``): likewise
    hand_model: str = field(default_factory=label_hand_digest)
    # the scene layout (``grasp_data_store.STORE_FORMAT``): likewise never resumed across
    store_format: int = store.STORE_FORMAT

    def __post_init__(self):
        for name, low in (("num_candidates", 1), ("n_samples", 1), ("max_touches", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"{name}: expected an integer ≥ {low}, got {v!r}")
        if not isinstance(self.root_seed, int) or self.root_seed < 0:
            raise ValueError(f"root_seed: expected an integer ≥ 0, got {self.root_seed!r}")
        if not (isinstance(self.lattice, int) and 2 <= self.lattice <= 256):
            raise ValueError(f"lattice: expected an integer in 2…256, got {self.lattice!r}")
        if not (0 <= self.scale_range < 1):
            raise ValueError(f"scale_range: expected a fraction in [0, 1), got {self.scale_range}")
        if not (0 <= self.scale_step <= 0.5):
            raise ValueError(f"scale_step: expected 0…0.5, got {self.scale_step}")
        if not (0 < self.margin <= 1):
            raise ValueError(f"margin: expected a distance in (0, 1] m, got {self.margin}")
        if self.objects is not None:
            object.__setattr__(self, "objects", training_pool(self.objects))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["objects"] = list(self.objects) if self.objects is not None else None
        return d

    def hash(self) -> str:
        return store.config_hash(self.to_dict())


@dataclass(frozen=True, kw_only=True)
class SceneTask(Task):
    """One scene of the dataset (``GraspDataWorker``); everything drawn, nothing left to chance
    but the sensing stream ``default_rng([root_seed, index, 1])``."""

    out: str  # dataset directory (the scene goes to out/scenes/scene_<index>.npz)
    index: int  # scene index (no unit)
    root_seed: int  # the dataset's root seed (no unit)
    object: str  # training object name
    scale: float  # uniform scale (fraction)
    params: dict | None = None  # primitive dimensions, m (one-element lists for scalars)
    yaw: float  # rad, about world z
    n_touches: int  # S2 touches (count)
    num_candidates: int
    n_samples: int
    lattice: int
    margin: float
    priors: bool = True
    planner: dict | None = None


def _draw_params(kind: str, rng) -> dict:
    for _ in range(50):
        params = {}
        for key, default in PRIMITIVE_DEFAULTS[kind].items():
            d = np.atleast_1d(np.asarray(default, float))
            params[key] = [round(float(x), 4) for x in d * rng.uniform(*DIM_RANGE, len(d))]
        try:
            primitive_dims(kind, 1.0, params)
            return params
        except ValueError:
            continue
    raise RuntimeError(f"{kind}: no valid random dimensions in 50 draws")


def scene_task(config: GraspDataConfig, index: int, out) -> SceneTask:
    """The task of scene ``index``: drawn from ``default_rng([root_seed, index, 0])`` only."""
    rng = np.random.default_rng([config.root_seed, int(index), 0])
    pool = training_pool(config.objects)
    name = pool[int(rng.integers(len(pool)))]
    for _ in range(50):
        scale = 1.0 + float(rng.uniform(-config.scale_range, config.scale_range))
        if config.scale_step > 0:
            scale = round(round(scale / config.scale_step) * config.scale_step, 6)
        params = _draw_params(name, rng) if name in objects.PRIMITIVES else None
        try:
            check_training_object(name, scale, params)
            break
        except ValueError:
            continue
    else:
        raise RuntimeError(f"scene {index}: no training shape of {name} in 50 draws")
    return SceneTask(
        out=str(out),
        index=int(index),
        root_seed=config.root_seed,
        object=name,
        scale=scale,
        params=params,
        yaw=float(rng.uniform(0.0, 2 * math.pi)),
        n_touches=int(rng.integers(config.max_touches + 1)),
        num_candidates=config.num_candidates,
        n_samples=config.n_samples,
        lattice=config.lattice,
        margin=config.margin,
        priors=config.priors,
        planner=config.planner,
    )


def _pose34(X: np.ndarray, dtype) -> np.ndarray:
    return np.asarray(X, float).reshape(-1, 4, 4)[:, :3, :].astype(dtype)


class GraspDataWorker:
    """Builds the hand once; keeps the ground-truth SDFs of the last few (object, scale,
    dimensions) it labelled (tasks sorted by object reuse them)."""

    def __init__(self, sdf_cache: int = 4):
        single_thread_blas()
        self.hand = HandModel()
        self._sdf: OrderedDict[str, MeshSdf] = OrderedDict()
        self._sdf_cache = int(sdf_cache)

    def _ground_truth_sdf(self, task: SceneTask, obj) -> MeshSdf:
        key = json.dumps([task.object, task.scale, task.params], sort_keys=True)
        if key not in self._sdf:
            self._sdf[key] = MeshSdf.from_mesh(obj.mesh)
            while len(self._sdf) > self._sdf_cache:
                self._sdf.popitem(last=False)
        self._sdf.move_to_end(key)
        return self._sdf[key]

    def run(self, task: SceneTask | dict) -> dict:
        """Generate, label and write one scene; returns its timings (s) and counts."""
        task = SceneTask.from_dict(task)
        check_training_object(task.object, task.scale, task.params)
        c0 = time.process_time()
        t: dict[str, float] = {}
        arrays, meta = self.scene_arrays(task, t)
        tw = time.perf_counter()
        store.write_scene(store.scene_path(task.out, task.index), arrays)
        t["write"] = time.perf_counter() - tw
        cpu = time.process_time() - c0
        return dict(
            index=task.index,
            object=task.object,
            status=meta["status"],
            num_touches=meta["num_touches"],
            num_candidates=meta["num_candidates"],
            time_s={k: t.get(k, 0.0) for k in STAGES},
            cpu_s=cpu,
            cpu_labels_s=t.get("cpu_labels", 0.0),
        )

    def scene_arrays(self, task: SceneTask, t: dict) -> tuple[dict, dict]:
        """The scene's members (:data:`grasp_data_store.SCENE_KEYS`) and meta; stage times
        (s) go into ``t``. Any object: the split check is :meth:`run`'s (the evaluation,
        :mod:`vhdrake.experiments.grasp_metric_eval`, builds test scenes with this)."""
        rng = np.random.default_rng([task.root_seed, task.index, 1])
        params = dict(task.params or {})
        clock = time.perf_counter()

        def lap(stage):
            nonlocal clock
            now = time.perf_counter()
            t[stage] = t.get(stage, 0.0) + now - clock
            clock = now

        cloud, X_WO_rt, table_z = look_at(
            task.object,
            SENSING_XY,
            float(np.degrees(task.yaw)),
            scale=task.scale,
            params={k: list(v) for k, v in params.items()},
        )
        X_WO = X_WO_rt.GetAsMatrix4()
        lap("render_s1")
        load_params = {k: v[0] if len(v) == 1 else v for k, v in params.items()}
        obj = objects.load(task.object, task.scale, collision="convex_hull", **load_params)
        gpis = prior_gpis(GpisParams(), table_z) if task.priors else GpisParams()
        task_meta = {k: v for k, v in task.to_dict().items() if k != "out"}
        meta = dict(task=task_meta, table_z=table_z, gpis_params=dataclasses.asdict(gpis))
        pl = planner_params(task)
        meta["preshapes"] = sorted(pl.preshapes)
        empty3 = np.zeros((0, 3))
        arrays = dict(
            visual_points=np.asarray(cloud.points, float).reshape(-1, 3),
            visual_normals=np.asarray(cloud.normals, float).reshape(-1, 3),
            contact_points=empty3,
            contact_normals=empty3,
            free_points=empty3,
            free_distances=np.zeros(0),
            table_z=np.float64(table_z),
            X_WO=X_WO,
            X_WE=np.full((4, 4), np.nan),
            **_empty_lattice(),
            **_empty_candidates(),
        )
        if cloud.status != "ok":
            return _finish(arrays, meta, f"S1 saw no object ({cloud.status})", 0)
        vp, vn = arrays["visual_points"], arrays["visual_normals"]
        free = free_space_evidence(cloud.view, vp, table_z) if task.priors else {}
        s2 = explore_geometric(
            obj,
            X_WO_rt,
            vp,
            vn,
            task.n_touches,
            gpis,
            None,
            support_z=table_z,
            viewpoint=cloud.viewpoint,
            rng=rng,
            **free,
        )
        cp, cn = contacts_to_arrays(s2.contacts)
        arrays.update(contact_points=cp.reshape(-1, 3), contact_normals=cn.reshape(-1, 3))
        lap("s2")
        fused = np.vstack([vp, arrays["contact_points"]])
        free = free_space_evidence(cloud.view, fused, table_z) if task.priors else {}
        if free:
            arrays.update(free_points=free["free_points"], free_distances=free["free_distances"])
        est = estimate_surface(vp, vn, cp, cn, gpis, **free)
        lap("gpis")
        if est.mesh is None:
            return _finish(arrays, meta, f"no GPIS mesh ({est.status})", len(cp))
        X_WE = np.eye(4)
        X_WE[:3, 3] = mesh_centre(est.mesh)
        arrays["X_WE"] = X_WE
        table = SupportPlane.table(table_z)
        cands = plan_candidates(est.mesh, pl, self.hand, rng, X_WO=X_WO, support=table)
        lap("s4")
        sdf = self._ground_truth_sdf(task, obj)
        lap("gt_sdf")
        c = time.process_time()
        pfc, pfc_env = force_closure_labels(
            self.hand,
            sdf,
            candidate_poses(cands, "O"),
            task.n_samples,
            rng=rng,
            preshape=candidate_preshapes(cands),
            support=table.in_frame(X_WO),
        )
        t["cpu_labels"] = time.process_time() - c
        lap("labels")
        arrays.update(feature_lattice(est, fused, task.lattice, task.margin))
        lap("lattice")
        X_WT = candidate_poses(cands, "W")
        n = len(cands)
        arrays.update(
            pose_W=_pose34(X_WT, np.float64),
            pose_E=_pose34(np.linalg.inv(X_WE) @ X_WT, np.float32),
            preshape_tendon=candidate_preshapes(cands).astype(np.float32).reshape(n, 2),
            preshape_id=np.array([meta["preshapes"].index(x.preshape) for x in cands], np.uint8),
            planner=np.array([store.PLANNER_IDS[x.planner] for x in cands], np.uint8),
            epsilon=np.array([x.epsilon for x in cands], np.float32),
            pfc=np.asarray(pfc, np.float32),
            k_fc=np.rint(np.asarray(pfc) * task.n_samples).astype(np.uint8),
            pfc_env=np.asarray(pfc_env, np.float32),
            k_fc_env=np.rint(np.asarray(pfc_env) * task.n_samples).astype(np.uint8),
            scene_index=np.full(n, task.index, np.int32),
        )
        return _finish(arrays, meta, "ok", len(cp))


def _empty_lattice() -> dict:
    z = np.zeros((0, 0, 0), np.float16)
    return dict(
        lattice_origin=np.zeros(3),
        lattice_spacing=np.float64(0),
        lattice_potential=z,
        lattice_distance=z,
    )


def _empty_candidates() -> dict:
    return dict(
        pose_W=np.zeros((0, 3, 4)),
        pose_E=np.zeros((0, 3, 4), np.float32),
        preshape_tendon=np.zeros((0, 2), np.float32),
        preshape_id=np.zeros(0, np.uint8),
        planner=np.zeros(0, np.uint8),
        epsilon=np.zeros(0, np.float32),
        pfc=np.zeros(0, np.float32),
        k_fc=np.zeros(0, np.uint8),
        pfc_env=np.zeros(0, np.float32),
        k_fc_env=np.zeros(0, np.uint8),
        scene_index=np.zeros(0, np.int32),
    )


def _finish(arrays: dict, meta: dict, status: str, num_touches: int) -> tuple[dict, dict]:
    meta.update(status=status, num_touches=int(num_touches), num_candidates=len(arrays["pfc"]))
    arrays["meta"] = store.encode_meta(meta)
    return arrays, meta
