"""The seed convention of the noisy sensors: a non-negative integer numeric parameter."""

from __future__ import annotations


def check_seed(name: str, seed) -> int:
    """``seed`` as an int; raises ValueError (naming ``name``) unless it is an integer in
    [0, 2^53), which a numeric parameter (a float) stores exactly."""
    if isinstance(seed, bool) or int(seed) != seed or not 0 <= seed < 2**53:
        raise ValueError(f"{name}: expected an integer seed in [0, 2^53), got {seed!r}")
    return int(seed)
