"""The seed convention of vhdrake's systems: an integer seed held as a numeric parameter.

A system that draws random numbers declares one numeric parameter holding its seed (default
from its constructor's ``default_seed``) and derives every draw from (seed, a count in its
state, inputs or time), so a Context fully determines a run and one diagram runs any seed:
``system.set_seed(context, seed)``. (Drake's ``SetRandomContext`` cannot set it: pydrake does
not let a Python system override ``SetRandomParameters``.)
"""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, Context, LeafSystem


def check_seed(name: str, seed) -> int:
    """``seed`` as an int; raises ValueError (naming ``name``) unless it is an integer in
    [0, 2^53), which a numeric parameter (a float) stores exactly."""
    if isinstance(seed, bool) or int(seed) != seed or not 0 <= seed < 2**53:
        raise ValueError(f"{name}: expected an integer seed in [0, 2^53), got {seed!r}")
    return int(seed)


def declare_seed_parameter(system: LeafSystem, default_seed: int) -> int:
    """Declares the seed parameter of ``system`` (default ``default_seed``); its index."""
    value = float(check_seed("default_seed", default_seed))
    return system.DeclareNumericParameter(BasicVector([value]))


def get_seed(context: Context, index: int) -> int:
    """The seed held in parameter ``index`` of a system's ``context``."""
    return int(context.get_numeric_parameter(index).GetAtIndex(0))


def set_seed(context: Context, index: int, seed: int) -> None:
    """Stores ``seed`` (checked) in parameter ``index`` of a system's ``context``."""
    context.get_mutable_numeric_parameter(index).SetAtIndex(0, float(check_seed("seed", seed)))
