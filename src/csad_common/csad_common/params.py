"""ROS parameters from config dataclasses (csad_model.config): declared once from the same
metadata (description, range, choices), validated as a whole on every set, refused with a
reason (the node keeps its old configuration)."""
from __future__ import annotations

from typing import Callable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)

from rclpy.exceptions import ParameterUninitializedException
from rclpy.parameter import Parameter

from csad_model.config import ConfigError, as_dict, build, flat_specs

_TYPES = {"float": ParameterType.PARAMETER_DOUBLE, "int": ParameterType.PARAMETER_INTEGER,
          "bool": ParameterType.PARAMETER_BOOL, "str": ParameterType.PARAMETER_STRING,
          "floats": ParameterType.PARAMETER_DOUBLE_ARRAY}


def _descriptor(name, spec, read_only=False):
    desc = spec.description
    if spec.choices:
        desc += f" (one of: {', '.join(spec.choices)})"
    # dynamic typing: an integer written for a float (5 for 5.0) is accepted and converted by
    # csad_model.config.build, which also gives the reasons for refusals
    d = ParameterDescriptor(name=name, type=_TYPES[spec.kind], description=desc,
                            read_only=read_only, dynamic_typing=True)
    if spec.kind == "float" and spec.lo is not None and spec.hi is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo),
                                                     to_value=float(spec.hi), step=0.0)]
    elif spec.kind == "int" and spec.lo is not None and spec.hi is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=0)]
    elif spec.kind in ("float", "floats", "int") and (spec.lo is not None or spec.hi is not None):
        lo = "-inf" if spec.lo is None else spec.lo
        hi = "inf" if spec.hi is None else spec.hi
        d.additional_constraints = f"each value in [{lo}, {hi}]"
    return d


def _ros_value(spec, value):
    if spec.kind == "floats":
        return [float(x) for x in value]
    if spec.kind == "float":
        return value if isinstance(value, str) else float(value)    # a named choice: 'auto'
    return value


class ConfigParameters:
    """Declare ``cls``'s fields as parameters of ``node`` and keep a validated config.

    ``on_change(new_config, old_config)`` runs after an accepted change; it may raise
    ConfigError to refuse it. ``read_only`` names parameters that cannot change at run time.
    """

    def __init__(self, node, cls, *, prefix: str = "", on_change: Callable | None = None,
                 read_only: tuple = (), defaults=None):
        self.node, self.cls, self.prefix = node, cls, prefix
        self.on_change = on_change
        self.rejections = 0
        self.last_rejection = ""
        base = as_dict(defaults if defaults is not None else cls(), flat=True)
        self._specs = dict(flat_specs(cls))
        self._defaults = base
        for name, spec in self._specs.items():
            default = base.get(name)
            desc = _descriptor(prefix + name, spec, name in read_only)
            if spec.kind == "floats" and not default:
                # an empty list has no type in ROS 2: declare the type, no value
                desc.dynamic_typing = False
                node.declare_parameter(prefix + name, Parameter.Type.DOUBLE_ARRAY, desc)
            else:
                node.declare_parameter(prefix + name, _ros_value(spec, default), desc)
        try:
            self.config = build(cls, self._current())
        except ConfigError as exc:
            raise ConfigError(f"{node.get_name()}: invalid parameters: {exc}") from None
        node.add_on_set_parameters_callback(self._on_set)

    def _current(self) -> dict:
        out = {}
        for name, spec in self._specs.items():
            try:
                v = self.node.get_parameter(self.prefix + name).value
            except ParameterUninitializedException:
                v = self._defaults.get(name) or []
            if spec.kind == "floats" and v is not None:
                v = list(v)
            out[name] = v
        return out

    def _on_set(self, params) -> SetParametersResult:
        values = self._current()
        touched = False
        for p in params:
            if not p.name.startswith(self.prefix):
                continue
            name = p.name[len(self.prefix):]
            if name not in self._specs:
                continue
            touched = True
            v = p.value
            if self._specs[name].kind == "floats" and v is not None:
                v = list(v)
            values[name] = v
        if not touched:
            return SetParametersResult(successful=True)
        try:
            new = build(self.cls, values)
            if self.on_change is not None:
                self.on_change(new, self.config)
        except (ConfigError, ValueError) as exc:
            self.rejections += 1
            self.last_rejection = str(exc)
            self.node.get_logger().warning(f"parameter change refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        self.config = new
        return SetParametersResult(successful=True)
