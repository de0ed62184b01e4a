"""hev_msgs_py.config + params: specs → declared ROS parameters with descriptors, read-back, validation."""
import argparse
from dataclasses import dataclass, field

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from hev_msgs_py import config as hc
from hev_msgs_py import params as hp
from hev_msgs_py.errors import ParamError
from ros_helpers import ros_domain  # noqa: F401  (fixture)


@dataclass(frozen=True)
class Inner:
    """A nested section."""

    beta: float = field(default=350.0, metadata={"range": (0.0, 1e6)})
    """Weight of the SoC term."""


@dataclass(frozen=True)
class NodeCfg:
    """A node config."""

    rate: float = field(default=1.0, metadata={"range": (0.1, 100.0)})
    """Rate factor."""
    loops: int = field(default=3, metadata={"range": (1, 10)})
    """Loop count."""
    mode: str = field(default="lockstep", metadata={"choices": ("lockstep", "realtime")})
    """Stepping mode."""
    topics: tuple = ("a", "b")
    """Topics."""
    policy_path: str | None = None
    """Checkpoint to load."""
    inner: Inner = field(default_factory=Inner)
    """Nested."""


def _specs():
    """The flattened specs of NodeCfg (the nested section dotted)."""
    return hc.parameter_specs(NodeCfg)


def test_parameter_specs_read_docstrings_ranges_choices():
    specs = {s.name: s for s in hc.parameter_specs(NodeCfg)}
    assert specs["inner.beta"] == hc.ParamSpec("inner.beta", 350.0, "Weight of the SoC term.",
                                               float, (0.0, 1e6))
    assert specs["rate"].doc == "Rate factor." and specs["rate"].range == (0.1, 100.0)
    assert specs["mode"].choices == ("lockstep", "realtime")
    assert specs["policy_path"].type is str and specs["policy_path"].default is None


def test_descriptor_ranges_and_types():
    specs = {s.name: s for s in _specs()}
    d = hp.descriptor_for(specs["rate"], read_only=True)
    assert d.read_only and d.type == ParameterType.PARAMETER_DOUBLE
    fp = d.floating_point_range[0]
    assert (fp.from_value, fp.to_value) == (0.1, 100.0)
    d = hp.descriptor_for(specs["loops"])
    assert (d.integer_range[0].from_value, d.integer_range[0].to_value) == (1, 10)
    assert "lockstep" in hp.descriptor_for(specs["mode"]).additional_constraints
    assert hp.descriptor_for(specs["topics"]).type == ParameterType.PARAMETER_STRING_ARRAY
    with pytest.raises(ParamError, match="cannot be a ROS parameter"):
        hp.descriptor_for(hc.ParamSpec("x", {}, "", dict))


def test_declare_read_validate(ros_domain):
    node = ros_domain.node("cfg_node", parameter_overrides=[Parameter("rate", value=2.5)])
    specs = _specs()
    values = hp.declare_from_specs(node, specs, read_only={"loops"})
    assert values["rate"] == 2.5 and values["policy_path"] is None
    assert values["topics"] == ("a", "b")
    desc = node.describe_parameter("rate")
    assert desc.description == "Rate factor." and desc.floating_point_range[0].to_value == 100.0
    hp.add_validator(node, specs, checks={"policy_path": lambda p: None if p.endswith(".pt")
                                          else "policy_path must end in .pt"})
    cases = [("rate", 500.0, False, "range"), ("rate", 4.0, True, ""),
             ("mode", "turbo", False, "not one of"), ("loops", 4, False, "read-only"),
             ("policy_path", "x.txt", False, ".pt"), ("policy_path", "a.pt", True, "")]
    for name, value, ok, reason in cases:
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert result.successful is ok, (name, value, result.reason)
        assert reason in result.reason
    cfg = hp.read_into(node, NodeCfg)
    assert cfg == NodeCfg(rate=4.0, policy_path="a.pt")
    assert hp.read_into(node, specs)["inner.beta"] == 350.0
    with pytest.raises(ParamError, match="read_only names"):
        hp.declare_from_specs(node, specs[:1], read_only={"nope"})


def test_check_value_rejects_nan_and_ranges():
    spec = hc.ParamSpec("rate", 1.0, "", float, (0.1, 100.0))
    assert "finite" in hp.check_value(spec, float("nan"))
    assert "outside" in hp.check_value(spec, 0.0)
    assert hp.check_value(spec, 1.0) is None


def test_cli_flags_become_overrides():
    parser = argparse.ArgumentParser()
    specs = hc.parameter_specs(NodeCfg)
    hc.add_arguments(parser, NodeCfg)
    ns = parser.parse_args(["--rate", "3", "--topics", "x,y", "--mode", "realtime"])
    values = hc.flag_values(ns, NodeCfg, split_tuples=True)
    got = {p.name: p.value for p in hp.parameter_overrides(values, specs)}
    assert got == {"rate": 3.0, "topics": ["x", "y"], "mode": "realtime"}
    with pytest.raises(ParamError, match="outside"):
        hp.parameter_overrides(hc.flag_values(parser.parse_args(["--rate", "1000"]), NodeCfg),
                               specs)
