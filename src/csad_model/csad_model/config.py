"""Configuration as data: frozen dataclasses whose fields carry a description and a valid range.

A config class declares its fields with :func:`param`::

    @dataclass(frozen=True)
    class MRSConfig:
        sat_m: tuple = param((2.0, 1.5, 1.0), "magnitude limits [X, Y, N] (N, N, N m)", lo=0.0)

:func:`build` turns a flat mapping (dotted keys: what ``csad_common.paramfile`` reads from a
parameter file, or the node's declared ROS parameters) into an instance and refuses a bad value
with a reason. The ROS side (``csad_common.params``) declares one ROS parameter per field from
the same metadata, so the ranges and descriptions exist once. No rclpy here.
"""
from __future__ import annotations

import math
import typing
from dataclasses import MISSING, dataclass, field, fields
from typing import Any


class ConfigError(ValueError):
    """A configuration value that is refused, with the reason."""


def param(default, description: str, *, lo: float | None = None, hi: float | None = None,
          choices: tuple | None = None, length: int | None = None, lo_open: bool = False):
    """A dataclass field with a description, an optional range [lo, hi] and choices."""
    if isinstance(default, list):
        default = tuple(default)
    if isinstance(default, tuple) and default and length is None:
        length = len(default)
    meta = {"description": description, "lo": lo, "hi": hi, "choices": choices,
            "length": length, "lo_open": lo_open}
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class FieldSpec:
    """What a config field accepts, for validation and for declaring ROS parameters."""

    name: str
    kind: str            # 'float', 'int', 'bool', 'str', 'floats', 'config'
    default: Any
    description: str
    lo: float | None
    hi: float | None
    choices: tuple | None
    length: int | None
    lo_open: bool = False
    sub: type | None = None


def specs(cls) -> list[FieldSpec]:
    """The fields of a config dataclass with their kinds and ranges."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in fields(cls):
        md = f.metadata
        hint = hints[f.name]
        default = f.default if f.default is not MISSING else (
            f.default_factory() if f.default_factory is not MISSING else None)
        if hasattr(hint, "__dataclass_fields__"):
            out.append(FieldSpec(f.name, "config", default, md.get("description", ""), None, None,
                                 None, None, sub=hint))
            continue
        origin = typing.get_origin(hint)
        if hint is bool:
            kind = "bool"
        elif hint is int:
            kind = "int"
        elif hint is float:
            kind = "float"
        elif hint is str:
            kind = "str"
        elif origin is tuple or hint is tuple:
            kind = "floats"
        else:
            raise TypeError(f"{cls.__name__}.{f.name}: unsupported type {hint}")
        out.append(FieldSpec(f.name, kind, default, md.get("description", ""), md.get("lo"),
                             md.get("hi"), md.get("choices"), md.get("length"),
                             md.get("lo_open", False)))
    return out


def _check_number(name: str, value, spec: FieldSpec) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name}: must be finite, got {value}")
    if spec.lo is not None and (value < spec.lo or (spec.lo_open and value == spec.lo)):
        op = ">" if spec.lo_open else ">="
        raise ConfigError(f"{name}: {value} is out of range; expected {op} {spec.lo}")
    if spec.hi is not None and value > spec.hi:
        raise ConfigError(f"{name}: {value} is out of range; expected <= {spec.hi}")
    return value


def check_value(spec: FieldSpec, value, prefix: str = ""):
    """Validate and normalise one value for ``spec``; raise ConfigError with the reason."""
    name = prefix + spec.name
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: expected true or false, got {value!r}")
        return value
    if spec.kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{name}: expected a string, got {value!r}")
        if spec.choices is not None and value not in spec.choices:
            raise ConfigError(f"unknown {spec.name.replace('_', ' ')} '{value}'; expected one of "
                              f"{', '.join(spec.choices)}")
        return value
    if spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ConfigError(f"{name}: expected an integer, got {value!r}")
        _check_number(name, value, spec)
        return int(value)
    if spec.kind == "float":
        if spec.choices is not None and isinstance(value, str):
            # a number or one of the named choices (e.g. capture_rate_hz: auto)
            if value not in spec.choices:
                raise ConfigError(f"{name}: expected a number or one of "
                                  f"{', '.join(spec.choices)}, got {value!r}")
            return value
        return _check_number(name, value, spec)
    if spec.kind == "floats":
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value]
        try:
            seq = list(value)
        except TypeError:
            raise ConfigError(f"{name}: expected a list of numbers, got {value!r}") from None
        if spec.length is not None and len(seq) != spec.length:
            raise ConfigError(f"{name}: expected {spec.length} values, got {len(seq)}")
        return tuple(_check_number(f"{name}[{i}]", v, spec) for i, v in enumerate(seq))
    raise ConfigError(f"{name}: cannot check kind {spec.kind}")


def build(cls, values: dict | None = None, *, prefix: str = ""):
    """An instance of config dataclass ``cls`` from ``values`` (nested dicts or dotted keys).

    Unknown keys are refused (a typo must not pass silently); missing keys take the defaults.
    The class may define ``validate(self)`` for checks across fields; it raises ConfigError.
    """
    values = dict(values or {})
    nested: dict[str, dict] = {}
    for key in [k for k in values if "." in k]:
        head, rest = key.split(".", 1)
        nested.setdefault(head, {})[rest] = values.pop(key)
    kwargs = {}
    known = set()
    for spec in specs(cls):
        known.add(spec.name)
        if spec.kind == "config":
            sub = dict(values.get(spec.name) or {})
            sub.update(nested.pop(spec.name, {}))
            base = spec.default if spec.default is not None else spec.sub()
            merged = {**as_dict(base, flat=True), **flatten(sub)}
            kwargs[spec.name] = build(spec.sub, merged, prefix=f"{prefix}{spec.name}.")
            continue
        if spec.name in values:
            kwargs[spec.name] = check_value(spec, values[spec.name], prefix)
    unknown = sorted((set(values) | set(nested)) - known)
    if unknown:
        raise ConfigError(f"unknown parameter(s) {', '.join(prefix + u for u in unknown)} for "
                          f"{cls.__name__}; expected some of {', '.join(sorted(known))}")
    obj = cls(**kwargs)
    validate = getattr(obj, "validate", None)
    if validate is not None:
        validate()
    return obj


def flatten(d: dict, prefix: str = "") -> dict:
    """A nested mapping as one level of dotted keys ({"a": {"b": 1}} -> {"a.b": 1})."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def as_dict(obj, *, flat: bool = False) -> dict:
    """The fields of a config instance as a dict (nested, or flat with dotted keys)."""
    out = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if hasattr(v, "__dataclass_fields__"):
            sub = as_dict(v, flat=flat)
            if flat:
                out.update({f"{f.name}.{k}": x for k, x in sub.items()})
            else:
                out[f.name] = sub
        else:
            out[f.name] = list(v) if isinstance(v, tuple) else v
    return out


def flat_specs(cls, prefix: str = "") -> list[tuple[str, FieldSpec]]:
    """(dotted name, spec) of every leaf field, for declaring ROS parameters."""
    out = []
    for spec in specs(cls):
        if spec.kind == "config":
            out.extend(flat_specs(spec.sub, f"{prefix}{spec.name}."))
        else:
            out.append((prefix + spec.name, spec))
    return out
