"""A generated grasp dataset in memory, split by object, batched with on-the-fly features.

:class:`GraspDataset` reads the finished scenes of a dataset directory: the files
``scenes/scene_*.npz`` of :mod:`vhdrake.experiments.grasp_data_store`, complete by the store's
atomic writes, read with the store's ``read_scene`` (passed in: that module sits above this
layer). The folder is only read — never with the store's ``scan``, which deletes temporary
files — so a generator may still be writing into it. A corrupt scene is reported by name
(``GraspDataset.corrupt``) and skipped; scenes without candidates are skipped. Per scene it
keeps the encoded feature lattice (:func:`~vhdrake.learning.features.encode_lattice`, 2 MB
float32 for 64³) and concatenates the candidate rows; :meth:`GraspDataset.batch` computes the
grasp-aligned grids of any rows.

:meth:`GraspDataset.split` holds out whole **objects** (a scene's ``task.object``: a YCB name
or a primitive kind) for validation, deterministic from a seed.
:func:`validate_lattice_features` compares lattice features with exact ones (the GPIS rebuilt
from the scene's stored inputs).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from vhdrake.learning.features import (
    FeatureParams,
    batch_grids,
    compare_grids,
    encode_lattice,
    exact_grids,
    inside_lattice,
)
from vhdrake.learning.network import OUTPUTS
from vhdrake.surface.estimate import GpisParams, estimate_surface

SCENE_GLOB = "scene_*.npz"  # as grasp_data_store.SCENE_GLOB
# Reads members (None: all) of one scene file, raising ValueError naming a corrupt file:
# ``vhdrake.experiments.grasp_data_store.read_scene`` (that module sits above this layer, so
# the caller passes it in).
SceneReader = Callable[..., dict]  # (path, keys, optional=()) → members
SCENE_MEMBERS = (
    "meta",
    "lattice_origin",
    "lattice_spacing",
    "lattice_potential",
    "lattice_distance",
    "pose_W",
    "pose_E",
    "preshape_tendon",
    "pfc",
    "epsilon",
)
OPTIONAL_MEMBERS = ("pfc_env",)  # store format 2 on; a format-1 scene has no P(FC_env)


@dataclass
class Batch:
    """One training batch: grids (B, 2, s, s, s), poses in E (B, 3, 4), pre-shape tendons
    (B, 2), soft labels (B, k) (the columns the batch was asked for, e.g. P(FC)), all float32
    tensors; ``rows`` the dataset rows."""

    grid: torch.Tensor
    pose: torch.Tensor
    preshape: torch.Tensor
    label: torch.Tensor
    rows: np.ndarray


@dataclass
class Split:
    """Rows and objects of the training and validation parts."""

    train: np.ndarray
    val: np.ndarray
    train_objects: list[str]
    val_objects: list[str]
    seed: int
    val_fraction: float

    def summary(self) -> dict:
        return dict(
            seed=self.seed,
            val_fraction=self.val_fraction,
            train_samples=int(len(self.train)),
            val_samples=int(len(self.val)),
            train_objects=list(self.train_objects),
            val_objects=list(self.val_objects),
        )


@dataclass
class GraspDataset:
    """Scenes (``scene_ids`` dataset indices, ``objects``, ``paths``) with their encoded
    lattices and the concatenated candidate columns (``scene`` = position in the lists)."""

    root: Path
    params: FeatureParams
    scene_ids: list[int] = field(default_factory=list)
    objects: list[str] = field(default_factory=list)
    paths: list[Path] = field(default_factory=list)
    lattices: list[torch.Tensor] = field(default_factory=list)
    origins: list[np.ndarray] = field(default_factory=list)
    spacings: list[float] = field(default_factory=list)
    corrupt: list[tuple[str, str]] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    pose_W: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 4)))
    pose_E: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 4), np.float32))
    preshape: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.float32))
    pfc: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    pfc_env: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    epsilon: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    scene: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @classmethod
    def load(
        cls,
        root,
        *,
        reader: SceneReader,
        params: FeatureParams | None = None,
        max_scenes: int | None = None,
    ) -> GraspDataset:
        """The finished scenes of the dataset ``root`` (at most ``max_scenes``, in index
        order), each read with ``reader`` (``grasp_data_store.read_scene``). Raises
        ValueError when ``root`` has no ``scenes/`` folder or no usable scene."""
        root = Path(root).expanduser()
        folder = root / "scenes"
        if not folder.is_dir():
            raise ValueError(f"dataset: {str(root)!r} has no scenes/ folder")
        ds = cls(root=root, params=params or FeatureParams())
        cols: dict[str, list] = {
            k: [] for k in ("pose_W", "pose_E", "preshape", "pfc", "pfc_env", "eps")
        }
        scene_col = []
        for path in sorted(folder.glob(SCENE_GLOB)):
            if max_scenes is not None and len(ds.scene_ids) >= max_scenes:
                break
            try:
                z = reader(path, SCENE_MEMBERS, optional=OPTIONAL_MEMBERS)
            except ValueError as err:
                ds.corrupt.append((path.name, str(err)))
                continue
            meta = z["meta"]
            if len(z["pfc"]) == 0 or z["lattice_distance"].size == 0:
                ds.skipped.append((path.name, str(meta.get("status", "no candidates"))))
                continue
            k = len(ds.scene_ids)
            ds.scene_ids.append(int(meta["task"]["index"]))
            ds.objects.append(str(meta["task"]["object"]))
            ds.paths.append(path)
            ds.lattices.append(
                encode_lattice(z["lattice_distance"], z["lattice_potential"], ds.params)
            )
            ds.origins.append(np.asarray(z["lattice_origin"], np.float64))
            ds.spacings.append(float(z["lattice_spacing"]))
            cols["pose_W"].append(np.asarray(z["pose_W"], np.float64))
            cols["pose_E"].append(np.asarray(z["pose_E"], np.float32))
            cols["preshape"].append(np.asarray(z["preshape_tendon"], np.float32))
            cols["pfc"].append(np.asarray(z["pfc"], np.float32))
            n = len(z["pfc"])
            cols["pfc_env"].append(np.asarray(z.get("pfc_env", np.full(n, np.nan)), np.float32))
            cols["eps"].append(np.asarray(z["epsilon"], np.float32))
            scene_col.append(np.full(len(z["pfc"]), k, np.int64))
        if not ds.scene_ids:
            raise ValueError(
                f"dataset: no usable scene in {str(folder)!r} "
                f"({len(ds.corrupt)} corrupt, {len(ds.skipped)} without candidates)"
            )
        ds.pose_W = np.concatenate(cols["pose_W"])
        ds.pose_E = np.concatenate(cols["pose_E"])
        ds.preshape = np.concatenate(cols["preshape"])
        ds.pfc = np.concatenate(cols["pfc"])
        ds.pfc_env = np.concatenate(cols["pfc_env"])
        ds.epsilon = np.concatenate(cols["eps"])
        ds.scene = np.concatenate(scene_col)
        return ds

    def __len__(self) -> int:
        return len(self.pfc)

    def split(self, val_fraction: float = 0.2, seed: int = 0) -> Split:
        """Hold out whole objects: objects in a seeded random order join the validation part
        until it holds ≥ ``val_fraction`` of the samples; at least one object stays in each
        part (a single-object dataset raises ValueError)."""
        if not (0 < val_fraction < 1):
            raise ValueError(f"val_fraction: expected a fraction in (0, 1), got {val_fraction}")
        names = sorted(set(self.objects))
        if len(names) < 2:
            raise ValueError(f"dataset: a split by object needs ≥ 2 objects, got {names}")
        order = [names[i] for i in np.random.default_rng([int(seed), 7]).permutation(len(names))]
        row_object = np.asarray(self.objects)[self.scene]
        val: list[str] = []
        for name in order[:-1]:
            if np.isin(row_object, val).mean() >= val_fraction:
                break
            val.append(name)
        is_val = np.isin(row_object, val)
        return Split(
            train=np.flatnonzero(~is_val),
            val=np.flatnonzero(is_val),
            train_objects=sorted(set(names) - set(val)),
            val_objects=sorted(val),
            seed=int(seed),
            val_fraction=float(val_fraction),
        )

    def grids(self, rows) -> torch.Tensor:
        """Lattice features (B, 2, s, s, s) of dataset ``rows``."""
        rows = np.asarray(rows, np.int64)
        return batch_grids(
            self.lattices,
            self.origins,
            self.spacings,
            self.scene[rows],
            self.pose_W[rows],
            self.params,
        )

    def labels(self, rows, outputs: Sequence[str] = ("pfc",)) -> np.ndarray:
        """Soft labels (B, len(outputs)) of dataset ``rows``: the columns ``outputs`` names
        (``"pfc"``, ``"pfc_env"``; :data:`vhdrake.learning.network.OUTPUTS`)."""
        rows = np.asarray(rows, np.int64)
        return np.stack([self._label_column(o, rows) for o in outputs], axis=1)

    def _label_column(self, name: str, rows: np.ndarray) -> np.ndarray:
        if name not in OUTPUTS:
            raise ValueError(f"label: expected one of {OUTPUTS}, got {name!r}")
        values = getattr(self, name)[rows]
        if np.isnan(values).any():  # NaN: a scene of an older store format lacks the column
            scene = self.paths[int(self.scene[rows[np.isnan(values)][0]])].name
            raise ValueError(
                f"label: {scene} of {str(self.root)!r} has no {name} column (written before "
                "the store had it): train without that head or regenerate the scene"
            )
        return values

    def batch(self, rows, outputs: Sequence[str] = ("pfc",)) -> Batch:
        rows = np.asarray(rows, np.int64)
        return Batch(
            grid=self.grids(rows),
            pose=torch.from_numpy(self.pose_E[rows]),
            preshape=torch.from_numpy(self.preshape[rows]),
            label=torch.from_numpy(self.labels(rows, outputs)),
            rows=rows,
        )

    def summary(self) -> dict:
        return dict(
            root=str(self.root),
            scenes=len(self.scene_ids),
            samples=len(self),
            objects=len(set(self.objects)),
            corrupt=[name for name, _ in self.corrupt],
            skipped=[name for name, _ in self.skipped],
            positive_fraction=float((self.pfc > 0.8).mean()) if len(self) else 0.0,
            scene_ids=list(self.scene_ids),
        )


def scene_estimate(path, reader: SceneReader):
    """(the GPIS rebuilt from a scene's stored inputs, the fused points (N, 3, W))."""
    z = reader(path, None)
    meta = z["meta"]
    vp, vn = z["visual_points"], z["visual_normals"]
    cp, cn = z["contact_points"], z["contact_normals"]
    free = {}
    if len(z["free_points"]):
        free = dict(free_points=z["free_points"], free_distances=z["free_distances"])
    est = estimate_surface(vp, vn, cp, cn, GpisParams(**meta["gpis_params"]), **free)
    return est, np.vstack([vp, cp.reshape(-1, 3)])


def validate_lattice_features(
    dataset: GraspDataset,
    reader: SceneReader,
    num_grasps: int = 1000,
    seed: int = 0,
    chunk: int = 25,
) -> dict:
    """Lattice vs exact features on ``num_grasps`` random grasps (spread over all scenes):
    :func:`~vhdrake.learning.features.compare_grids` over all of them, plus the times per
    grasp (s) of both."""

    rng = np.random.default_rng(seed)
    rows = np.sort(rng.choice(len(dataset), size=min(num_grasps, len(dataset)), replace=False))
    lat, ex, ins = [], [], []
    t_lat = t_ex = 0.0
    for k in np.unique(dataset.scene[rows]):
        est, fused = scene_estimate(dataset.paths[k], reader)
        r = rows[dataset.scene[rows] == k]
        for i in range(0, len(r), chunk):
            rr = r[i : i + chunk]
            t0 = time.perf_counter()
            lat.append(dataset.grids(rr).numpy())
            t1 = time.perf_counter()
            ex.append(exact_grids(est, fused, dataset.pose_W[rr], dataset.params))
            t_ex += time.perf_counter() - t1
            t_lat += t1 - t0
            n = dataset.lattices[k].shape[1]
            ins.append(
                inside_lattice(
                    dataset.origins[k], dataset.spacings[k], n, dataset.pose_W[rr], dataset.params
                )
            )
    out = compare_grids(np.concatenate(lat), np.concatenate(ex), np.concatenate(ins))
    out.update(
        grasps=int(len(rows)),
        scenes=int(len(np.unique(dataset.scene[rows]))),
        lattice_s_per_grasp=t_lat / len(rows),
        exact_s_per_grasp=t_ex / len(rows),
    )
    return out
