"""Argument checks shared by the object library: positive numbers, dimension lists, names.

Every check raises ``ValueError`` naming the bad argument first, e.g. ``"scale: expected a
finite number > 0, got 0.0"``.
"""

import math
import re

import numpy as np


def positive(name: str, value) -> float:
    """``value`` as a finite float > 0, else ValueError naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a positive number, got {value!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name}: expected a finite number > 0, got {value!r}")
    return v


def no_params(params: dict, what: str) -> None:
    """Raise if dimension parameters were given for something that is not a primitive."""
    if params:
        raise ValueError(
            f"{sorted(params)}: dimension parameters only apply to primitives, not to {what}"
        )


def sanitize(name: str) -> str:
    """``name`` with every character other than ``[A-Za-z0-9_]`` replaced by ``_`` (SDF/file)."""
    return re.sub(r"[^A-Za-z0-9_]", "_", name)


def vector(kind: str, key: str, value, n: int, scale: float) -> tuple[float, ...]:
    """``n`` positive lengths (m) for primitive parameter ``key``, multiplied by ``scale``."""
    arr = np.asarray(value, dtype=float).reshape(-1) if np.ndim(value) else None
    if arr is None or arr.size != n or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{key}: {kind} expects {n} positive lengths in metres, got {value!r}")
    return tuple(float(x) * scale for x in arr)


def scalar(kind: str, key: str, value, scale: float) -> float:
    """One positive length (m) for primitive parameter ``key`` (a number or a one-element list
    as a scenario file gives it), multiplied by ``scale``."""
    if isinstance(value, list | tuple | np.ndarray) and np.size(value) == 1:
        value = np.asarray(value).reshape(-1)[0]  # one-element list from a scenario file
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{key}: {kind} expects a positive length in metres, got {value!r}"
        ) from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{key}: {kind} expects a positive length in metres, got {value!r}")
    return v * scale
