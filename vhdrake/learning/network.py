"""The grasp-metric network: grasp pose and voxel grid → a logit per predicted label.

Two branches fused by two fully connected layers (after the thesis's Fig 4.3):

* **pose**: the TCP pose in the estimate frame E (origin at the GPIS mesh's centre, axes of
  W) as its 3×4 matrix ``[R | t]`` flattened (12 values, ``t`` in m multiplied by
  ``translation_scale`` so it is O(1)), plus the pre-shape's two tendon closing fractions
  (fingers, thumb; an input the thesis's figure does not have, since our candidates come in
  several pre-shapes) → FC ``pose_hidden`` → ReLU → FC ``pose_hidden`` → ReLU;
* **grid** (VoxNet-style): (2, 32, 32, 32) → conv3d ``conv1_channels``@5³ stride 2 → ReLU →
  conv3d ``conv2_channels``@3³ → ReLU → max-pool 2 → flatten → dropout (``dropout``, 50 %);
* **fusion**: concat → FC ``fusion_hidden`` → ReLU → FC ``len(outputs)`` (``head``, always
  float32: one logit per label of ``outputs``; the sigmoid of the ``"pfc"`` logit is P_G).

``outputs`` names the labels the heads learn, in order: ``"pfc"`` (P(FC), the thesis's single
output, always first) and optionally ``"pfc_env"`` (P(FC_env), force closure with a palm,
proximal or medial contact, the training set's second label), sharing all but the last layer.

:class:`NetworkConfig` is the typed configuration stored with every checkpoint and the shipped
weights, so :func:`build_network` rebuilds the exact architecture.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import nn

OUTPUTS = ("pfc", "pfc_env")  # labels a head can learn (columns of the training set)


@dataclass(frozen=True, kw_only=True)
class NetworkConfig:
    """Architecture of :class:`GraspMetricNet` (counts unless noted)."""

    grid_size: int = 32  # voxels per axis of the input grid
    grid_channels: int = 2  # distance, potential
    conv1_channels: int = 32  # first conv3d: 5³ kernel, stride 2
    conv2_channels: int = 32  # second conv3d: 3³ kernel, stride 1
    pose_inputs: int = 14  # 12 (3×4 pose) + 2 pre-shape tendons
    pose_hidden: int = 64  # both pose FC layers
    fusion_hidden: int = 128  # first fusion FC layer
    dropout: float = 0.5  # on the flattened CNN features (fraction)
    translation_scale: float = 10.0  # 1/m: pose translations enter in decimetres
    outputs: tuple[str, ...] = ("pfc",)  # the labels of the head's logits, in order (OUTPUTS)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("dropout", "translation_scale", "outputs"):
                continue
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{f.name}: expected a positive integer, got {v!r}")
        if self.pose_inputs not in (12, 14):
            raise ValueError(
                f"pose_inputs: expected 12 (pose) or 14 (+ pre-shape), got {self.pose_inputs}"
            )
        outputs = tuple(self.outputs) if isinstance(self.outputs, list | tuple) else None
        ok = outputs and outputs[0] == "pfc" and len(set(outputs)) == len(outputs)
        if not ok or not set(outputs) <= set(OUTPUTS):
            raise ValueError(
                f"outputs: expected 'pfc' first, then distinct labels of {OUTPUTS}, "
                f"got {self.outputs!r}"
            )
        object.__setattr__(self, "outputs", outputs)
        if not (0 <= self.dropout < 1):
            raise ValueError(f"dropout: expected a fraction in [0, 1), got {self.dropout}")
        if not self.translation_scale > 0:
            raise ValueError(f"translation_scale: expected > 0 (1/m), got {self.translation_scale}")
        if self.cnn_side() < 1:
            raise ValueError(f"grid_size: {self.grid_size} is too small for the CNN (needs ≥ 12)")

    def cnn_side(self) -> int:
        """Voxels per axis after conv1 (5³, stride 2), conv2 (3³) and the 2× max-pool."""
        side = (self.grid_size - 5) // 2 + 1
        return (side - 2) // 2

    def cnn_features(self) -> int:
        return self.conv2_channels * self.cnn_side() ** 3

    def output_index(self, label: str) -> int:
        """The column of ``label``'s logit; ValueError when the network does not predict it."""
        if label not in self.outputs:
            raise ValueError(f"output: this network predicts {self.outputs}, not {label!r}")
        return self.outputs.index(label)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> NetworkConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        if unknown := sorted(set(d) - known):
            raise ValueError(f"network config: unknown fields {unknown}")
        return cls(**d)


class GraspMetricNet(nn.Module):
    """``forward(grid (B, 2, s, s, s), pose (B, 3, 4) in E, preshape (B, 2))`` → logits
    (B, len(config.outputs))."""

    def __init__(self, config: NetworkConfig):
        super().__init__()
        self.config = config
        c = config
        self.cnn = nn.Sequential(
            nn.Conv3d(c.grid_channels, c.conv1_channels, kernel_size=5, stride=2),
            nn.ReLU(inplace=True),
            nn.Conv3d(c.conv1_channels, c.conv2_channels, kernel_size=3),
            nn.ReLU(inplace=True),
            nn.MaxPool3d(2),
            nn.Flatten(),
            nn.Dropout(c.dropout),
        )
        self.pose = nn.Sequential(
            nn.Linear(c.pose_inputs, c.pose_hidden),
            nn.ReLU(inplace=True),
            nn.Linear(c.pose_hidden, c.pose_hidden),
            nn.ReLU(inplace=True),
        )
        self.fusion = nn.Sequential(
            nn.Linear(c.cnn_features() + c.pose_hidden, c.fusion_hidden),
            nn.ReLU(inplace=True),
        )
        self.head = nn.Linear(c.fusion_hidden, len(c.outputs))
        scale = torch.ones(3, 4)
        scale[:, 3] = c.translation_scale
        self.register_buffer("pose_scale", scale.reshape(12), persistent=False)

    def pose_input(self, pose: torch.Tensor, preshape: torch.Tensor | None) -> torch.Tensor:
        x = pose.reshape(len(pose), 12) * self.pose_scale
        if self.config.pose_inputs == 14:
            if preshape is None:
                raise ValueError("preshape: expected (B, 2) tendon fractions for this network")
            x = torch.cat([x, preshape.reshape(len(pose), 2).to(x.dtype)], dim=1)
        return x

    def forward(self, grid, pose, preshape=None) -> torch.Tensor:
        s, ch = self.config.grid_size, self.config.grid_channels
        if grid.ndim != 5 or tuple(grid.shape[1:]) != (ch, s, s, s):
            raise ValueError(f"grid: expected (B, {ch}, {s}, {s}, {s}), got {tuple(grid.shape)}")
        if pose.shape[0] != grid.shape[0] or tuple(pose.shape[1:]) != (3, 4):
            raise ValueError(f"pose: expected ({grid.shape[0]}, 3, 4), got {tuple(pose.shape)}")
        g = self.cnn(grid)
        p = self.pose(self.pose_input(pose, preshape))
        h = self.fusion(torch.cat([g, p.to(g.dtype)], dim=1))
        with torch.autocast("cpu", enabled=False):  # the logit in float32: no bf16 ties
            return self.head(h.float())


def build_network(config: NetworkConfig | None = None) -> GraspMetricNet:
    return GraspMetricNet(config or NetworkConfig())


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
