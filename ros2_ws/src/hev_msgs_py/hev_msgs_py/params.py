"""ROS parameters from config specs: declare with descriptors and ranges, read back, validate.

Works on :class:`hev_msgs_py.config.ParamSpec` records (or any record with their attributes
``name, default, doc, type, range, choices``)::

    from hev_msgs_py.config import parameter_specs
    specs = parameter_specs(VehicleSimConfig)
    declare_from_specs(node, specs, read_only={"dt_s"})
    add_validator(node, specs)                       # rejects bad runtime sets with a reason
    cfg = read_into(node, VehicleSimConfig)

This module imports rclpy message types only; it needs a node for the calls, not at import.
"""
from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Callable, Iterable, Mapping, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)

from .errors import ParamError

__all__ = ["parameter_overrides", "descriptor_for",
           "declare_from_specs", "read_values", "read_into", "check_value", "make_validator",
           "add_validator"]

Check = Callable[[Any], "str | None"]
"""Extra per-parameter check: returns a reason string to reject, or None to accept."""

_SCALAR_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
                 float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}
_ARRAY_TYPES = {bool: ParameterType.PARAMETER_BOOL_ARRAY,
                int: ParameterType.PARAMETER_INTEGER_ARRAY,
                float: ParameterType.PARAMETER_DOUBLE_ARRAY,
                str: ParameterType.PARAMETER_STRING_ARRAY}


def _is_missing(value: Any) -> bool:
    return value is None or value is dataclasses.MISSING


def _base(tp: Any) -> Any:
    """Strip ``X | None`` / ``Optional[X]`` to ``X``; ``tuple[...]`` to ``tuple``."""
    args = [a for a in typing.get_args(tp) if a is not type(None)]
    if typing.get_origin(tp) in (typing.Union, types.UnionType) and len(args) == 1:
        return _base(args[0])
    return typing.get_origin(tp) or tp


def _ros_type(spec: Any) -> int:
    tp = _base(spec.type)
    if tp in _SCALAR_TYPES:
        return _SCALAR_TYPES[tp]
    if tp in (tuple, list):
        items = tuple(spec.default) if not _is_missing(spec.default) else ()
        item_type = type(items[0]) if items else str
        return _ARRAY_TYPES.get(item_type, ParameterType.PARAMETER_STRING_ARRAY)
    raise ParamError(f"parameter '{spec.name}': type {spec.type!r} cannot be a ROS parameter; "
                     "use bool, int, float, str or a tuple of one of them")


def descriptor_for(spec: Any, *, read_only: bool = False) -> ParameterDescriptor:
    """Build the ParameterDescriptor of one spec (description, type, range, choices)."""
    desc = ParameterDescriptor(name=spec.name, type=_ros_type(spec), description=spec.doc or "",
                               read_only=read_only)
    tp = _base(spec.type)
    if spec.range is not None:
        lo, hi = spec.range
        if tp is float:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                            to_value=float(hi), step=0.0)]
        elif tp is int:
            desc.integer_range = [IntegerRange(from_value=int(math.ceil(lo)),
                                               to_value=int(math.floor(hi)), step=1)]
    if spec.choices:
        desc.additional_constraints = "one of: " + ", ".join(str(c) for c in spec.choices)
    return desc


def _ros_default(spec: Any) -> Any:
    tp = _base(spec.type)
    if tp is float and isinstance(spec.default, int) and not isinstance(spec.default, bool):
        return float(spec.default)
    if tp in (tuple, list):
        return list(spec.default)
    return spec.default


def declare_from_specs(node: Any, specs: Iterable[Any], *, read_only: Iterable[str] = (),
                       prefix: str = "") -> dict[str, Any]:
    """Declare one ROS parameter per spec and return ``{spec.name: current value}``.

    Values given on the command line or in a YAML parameter file override the defaults (and
    are checked against the ranges by rclpy). Specs without a default are declared by type only
    and read back as None until set.

    Args:
        node: an ``rclpy.node.Node``.
        specs: ParamSpec-like records.
        read_only: spec names to declare read-only (fixed for the node's lifetime).
        prefix: prepended to every parameter name (e.g. ``"sim."``).
    """
    from rclpy.parameter import Parameter
    fixed, specs = set(read_only), list(specs)
    unknown = fixed - {s.name for s in specs}
    if unknown:
        raise ParamError(f"read_only names {sorted(unknown)} are not among the specs")
    for spec in specs:
        desc = descriptor_for(spec, read_only=spec.name in fixed)
        if _is_missing(spec.default) or (_base(spec.type) in (tuple, list) and not spec.default):
            value: Any = Parameter.Type(desc.type)
        else:
            value = _ros_default(spec)
        check_value(spec, value if not isinstance(value, Parameter.Type) else None)
        node.declare_parameter(prefix + spec.name, value, desc)
    return read_values(node, specs, prefix=prefix)


def read_values(node: Any, specs: Iterable[Any], *, prefix: str = "") -> dict[str, Any]:
    """Return ``{spec.name: value}`` of declared parameters (arrays as tuples, unset as None)."""
    from rclpy.exceptions import ParameterUninitializedException
    out: dict[str, Any] = {}
    for spec in specs:
        try:
            value = node.get_parameter(prefix + spec.name).value
        except ParameterUninitializedException:
            value = None
        out[spec.name] = tuple(value) if isinstance(value, (list, tuple)) else value
    return out


