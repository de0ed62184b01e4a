"""One source of truth for configuration: dataclasses → CLI flags, YAML and ROS parameter specs.

A config is a (frozen) dataclass whose every field is followed by a one-line docstring, with
optional bounds in the field metadata (the declaration is described in :mod:`hev_msgs_py.config`).
From that one declaration this module derives

* :func:`field_docs`, :func:`parameter_specs`, :func:`add_arguments` — the docstrings, the flat
  ``ParamSpec`` records and the ``argparse`` flags (``--beta``): the shared config-to-parameters
  layer, defined once in :mod:`hev_msgs_py.config` (used by every node) and exported here;
* :func:`from_namespace` — a validated config from the parsed flags;
* :func:`to_dict` / :func:`from_dict` / :func:`load_yaml` / :func:`save_yaml` — YAML/JSON with
  validation that names the bad field and the fix;
* :func:`parameter_specs` — plain ``ParamSpec`` records a ROS node turns into
  ``declare_parameter`` calls with descriptors and ranges (see ``hev_msgs_py.params``).

Only scalar fields (bool, int, float, str) and tuples of scalars are supported on the CLI and as
ROS parameters; nested dataclasses are flattened with a dotted prefix (``reward.beta``).
This module imports neither rclpy nor any message package (``hev_msgs_py.config`` neither).
"""
from __future__ import annotations

import argparse
import json
import os
import stat
import tempfile
import types
import typing
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any, Mapping

from hev_msgs_py.config import (ParamSpec, add_arguments, base_type, field_docs, flag_values,
                                flatten, parameter_specs, parse_bool, to_dict)
from hev_sim.errors import HevSimError

__all__ = ["ConfigError", "ParamSpec", "field_docs", "parameter_specs", "add_arguments",
           "from_namespace", "from_dict", "validate", "to_dict", "replace", "atomic_write_text",
           "save_yaml", "read_yaml", "load_yaml", "dumps_json", "check_regular_file"]


class ConfigError(HevSimError):
    """A configuration value is missing, unknown or out of range; the message names the field."""


def _show(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a message stays one readable line)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "…"


_SCALARS = (bool, int, float, str)
"""Types a config value (or a tuple field's item) may have once parsed from YAML, CLI or ROS."""


def _convert(value: Any, base: Any) -> Any:
    """``value`` as the field's base type; ValueError/TypeError/OverflowError when it is not one."""
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        value = value.tolist()                  # numpy scalars and arrays as plain Python
    if base is bool:
        if isinstance(value, str):
            return parse_bool(value)
        if isinstance(value, bool) or (isinstance(value, (int, float)) and value in (0, 1)):
            return bool(value)
        raise ValueError(value)
    if base is int:
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(value)
        if not isinstance(value, (int, float, str)):
            raise TypeError(value)
        return int(value)
    if base is float:
        if not isinstance(value, (int, float, str)):
            raise TypeError(value)
        return float(value)
    if base is tuple:
        value = tuple(value.split(",")) if isinstance(value, str) else value
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, _SCALARS) for v in value):
            raise TypeError(value)
        return tuple(value)
    if base is str:
        if not isinstance(value, _SCALARS):
            raise TypeError(value)
        return str(value)
    return value


def _check_value(spec_name: str, value: Any, tp: Any, meta: Mapping[str, Any]) -> Any:
    base = base_type(tp)
    if value is None and typing.get_origin(tp) in (typing.Union, types.UnionType):
        return None
    try:
        value = _convert(value, base)
    except (TypeError, ValueError, OverflowError):
        what = "list of plain values" if base is tuple else getattr(base, "__name__", base)
        raise ConfigError(f"config field '{spec_name}': {_show(value)} is not a valid "
                          f"{what}; give a value of that type") from None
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
    if data is not None and not isinstance(data, Mapping):
        where = f"section '{prefix.rstrip('.')}'" if prefix else f"{cls.__name__} config"
        raise ConfigError(f"config {where} is {_show(data)}, not a mapping; give field: value "
                          f"pairs (known fields: {sorted(f.name for f in fields(cls))})")
    data = dict(data or {})
    bad_keys = [k for k in data if not isinstance(k, str)]
    if bad_keys:
        raise ConfigError(f"config key {_show(bad_keys[0])} under '{prefix or cls.__name__}' is "
                          f"not a field name; keys are text (known: {sorted(f.name for f in fields(cls))})")
    # Accept dotted keys ("reward.beta") as well as nested mappings.
    for key in [k for k in data if "." in k]:
        head, rest = key.split(".", 1)
        sub = data.setdefault(head, {})
        if isinstance(sub, Mapping) and not isinstance(sub, dict):
            sub = data[head] = dict(sub)
        if not isinstance(sub, dict):
            raise ConfigError(f"config field '{prefix}{head}' is both a value and a section")
        sub[rest] = data.pop(key)
    hints, kwargs = typing.get_type_hints(cls), {}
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


