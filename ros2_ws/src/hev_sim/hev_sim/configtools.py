"""One source of truth for configuration: dataclasses → CLI flags, YAML and ROS parameter specs.

A config is a (frozen) dataclass whose every field is followed by a one-line docstring, the
CleanRL ``Args`` style::

    @dataclass(frozen=True)
    class RewardConfig:
        beta: float = 350.0
        \"\"\"Weight of the SoC-deviation term (paper: 350).\"\"\"

Optional bounds go in the field metadata: ``field(default=0.6, metadata={"range": (0.0, 1.0)})``.
From that one declaration this module derives

* :func:`field_docs` — the docstrings, by parsing the class source;
* :func:`add_arguments` / :func:`from_namespace` — ``argparse`` flags (``--beta``);
* :func:`to_dict` / :func:`from_dict` / :func:`load_yaml` / :func:`save_yaml` — YAML/JSON with
  validation that names the bad field and the fix;
* :func:`parameter_specs` — plain ``ParamSpec`` records a ROS node turns into
  ``declare_parameter`` calls with descriptors and ranges (see ``hev_msgs_py.params``).

Only scalar fields (bool, int, float, str) and tuples of scalars are supported on the CLI and as
ROS parameters; nested dataclasses are flattened with a dotted prefix (``reward.beta``).
This module imports neither rclpy nor any message package.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import os
import tempfile
import textwrap
import types
import typing
from dataclasses import MISSING, dataclass, fields, is_dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from hev_sim.errors import HevSimError


class ConfigError(HevSimError):
    """A configuration value is missing, unknown or out of range; the message names the field."""


@dataclass(frozen=True)
class ParamSpec:
    """A flat, ROS-agnostic description of one configuration field."""

    name: str
    """Dotted field name, e.g. ``reward.beta``."""
    default: Any
    """Default value (a scalar or a tuple of scalars)."""
    doc: str
    """The field's one-line docstring."""
    type: type
    """Python type of the value: bool, int, float, str or tuple."""
    range: tuple[float, float] | None = None
    """Inclusive (low, high) bounds for numbers, or None."""
    choices: tuple[str, ...] | None = None
    """Allowed values for strings, or None."""


@lru_cache(maxsize=None)
def field_docs(cls: type) -> dict[str, str]:
    """Return ``{field_name: docstring}`` for a dataclass whose fields carry a docstring below them."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not is_dataclass(klass):
            continue
        try:
            src = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        body = ast.parse(src).body[0].body  # type: ignore[attr-defined]
        for node, nxt in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                    and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)
                    and isinstance(nxt.value.value, str)):
                docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def _resolved_types(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _default_of(f: dataclasses.Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return MISSING


def _base_type(tp: Any) -> Any:
    """Strip Optional[...] and Literal[...] to a concrete scalar type (or tuple)."""
    origin = typing.get_origin(tp)
    if origin is typing.Union or origin is types.UnionType:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _base_type(args[0]) if len(args) == 1 else str
    if origin is typing.Literal:
        return type(typing.get_args(tp)[0])
    if origin is tuple:
        return tuple
    return tp


def parameter_specs(cls: type, prefix: str = "") -> list[ParamSpec]:
    """Flatten a config dataclass into :class:`ParamSpec` records (nested dataclasses dotted)."""
    docs, hints, specs = field_docs(cls), _resolved_types(cls), []
    for f in fields(cls):
        tp, name = hints[f.name], prefix + f.name
        default = _default_of(f)
        if is_dataclass(tp):
            specs += parameter_specs(tp, prefix=name + ".")
            continue
        choices = None
        if typing.get_origin(tp) is typing.Literal:
            choices = tuple(str(a) for a in typing.get_args(tp))
        specs.append(ParamSpec(name=name, default=default, doc=docs.get(f.name, ""),
                               type=_base_type(tp), range=f.metadata.get("range"),
                               choices=choices or f.metadata.get("choices")))
    return specs


def _check_value(spec_name: str, value: Any, tp: Any, meta: Mapping[str, Any]) -> Any:
    base = _base_type(tp)
    if value is None and typing.get_origin(tp) in (typing.Union, types.UnionType):
        return None
    try:
        if base is bool:
            if isinstance(value, str):
                if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError(value)
                value = value.lower() in ("true", "1", "yes")
            value = bool(value)
        elif base is int:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            value = int(value)
        elif base is float:
            value = float(value)
        elif base is tuple:
            value = tuple(value.split(",")) if isinstance(value, str) else tuple(value)
        elif base is str:
            value = str(value)
    except (TypeError, ValueError):
        raise ConfigError(f"config field '{spec_name}': {value!r} is not a valid "
                          f"{getattr(base, '__name__', base)}; give a value of that type") from None
    rng = meta.get("range")
    if rng is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
        lo, hi = rng
        if not (lo <= value <= hi) or value != value:
            raise ConfigError(f"config field '{spec_name}': {value!r} is outside [{lo}, {hi}]; "
                              f"choose a value in that range")
    choices = meta.get("choices")
    if choices is None and typing.get_origin(tp) is typing.Literal:
        choices = typing.get_args(tp)
    if choices is not None and value not in choices:
        raise ConfigError(f"config field '{spec_name}': {value!r} is not one of {list(choices)}")
    return value


def from_dict(cls: type, data: Mapping[str, Any] | None, prefix: str = "") -> Any:
    """Build ``cls`` from a (possibly nested or dotted) mapping, validating every value.

    Raises:
        ConfigError: on an unknown key (listing the known ones) or a bad value.
    """
    data = dict(data or {})
    # Accept dotted keys ("reward.beta") as well as nested mappings.
    for key in [k for k in data if "." in k]:
        head, rest = key.split(".", 1)
        sub = data.setdefault(head, {})
        if not isinstance(sub, dict):
            raise ConfigError(f"config field '{prefix}{head}' is both a value and a section")
        sub[rest] = data.pop(key)
    hints, kwargs = _resolved_types(cls), {}
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"unknown config field(s) {[prefix + u for u in unknown]} for "
                          f"{cls.__name__}; known fields: {sorted(known)}")
    for f in fields(cls):
        if f.name not in data:
            continue
        tp, value = hints[f.name], data[f.name]
        if is_dataclass(tp):
            kwargs[f.name] = value if isinstance(value, tp) else from_dict(tp, value, prefix + f.name + ".")
        else:
            kwargs[f.name] = _check_value(prefix + f.name, value, tp, f.metadata)
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"{cls.__name__}: {exc}") from None


def validate(cfg: Any) -> Any:
    """Re-check every field of an existing config instance (ranges, types); returns it."""
    return from_dict(type(cfg), to_dict(cfg))


def to_dict(cfg: Any) -> dict[str, Any]:
    """Nested plain-Python dict of a config (tuples become lists, for YAML/JSON)."""
    def conv(v: Any) -> Any:
        if is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in fields(v)}
        if isinstance(v, (tuple, list)):
            return [conv(x) for x in v]
        return v
    return conv(cfg)


def replace(cfg: Any, **changes: Any) -> Any:
    """``dataclasses.replace`` with validation; dotted keys reach nested configs."""
    data = to_dict(cfg)
    merged = from_dict(type(cfg), {**_flatten(data), **changes})
    return merged


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(_flatten(v, prefix + k + "."))
        else:
            out[prefix + k] = v
    return out


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temp file in the same folder, fsync, rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save_yaml(cfg: Any, path: str | os.PathLike) -> None:
    """Write a config as YAML (atomically), with each field's docstring as a comment."""
    import yaml
    atomic_write_text(path, yaml.safe_dump(to_dict(cfg), sort_keys=False))


