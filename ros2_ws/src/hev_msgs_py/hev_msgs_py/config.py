"""Config dataclasses → flat parameter specs and CLI flags (the config-to-parameters layer).

A config is a (frozen) dataclass whose every field is followed by a one-line docstring, the
CleanRL ``Args`` style::

    @dataclass(frozen=True)
    class RewardConfig:
        beta: float = 350.0
        \"\"\"Weight of the SoC-deviation term (paper: 350).\"\"\"

Optional bounds go in the field metadata: ``field(default=0.6, metadata={"range": (0.0, 1.0)})``
(or ``"choices"``; a ``Literal[...]`` type gives the choices too). From that one declaration:

* :func:`field_docs` — the docstrings, by parsing the class source;
* :func:`parameter_specs` — flat :class:`ParamSpec` records (nested dataclasses dotted:
  ``reward.beta``) that :mod:`hev_msgs_py.params` turns into ROS parameters with descriptors;
* :func:`add_arguments` / :func:`flag_values` — one ``argparse`` flag per spec and the flags given.

Every node of the three packages uses this one layer; ``hev_sim.configtools`` adds validation
(``from_dict``), YAML and atomic writes on top. This module imports neither rclpy nor any message
package, nor anything of hev_sim.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import textwrap
import types
import typing
from dataclasses import MISSING, dataclass, fields, is_dataclass
from functools import lru_cache
from typing import Any, Mapping

__all__ = ["ParamSpec", "field_docs", "parameter_specs", "add_arguments", "flag_values",
           "to_dict", "flatten", "base_type", "BOOL_SPELLINGS", "parse_bool"]


@dataclass(frozen=True)
class ParamSpec:
    """A flat, ROS-agnostic description of one configuration field."""

    name: str
    """Dotted field name, e.g. ``reward.beta``."""
    default: Any
    """Default value (a scalar or a tuple of scalars; ``dataclasses.MISSING`` when required)."""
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


def _default_of(f: dataclasses.Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return MISSING


def base_type(tp: Any) -> Any:
    """Strip Optional[...] and Literal[...] to a concrete scalar type (or tuple)."""
    origin = typing.get_origin(tp)
    if origin is typing.Union or origin is types.UnionType:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return base_type(args[0]) if len(args) == 1 else str
    if origin is typing.Literal:
        return type(typing.get_args(tp)[0])
    if origin is tuple:
        return tuple
    return tp


def parameter_specs(cls: type, prefix: str = "") -> list[ParamSpec]:
    """Flatten a config dataclass into :class:`ParamSpec` records (nested dataclasses dotted)."""
    docs, hints, specs = field_docs(cls), typing.get_type_hints(cls), []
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
                               type=base_type(tp), range=f.metadata.get("range"),
                               choices=choices or f.metadata.get("choices")))
    return specs


def to_dict(cfg: Any) -> dict[str, Any]:
    """Nested plain-Python dict of a config (tuples become lists, for YAML/JSON)."""
    def conv(v: Any) -> Any:
        if is_dataclass(v):
            return {f.name: conv(getattr(v, f.name)) for f in fields(v)}
        if isinstance(v, (tuple, list)):
            return [conv(x) for x in v]
        return v
    return conv(cfg)


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"reward": {"beta": 1}}`` → ``{"reward.beta": 1}``."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(flatten(v, prefix + k + "."))
        else:
            out[prefix + k] = v
    return out


BOOL_SPELLINGS: dict[str, bool] = {"true": True, "false": False, "1": True, "0": False,
                                   "yes": True, "no": False, "on": True, "off": False}
"""Every accepted spelling of a boolean flag or YAML/CLI text value (case-insensitive)."""


def parse_bool(text: str, what: str = "value") -> bool:
    """``"true"``/``"false"`` (or another :data:`BOOL_SPELLINGS` key, any case) → bool.

    Raises:
        ValueError: any other text (a typo such as ``maybe`` is refused, never read as false).
    """
    key = str(text).strip().lower()
    if key not in BOOL_SPELLINGS:
        raise ValueError(f"{what} {text!r} is not a boolean; use true or false "
                         f"(or {'/'.join(k for k in BOOL_SPELLINGS if k not in ('true', 'false'))})")
    return BOOL_SPELLINGS[key]


def _parse_bool(text: str) -> bool:
    """argparse ``type=`` of boolean flags: :func:`parse_bool`, refusals as usage errors."""
    try:
        return parse_bool(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(parser: argparse.ArgumentParser, cls: type, prefix: str = "",
                  defaults: Any | None = None) -> None:
    """Add one ``--flag`` per (flattened) field of ``cls``; help text is the field docstring.

    Flags default to ``None`` (meaning "not given"), so a caller can layer CLI values over a YAML
    file over the dataclass defaults (:func:`flag_values`).
    """
    group = parser.add_argument_group(cls.__name__, (cls.__doc__ or "").strip().split("\n")[0])
    base = flatten(to_dict(defaults)) if defaults is not None else None
    for spec in parameter_specs(cls):
        flag = "--" + (prefix + spec.name).replace("_", "-")
        default = spec.default if base is None else base.get(spec.name, spec.default)
        shown = f" (default: {default!r})" if default is not MISSING else " (required)"
        kw: dict[str, Any] = {"dest": (prefix + spec.name).replace(".", "__"), "default": None,
                              "help": (spec.doc + shown).replace("%", "%%")}  # argparse %-formats help
        if spec.type is bool:
            kw["type"] = _parse_bool
            kw["metavar"] = "{true,false}"
        elif spec.type is tuple:
            kw["type"] = str
            kw["metavar"] = "A,B,..."
        else:
            kw["type"] = spec.type
        if spec.choices:
            kw["choices"] = [spec.type(c) for c in spec.choices]
        group.add_argument(flag, **kw)


def flag_values(ns: argparse.Namespace, cls: type, prefix: str = "",
                split_tuples: bool = False) -> dict[str, Any]:
    """The flags of :func:`add_arguments` that were given: ``{dotted field: value}``.

    ``split_tuples``: turn ``"a,b"`` of tuple fields into ``("a", "b")`` (empty items dropped);
    otherwise the text is left for the validating layer (``configtools.from_dict``) to split.
    """
    out = {}
    for spec in parameter_specs(cls):
        value = getattr(ns, (prefix + spec.name).replace(".", "__"), None)
        if value is None:
            continue
        if split_tuples and spec.type is tuple and isinstance(value, str):
            value = tuple(x for x in value.split(",") if x)
        out[spec.name] = value
    return out
