"""The hev-specific half of the graph nodes' runtime (cycle_player, vehicle_sim, ems_agent).

Config dataclasses as validated node parameters (:func:`declare_config`), the input guard and its
``diagnostics`` publisher (:class:`InputDiagnostics`), and :func:`node_main` = the shared
:func:`hev_msgs_py.nodes.runtime.node_main` with hev_sim's config validation. The generic part
(flags, the spin loop, the polled SIGINT/SIGTERM stop, shutdown order) lives in
:mod:`hev_msgs_py.nodes.runtime`; see docs/architecture.md.
"""
from __future__ import annotations

import dataclasses
import time

from rclpy.node import Node

from hev_msgs_py import qos, topics, validation
from hev_msgs_py.nodes import runtime
from hev_msgs_py.params import add_validator, declare_from_specs
from hev_sim import configtools
from hev_sim.nodes.message_bounds import message_bounds

DIAGNOSTICS_PERIOD_S = 0.5
"""Shortest interval between two ``diagnostics`` messages of one node (sent only on change)."""


def episode_event_or_warn(node: Node, msg):
    """The :class:`EpisodeEvent` of an ``episode/events`` message, or None if malformed (then
    counted and logged, rate-limited, by the node's :class:`InputDiagnostics`)."""
    return node.inputs.check(topics.EPISODE_EVENTS, validation.episode_event_checked, msg).value


class InputDiagnostics:
    """A node's :class:`hev_msgs_py.validation.InputGuard` and its ``diagnostics`` publisher.

    ``check(topic, checker, msg, ...)`` returns the checker's :class:`Checked` verdict (never
    raises); :meth:`poll` publishes the counts when they changed, at most every
    :data:`DIAGNOSTICS_PERIOD_S`, and :meth:`publish` at once (episode ends, start-up).
    """

    def __init__(self, node: Node, bounds=None) -> None:
        self.guard = validation.InputGuard(node.get_name(), node.get_logger().warn,
                                           bounds or message_bounds())
        self.pub = make_pub(node, topics.DIAGNOSTICS, qos.DIAGNOSTICS_QOS)
        self.next_s = 0.0
        self.publish()

    @property
    def bounds(self):
        """The value envelope the guard applies."""
        return self.guard.bounds

    def check(self, topic: str, checker, msg, *args):
        """The guard's verdict on ``msg`` (counted, logged if bad)."""
        return self.guard.check(topic, checker, msg, *args)

    def publish(self) -> None:
        """Send the counts now."""
        self.pub.publish(self.guard.to_msg())
        self.next_s = time.monotonic() + DIAGNOSTICS_PERIOD_S

    def poll(self) -> None:
        """Send the counts if they changed and the period has passed."""
        if self.guard.changed and time.monotonic() >= self.next_s:
            self.publish()


def node_main(argv, cls: type, name: str, doc: str | None, build, load_errors=(),
              run_kwargs=lambda node: {"fast_timeout_s": 0.01}) -> int:
    """:func:`hev_msgs_py.nodes.runtime.node_main`, the flags validated by
    ``configtools.from_dict`` (a bad value exits 2 naming the field, before ROS starts)."""
    return runtime.node_main(argv, cls, name, doc, build, load_errors, run_kwargs,
                             check=configtools.from_dict)


def make_pub(node: Node, name: str, profile):
    """A publisher of contract topic ``name`` (type from hev_msgs_py.topics) on ``node``."""
    return node.create_publisher(topics.topic(name).msg_type, name, profile)


def declare_config(node: Node, cls: type, overrides: dict | None = None, checks=None):
    """Declare ``cls``'s fields as parameters (CLI flags as defaults), validate, build ``cls``.

    Shared by the hev nodes: ranges/choices go into the descriptors, runtime sets are validated
    (``checks``: extra per-name checks returning a reason), and the config is rebuilt through
    ``configtools.from_dict`` so a bad value raises ``ConfigError`` naming the field.
    """
    overrides = overrides or {}
    specs = [dataclasses.replace(s, default=overrides.get(s.name, s.default))
             for s in configtools.parameter_specs(cls)]
    values = declare_from_specs(node, specs)
    add_validator(node, specs, checks)
    return configtools.from_dict(cls, {k: v for k, v in values.items() if v is not None})


