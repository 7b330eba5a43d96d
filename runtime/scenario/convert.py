"""TOML values to typed fields: types, numbers, signs and finiteness, per key."""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import types
import typing
from pathlib import Path

from runtime.scenario.errors import _fail

# Key-name fragments of quantities that must be > 0 (or >= 0); estimates (``*_hat*``) are free.
_POSITIVE = (
    "mass",
    "inertia",
    "length",
    "dt_s",
    "duration",
    "gravity",
    "record_every",
    "safety_distance",
    "activation_radius",
    "blend_width",
    "filter",
    "gamma",
    "c1",
    "c2",
    "c_att",
    "nsb_gain",
    "arm_kd",
    "arm_lambda",
    "damping_threshold",
    "joint_margin",
    "radius",
    "stiffness",
    "pace",
    "_max_n",
)
_NON_NEGATIVE = (
    "feedback_",
    "delay_s",
    "com_fraction",
    "obstacle_gain",
    "joint_gain",
    "rest_gain",
    "damping_max",
    "damping_n_s_m",
    "settle",
    "_std_",
    "seed",
)
MONITORED = ("tilt", "singular", "slack_cable", "safety_distance", "saturation")
CONTROLLERS = ("continuous", "zoh")
#: Function families with a zero-order-hold loop (``<kind>_zoh_chunk`` in the manifest;
#: ``codegen/closed_loop.py: ZOH_KINDS``, tested against it).
ZOH_KINDS = ("paper", "swing", "swing_load_aware", "swing_geometric")
#: The controllers a scenario can fly (top-level ``controller``).
REFERENCE_CONTROLLERS = ("paper", "load_aware", "geometric")


def _kind_of(value) -> str:
    """``the string``, ``the list``...: what a wrong value is, to say in an error."""
    names = {str: "the string", bool: "the boolean", list: "the list", dict: "the table"}
    return names.get(type(value), f"a {type(value).__name__}")


def _check_number(file: Path, key: str, value, name: str, kind: type):
    if kind is bool:
        if not isinstance(value, bool):
            _fail(file, key, f"expected true or false, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        _fail(file, key, f"expected a number, got {_kind_of(value)} {value!r}")
    if kind is int and not isinstance(value, int):
        _fail(file, key, f"expected an integer, got {value!r}")
    unbounded_ok, positive, non_negative = _sign_rules(name)
    if math.isnan(value) or value == -math.inf or (value == math.inf and not unbounded_ok):
        _fail(file, key, f"must be finite, got {value!r}")
    if positive and value <= 0:
        _fail(file, key, f"must be > 0, got {value!r}")
    if non_negative and value < 0:
        _fail(file, key, f"must be >= 0, got {value!r}")
    return kind(value)


@functools.cache
def _sign_rules(name: str) -> tuple[bool, bool, bool]:
    """A number key's rules from its name: may be +inf, must be > 0, must be >= 0.

    Once per name (a campaign checks every key of a scenario per run).
    """
    unbounded_ok = name.endswith(("_max_n", "_max_n_m", "_max_m", "_max_abs"))  # limits
    free = "_hat" in name or "products" in name  # estimates, products of inertia: free
    positive = not free and any(p in name for p in _POSITIVE)
    non_negative = not free and any(p in name for p in _NON_NEGATIVE)
    return unbounded_ok, positive, non_negative


@functools.cache
def _hint_parts(hint) -> tuple:
    """``typing``'s view of a field's type, once per type.

    Its origin, its arguments, and the one non-None argument of an optional that is not a
    dataclass (else None).
    """
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    optional = [a for a in args if a is not type(None)]
    plain = (
        origin in (typing.Union, types.UnionType)
        and len(optional) == 1
        and not (dataclasses.is_dataclass(optional[0]))
    )
    return origin, args, optional[0] if plain else None


def _convert(file: Path, key: str, name: str, value, hint):
    origin, args, optional = _hint_parts(hint)
    if optional is not None:
        # ``float | None``: unset means "the scenario's own value"; TOML has no None
        return _convert(file, key, name, value, optional)
    if origin is tuple:
        if not isinstance(value, list):
            _fail(file, key, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(
                _convert(file, f"{key}[{i}]", name, v, args[0]) for i, v in enumerate(value)
            )
        if len(value) != len(args):
            _fail(file, key, f"expected {len(args)} values, got {len(value)}")
        return tuple(
            _convert(file, f"{key}[{i}]", name, v, a)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )
    if dataclasses.is_dataclass(hint):
        return build(hint, value, file, key)
    if hint is str:
        if not isinstance(value, str):
            _fail(file, key, f"expected a string, got {value!r}")
        return value
    if hint in (float, int, bool):
        return _check_number(file, key, value, name, hint)
    raise TypeError(f"unsupported field type {hint}")  # a programming error, not user input


@functools.cache
def _type_hints(cls) -> dict:
    """``typing.get_type_hints`` once per class (campaigns build a scenario per run)."""
    return typing.get_type_hints(cls)


@functools.cache
def _field_names(cls) -> tuple[str, ...]:
    """The dataclass's field names, once per class."""
    return tuple(f.name for f in dataclasses.fields(cls))


def build(cls, table, file: Path, prefix: str):
    """A dataclass ``cls`` from a TOML table, checking every key."""
    if not isinstance(table, dict):
        _fail(file, prefix, f"expected a table, got {table!r}")
    hints = _type_hints(cls)
    fields = _field_names(cls)
    kwargs = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else key
        if key not in fields:
            close = difflib.get_close_matches(key, list(fields), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            _fail(file, path, f"unknown key{hint}")
        kwargs[key] = _convert(file, path, key, value, hints[key])
        choices = getattr(cls, "_choices", {}).get(key)
        if choices and kwargs[key] not in choices:
            named = " or ".join(repr(c) for c in choices)
            _fail(file, path, f"expected {named}, got {kwargs[key]!r}")
    return cls(**kwargs)