def read_into(node: Any, cls: Any, *, prefix: str = "") -> Any:
    """Build dataclass ``cls`` from the node's parameters (nested fields as dotted names).

    The parameters must have been declared (e.g. with :func:`declare_from_specs` over
    ``configtools.parameter_specs(cls)``). Unset parameters keep the field default. Given a
    sequence of specs instead of a class, returns :func:`read_values` (a flat dict).
    """
    if not isinstance(cls, type) and isinstance(cls, (list, tuple)):
        return read_values(node, cls, prefix=prefix)
    if not dataclasses.is_dataclass(cls):
        raise ParamError(f"read_into needs a dataclass type or a list of specs, got {cls!r}")
    hints, kwargs = typing.get_type_hints(cls), {}
    for f in dataclasses.fields(cls):
        name = prefix + f.name
        if dataclasses.is_dataclass(hints[f.name]):
            kwargs[f.name] = read_into(node, hints[f.name], prefix=name + ".")
            continue
        if not node.has_parameter(name):
            raise ParamError(f"parameter '{name}' is not declared; declare the specs of "
                             f"{cls.__name__} before reading them")
        (value,) = read_values(node, [_NameOnly(name)]).values()
        if value is not None:
            kwargs[f.name] = value
    return cls(**kwargs)


@dataclasses.dataclass(frozen=True)
class _NameOnly:
    name: str


def _not_utf8(value: Any) -> str | None:
    """The first text of ``value`` (a str or a sequence of them) that is not UTF-8, escaped."""
    for text in (value if isinstance(value, (list, tuple)) else (value,)):
        if not isinstance(text, str):
            continue
        try:
            text.encode("utf-8")
        except UnicodeEncodeError:
            try:                   # a file name's undecodable bytes (os.fsdecode's surrogates)
                raw = text.encode("utf-8", "surrogateescape")
            except UnicodeEncodeError:
                raw = text.encode("utf-8", "backslashreplace")
            return raw.decode("utf-8", "backslashreplace")
    return None


def check_value(spec: Any, value: Any) -> str | None:
    """Return why ``value`` is not acceptable for ``spec`` (None when it is)."""
    if value is None:
        return None
    bad_text = _not_utf8(value)
    if bad_text is not None:      # e.g. a file name in another encoding: rclpy cannot send it
        return (f"parameter '{spec.name}' = '{bad_text}' is not UTF-8 text, which every ROS "
                "string parameter must be; rename the file (or link it) to a UTF-8 name")
    if isinstance(value, float) and not math.isfinite(value):
        return f"parameter '{spec.name}' = {value!r} is not finite; give a finite number"
    if spec.range is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
        lo, hi = spec.range
        if not lo <= value <= hi:
            return f"parameter '{spec.name}' = {value!r} is outside [{lo}, {hi}]"
    if spec.choices and str(value) not in {str(c) for c in spec.choices}:
        return f"parameter '{spec.name}' = {value!r} is not one of {list(spec.choices)}"
    return None


def make_validator(specs: Sequence[Any], checks: Mapping[str, Check] | None = None, *,
                   prefix: str = "") -> Callable[[list], SetParametersResult]:
    """An on-set-parameters callback rejecting out-of-range / bad-choice / NaN values.

    Args:
        specs: ParamSpec-like records (ranges and choices are enforced).
        checks: extra checks by spec name, each returning a reason to reject or None.
        prefix: the prefix the parameters were declared with.
    """
    by_name = {prefix + s.name: s for s in specs}
    extra = {prefix + k: v for k, v in (checks or {}).items()}

    def validate(params: list) -> SetParametersResult:
        for param in params:
            spec = by_name.get(param.name)
            reason = check_value(spec, param.value) if spec is not None else None
            if reason is None and param.name in extra:
                reason = extra[param.name](param.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    return validate


def add_validator(node: Any, specs: Sequence[Any], checks: Mapping[str, Check] | None = None,
                  *, prefix: str = "") -> Callable[[list], SetParametersResult]:
    """Register :func:`make_validator` on ``node`` and return the callback."""
    callback = make_validator(specs, checks, prefix=prefix)
    node.add_on_set_parameters_callback(callback)
    return callback


def parameter_overrides(values: Mapping[str, Any], specs: Sequence[Any]) -> list[Any]:
    """rclpy ``Parameter`` overrides (for ``Node(parameter_overrides=...)``) from flag values.

    Args:
        values: ``{spec name: value}`` of the flags given (``config.flag_values``).
        specs: the node's ParamSpec records (ranges and choices are checked).

    Raises:
        ParamError: a value outside its range or choices (checked before ROS starts).
    """
    from rclpy.parameter import Parameter
    out = []
    for spec in specs:
        value = values.get(spec.name)
        if value is None:
            continue
        reason = check_value(spec, value)
        if reason:
            raise ParamError(reason)
        if spec.type in (tuple, list):
            value = list(value)
            if not value:
                continue
        out.append(Parameter(spec.name, value=float(value) if spec.type is float else value))
    return out
