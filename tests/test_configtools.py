"""configtools: one dataclass → docs, CLI flags, YAML, ROS parameter specs, with validation."""
import argparse
from dataclasses import dataclass, field

import pytest

from hev_sim import configtools as ct


@dataclass(frozen=True)
class Inner:
    """An inner section."""

    beta: float = field(default=350.0, metadata={"range": (0.0, 1e6)})
    """Weight of the SoC term."""


@dataclass(frozen=True)
class Outer:
    """An outer config."""

    name: str = "x"
    """Run name."""
    episodes: int = 10
    """Number of episodes."""
    inner: Inner = field(default_factory=Inner)
    """Nested section."""


def test_field_docs_and_specs():
    assert ct.field_docs(Outer)["episodes"] == "Number of episodes."
    specs = {s.name: s for s in ct.parameter_specs(Outer)}
    assert specs["inner.beta"].range == (0.0, 1e6)
    assert specs["inner.beta"].doc == "Weight of the SoC term."
    assert specs["episodes"].type is int


def test_cli_yaml_roundtrip(tmp_path):
    parser = argparse.ArgumentParser()
    ct.add_arguments(parser, Outer)
    cfg = ct.from_namespace(Outer, parser.parse_args(["--episodes", "3", "--inner.beta", "2.5"]))
    assert cfg == Outer(episodes=3, inner=Inner(beta=2.5))
    ct.save_yaml(cfg, tmp_path / "c.yaml")
    assert ct.load_yaml(Outer, tmp_path / "c.yaml") == cfg


def test_errors_name_the_field():
    with pytest.raises(ct.ConfigError, match="inner.beta"):
        ct.from_dict(Outer, {"inner": {"beta": -1.0}})
    with pytest.raises(ct.ConfigError, match="episods"):
        ct.from_dict(Outer, {"episods": 3})
    with pytest.raises(ct.ConfigError, match="episodes"):
        ct.from_dict(Outer, {"episodes": "many"})


@dataclass(frozen=True)
class WithOptional:
    """Optional fields in both spellings."""

    path: str | None = None
    """A path, or None."""
    scale: float | None = None
    """A number, or None."""


def test_optional_union_fields():
    specs = {s.name: s for s in ct.parameter_specs(WithOptional)}
    assert specs["path"].type is str and specs["scale"].type is float
    assert ct.from_dict(WithOptional, {"scale": "2.5"}).scale == 2.5
    assert ct.from_dict(WithOptional, {"path": None}).path is None