def read_yaml(path: str | os.PathLike, what: str = "config file") -> Any:
    """Parse a YAML file (empty → ``{}``); a missing or malformed file raises :class:`ConfigError`."""
    import yaml
    try:
        return yaml.safe_load(Path(path).read_text()) or {}
    except FileNotFoundError:
        raise ConfigError(f"{what} {path} does not exist; check the path") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{what} {path} is not valid YAML: {exc}") from None


def load_yaml(cls: type, path: str | os.PathLike, section: str | None = None) -> Any:
    """Load ``cls`` from a YAML file (optionally one top-level section of it)."""
    data = read_yaml(path)
    if section is not None:
        data = data.get(section, {})
    # ROS 2 parameter files nest values under <node>: ros__parameters:
    if isinstance(data, dict) and len(data) == 1:
        (only,) = data.values()
        if isinstance(only, dict) and "ros__parameters" in only:
            data = only["ros__parameters"]
    return from_dict(cls, data)


def dumps_json(cfg: Any) -> str:
    """JSON text of a config (stable key order)."""
    return json.dumps(to_dict(cfg), indent=2, sort_keys=False)


def add_arguments(parser: argparse.ArgumentParser, cls: type, prefix: str = "",
                  defaults: Any | None = None) -> None:
    """Add one ``--flag`` per (flattened) field of ``cls``; help text is the field docstring.

    Flags default to ``None`` (meaning "not given"), so :func:`from_namespace` can layer CLI values
    over a YAML file over the dataclass defaults.
    """
    group = parser.add_argument_group(cls.__name__, (cls.__doc__ or "").strip().split("\n")[0])
    base = to_dict(defaults) if defaults is not None else None
    for spec in parameter_specs(cls):
        flag = "--" + (prefix + spec.name).replace("_", "-")
        default = spec.default
        if base is not None:
            default = _flatten(base).get(spec.name, default)
        shown = f" (default: {default!r})" if default is not MISSING else " (required)"
        kw: dict[str, Any] = {"dest": (prefix + spec.name).replace(".", "__"), "default": None,
                              "help": (spec.doc + shown).replace("%", "%%")}  # argparse %-formats help
        if spec.type is bool:
            kw["type"] = lambda s: s.lower() in ("1", "true", "yes", "on")
            kw["metavar"] = "{true,false}"
        elif spec.type is tuple:
            kw["type"] = str
            kw["metavar"] = "A,B,..."
        else:
            kw["type"] = spec.type
        if spec.choices:
            kw["choices"] = [spec.type(c) for c in spec.choices]
        group.add_argument(flag, **kw)


def from_namespace(cls: type, ns: argparse.Namespace, prefix: str = "", base: Any | None = None) -> Any:
    """Build ``cls`` from parsed flags layered over ``base`` (an instance) or the defaults."""
    data = _flatten(to_dict(base)) if base is not None else {}
    for spec in parameter_specs(cls):
        value = getattr(ns, (prefix + spec.name).replace(".", "__"), None)
        if value is not None:
            data[spec.name] = value
    return from_dict(cls, data)