def replace(cfg: Any, **changes: Any) -> Any:
    """``dataclasses.replace`` with validation; dotted keys reach nested configs."""
    data = to_dict(cfg)
    merged = from_dict(type(cfg), {**flatten(data), **changes})
    return merged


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


MAX_YAML_BYTES = 256 * 1024
"""Largest config YAML read, bytes (the largest shipped config, study_converged.yaml, is 5.5 KiB)."""
MAX_YAML_DEPTH = 32
"""Deepest nesting of a config YAML (configs nest 3 levels; bounds PyYAML's recursive composer)."""


def _bounded_loader():
    """A ``yaml.SafeLoader`` refusing aliases (``*name``: a 451-byte "billion laughs" file expands
    to gigabytes once walked) and nesting deeper than :data:`MAX_YAML_DEPTH`."""
    import yaml

    class BoundedLoader(yaml.SafeLoader):
        depth = 0

        def compose_node(self, parent, index):
            event = self.peek_event()
            if isinstance(event, yaml.AliasEvent):
                raise yaml.composer.ComposerError(
                    None, None, f"alias *{event.anchor} refused: config files may not use YAML "
                    "aliases; write the value out", event.start_mark)
            self.depth += 1
            try:
                if self.depth > MAX_YAML_DEPTH:
                    raise yaml.composer.ComposerError(
                        None, None, f"nested deeper than {MAX_YAML_DEPTH} levels", event.start_mark)
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1
    return BoundedLoader


def read_yaml(path: str | os.PathLike, what: str = "config file") -> Any:
    """Parse a YAML file (empty → ``{}``) within bounds: a regular file of at most
    :data:`MAX_YAML_BYTES`, UTF-8, no aliases, at most :data:`MAX_YAML_DEPTH` levels deep.

    Raises:
        ConfigError: a missing, non-regular, oversized, undecodable or malformed file.
    """
    import yaml
    path = Path(path)
    check_regular_file(path, what, ConfigError)
    size = path.stat().st_size
    if size > MAX_YAML_BYTES:
        raise ConfigError(f"{what} {path} is {size} bytes, over the {MAX_YAML_BYTES // 1024} KiB "
                          "limit of a config file; give a YAML of config fields")
    try:
        return yaml.load(path.read_bytes().decode("utf-8"), Loader=_bounded_loader()) or {}
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {path} is not UTF-8 text ({exc.reason} at byte {exc.start}); "
                          "save it as UTF-8") from None
    except (yaml.YAMLError, RecursionError) as exc:
        reason = " ".join(str(exc).replace('in "<unicode string>", ', "at ").split())
        raise ConfigError(f"{what} {path} is not valid YAML: {reason}") from None


def check_regular_file(path: Path, what: str, error: type = None) -> None:
    """Raise ``error`` (default :class:`ConfigError`) unless ``path`` is an existing regular file
    (a FIFO, socket or device would block or never end when read: refused before opening)."""
    error = error or ConfigError
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise error(f"{what} {path} does not exist; check the path") from None
    except OSError as exc:
        raise error(f"{what} {path} cannot be read: {exc.strerror}") from None
    if stat.S_ISDIR(mode):
        raise error(f"{what} {path} is a folder; give a file")
    if not stat.S_ISREG(mode):
        raise error(f"{what} {path} is not a regular file (a FIFO, socket or device); give a "
                    "file on disk")


def load_yaml(cls: type, path: str | os.PathLike, section: str | None = None) -> Any:
    """Load ``cls`` from a YAML file (optionally one top-level section of it)."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} holds {_show(data)} ({type(data).__name__}); "
                          f"it must be a mapping of "
                          f"{'sections' if section else 'fields'}, e.g. "
                          f"{section or 'field'}: ...")
    if section is not None:
        data = data.get(section)
        if data is not None and not isinstance(data, dict):
            raise ConfigError(f"config file {path}: section '{section}' is {_show(data)}, not "
                              f"a mapping; give {section}: with field: value lines under it")
    # ROS 2 parameter files nest values under <node>: ros__parameters:
    if isinstance(data, dict) and len(data) == 1:
        (only,) = data.values()
        if isinstance(only, dict) and "ros__parameters" in only:
            data = only["ros__parameters"]
    try:
        return from_dict(cls, data)
    except ConfigError as exc:
        raise ConfigError(f"config file {path}: {exc}") from None


def dumps_json(cfg: Any) -> str:
    """JSON text of a config (stable key order)."""
    return json.dumps(to_dict(cfg), indent=2, sort_keys=False)


def from_namespace(cls: type, ns: argparse.Namespace, prefix: str = "", base: Any | None = None) -> Any:
    """Build ``cls`` from parsed flags layered over ``base`` (an instance) or the defaults."""
    data = flatten(to_dict(base)) if base is not None else {}
    data.update(flag_values(ns, cls, prefix))
    return from_dict(cls, data)
