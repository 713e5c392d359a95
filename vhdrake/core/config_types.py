"""Which field of a parsed YAML document does not fit its dataclass schema?

Drake's ``yaml_load_typed`` reports a value of the wrong type without the field's name (e.g.
``'float' object is not iterable`` for ``size: 0.6`` where a list is expected);
:func:`misfit_field` finds the field so that the error can name it.
"""

from __future__ import annotations

import dataclasses
import types
import typing


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _expected(hint, value) -> str | None:
    """What ``hint`` expects if ``value`` (parsed YAML) does not fit it, else None."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _expected(inner[0], value) if len(inner) == 1 else None
    if origin is list:
        if not isinstance(value, list):
            return "a list" + (" of numbers" if args and args[0] in (int, float) else "")
        if args and args[0] in (int, float) and not all(_is_number(v) for v in value):
            return "a list of numbers"
        return None
    if origin is dict:
        return None if isinstance(value, dict) else "a map"  # its entries: misfit_field
    if hint is float and not _is_number(value):
        return "a number"
    if hint is int and not (isinstance(value, int) and not isinstance(value, bool)):
        return "an integer"
    if hint is bool and not isinstance(value, bool):
        return "true or false"
    if hint is str and not isinstance(value, str):
        return "a string"
    return None


def misfit_field(schema, data, prefix: str = "") -> str | None:
    """The first field of ``data`` (parsed YAML) whose value does not fit the type of the
    dataclass ``schema``, as ``"table.size: expected a list of numbers, got 0.6"``; None if
    all fit (Drake's own config types, e.g. ``plant_config``, are not looked into)."""
    if not (dataclasses.is_dataclass(schema) and isinstance(data, dict)):
        return None
    hints = typing.get_type_hints(schema)
    for key, value in data.items():
        if key not in hints:
            continue  # an unknown field: Drake's message names it already
        name, hint = f"{prefix}{key}", hints[key]
        if dataclasses.is_dataclass(hint):
            if (found := misfit_field(hint, value, name + ".")) is not None:
                return found
        elif (expected := _expected(hint, value)) is not None:
            return f"{name}: expected {expected}, got {value!r}"
        elif typing.get_origin(hint) is dict and len(typing.get_args(hint)) == 2:
            for k, v in value.items():
                if (expected := _expected(typing.get_args(hint)[1], v)) is not None:
                    return f"{name}.{k}: expected {expected}, got {v!r}"
    return None
