"""ROS parameters from config specs: declare with descriptors and ranges, read back, validate.

Works on any record with the attributes of ``hev_sim.configtools.ParamSpec`` (``name, default,
doc, type, range, choices``) — duck-typed, so this package does not depend on hev_sim::

    from hev_sim import configtools as ct
    specs = ct.parameter_specs(VehicleSimConfig)
    declare_from_specs(node, specs, read_only={"dt_s"})
    add_validator(node, specs)                       # rejects bad runtime sets with a reason
    cfg = ct.from_dict(VehicleSimConfig, read_values(node, specs))   # or read_into(node, cls)

This module imports rclpy message types only; it needs a node for the calls, not at import.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import textwrap
import math
import types
import typing
from typing import Any, Callable, Iterable, Mapping, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)

from .errors import ParamError

__all__ = ["LocalSpec", "specs_of", "add_cli_flags", "cli_overrides", "descriptor_for",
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


def check_value(spec: Any, value: Any) -> str | None:
    """Return why ``value`` is not acceptable for ``spec`` (None when it is)."""
    if value is None:
        return None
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


@dataclasses.dataclass(frozen=True)
class LocalSpec:
    """A ParamSpec-like record for hev_msgs_py's own node configs (no hev_sim dependency)."""

    name: str
    """Parameter name."""
    default: Any
    """Default value (None = unset)."""
    doc: str
    """One-line description (the field docstring)."""
    type: Any
    """Python type: bool, int, float, str or tuple."""
    range: tuple[float, float] | None = None
    """Inclusive bounds for numbers, or None."""
    choices: tuple[str, ...] | None = None
    """Allowed string values, or None."""


def specs_of(cls: type) -> list[LocalSpec]:
    """Specs of a flat config dataclass whose fields carry a docstring below them.

    The same convention as ``hev_sim.configtools.parameter_specs`` (range/choices in the field
    metadata), reimplemented for flat configs so hev_msgs_py keeps no dependency on hev_sim.
    """
    body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body  # type: ignore
    docs = {a.target.id: " ".join(b.value.value.split()) for a, b in zip(body, body[1:])
            if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name)
            and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)}
    hints = typing.get_type_hints(cls)
    return [LocalSpec(f.name, f.default if f.default is not dataclasses.MISSING else None,
                      docs.get(f.name, ""), _base(hints[f.name]), f.metadata.get("range"),
                      f.metadata.get("choices")) for f in dataclasses.fields(cls)]


def add_cli_flags(parser: argparse.ArgumentParser, specs: Sequence[Any]) -> None:
    """One ``--flag`` per spec (help = its doc); values become parameter overrides."""
    for spec in specs:
        kw: dict[str, Any] = {"dest": spec.name, "default": None,
                              "help": f"{spec.doc} (default: {spec.default!r})"}
        if spec.type is bool:
            kw.update(type=lambda s: s.lower() in ("1", "true", "yes", "on"),
                      metavar="{true,false}")
        elif spec.type in (tuple, list):
            kw.update(type=lambda s: tuple(x for x in s.split(",") if x), metavar="A,B,...")
        else:
            kw["type"] = spec.type
        if spec.choices:
            kw["choices"] = list(spec.choices)
        parser.add_argument("--" + spec.name.replace("_", "-").replace(".", "-"), **kw)


def cli_overrides(ns: argparse.Namespace, specs: Sequence[Any]) -> list[Any]:
    """rclpy ``Parameter`` overrides for the flags given on the command line.

    Raises:
        ParamError: a value outside its range or choices (checked before ROS starts).
    """
    from rclpy.parameter import Parameter
    out = []
    for spec in specs:
        value = getattr(ns, spec.name, None)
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
