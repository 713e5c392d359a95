"""DepthCameraNoise: structured-light depth noise and dropout on a depth image."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, NumericParameterIndex
from pydrake.systems.sensors import ImageDepth32F

from vhdrake.systems import seed_parameter


class DepthCameraNoise(LeafSystem):
    """Adds PrimeSense-Carmine-like noise to a depth image.

    Valid pixels (finite, > 0) get zero-mean Gaussian noise with standard deviation
    ``std_at_1m × z²`` (structured-light depth error grows with the square of the distance) and
    are dropped (set to 0, "no reading", as the too-close value of Drake's depth cameras) with
    probability ``dropout_probability``. The noise of each frame is a deterministic function of
    (seed, frame index = floor(t × ``frame_rate_hz``)), so it is reproducible and constant
    within one camera frame. The seed is a numeric parameter of the context (default
    ``default_seed``; :meth:`set_seed` changes it), so one system runs any seed. With both
    noise parameters 0 the image passes through unchanged.

    Input ports:
        depth_image: abstract ImageDepth32F, metres.
    Output ports:
        depth_image: abstract ImageDepth32F, metres (0 = no reading, inf = too far).
    State:
        none.
    Parameters:
        seed: one value, a non-negative integer (stored as a float).
    """

    def __init__(
        self,
        std_at_1m: float = 0.0,
        dropout_probability: float = 0.0,
        frame_rate_hz: float = 30.0,
        default_seed: int = 0,
    ):
        super().__init__()
        if not (np.isfinite(std_at_1m) and std_at_1m >= 0):
            raise ValueError(f"std_at_1m must be >= 0 (m), got {std_at_1m}")
        if not 0.0 <= dropout_probability <= 1.0:
            raise ValueError(f"dropout_probability must be in [0, 1], got {dropout_probability}")
        if not frame_rate_hz > 0:
            raise ValueError(f"frame_rate_hz must be > 0, got {frame_rate_hz}")
        self._std = float(std_at_1m)
        self._dropout = float(dropout_probability)
        self._rate = float(frame_rate_hz)
        self._seed_index = seed_parameter.declare_seed_parameter(self, default_seed)
        self._in = self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F()))
        self._out = self.DeclareAbstractOutputPort(
            "depth_image",
            lambda: AbstractValue.Make(ImageDepth32F()),
            self._calc,
            prerequisites_of_calc={
                self._in.ticket(),
                self.time_ticket(),
                self.numeric_parameter_ticket(NumericParameterIndex(self._seed_index)),
            },
        )

    def depth_image_input_port(self):
        return self._in

    def depth_image_output_port(self):
        return self._out

    def set_seed(self, context: Context, seed: int) -> None:
        """Sets the noise seed (a non-negative integer) in this system's ``context``."""
        seed_parameter.set_seed(context, self._seed_index, seed)

    def seed(self, context: Context) -> int:
        """The noise seed in this system's ``context``."""
        return seed_parameter.get_seed(context, self._seed_index)

    def apply(self, depth: np.ndarray, time: float, seed: int) -> np.ndarray:
        """The noisy copy of a (H, W) float32 depth array at ``time`` (s) for ``seed``."""
        z = np.array(depth, dtype=np.float32, copy=True)
        if self._std == 0.0 and self._dropout == 0.0:
            return z
        k = int(np.floor(time * self._rate + 1e-9))
        rng = np.random.default_rng([int(seed), k])
        valid = np.isfinite(z) & (z > 0)
        if self._std > 0:
            noise = rng.standard_normal(z.shape).astype(np.float32)
            z[valid] += (self._std * z[valid] ** 2) * noise[valid]
        if self._dropout > 0:
            drop = rng.random(z.shape) < self._dropout
            z[valid & drop] = 0.0
        return z

    def _calc(self, context, output):
        image = self._in.Eval(context)
        out = output.get_mutable_value()
        if out.width() != image.width() or out.height() != image.height():
            out.resize(image.width(), image.height())
        noisy = self.apply(image.data[:, :, 0], context.get_time(), self.seed(context))
        out.mutable_data[:, :, 0] = noisy
