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
from hev_sim.nodes.core import event_source, publisher_verdict
from hev_sim.nodes.message_bounds import message_bounds

DIAGNOSTICS_PERIOD_S = 0.5
"""Shortest interval between two ``diagnostics`` messages of one node (sent only on change)."""
GRAPH_WAIT_S = 5.0
"""Longest wait for the ROS graph to name an event's publisher (discovery still running), s."""


class EventGate:
    """Episode events accepted only from a node that publishes ``episode/events`` under the
    name their ``info.source`` gives, in this node's namespace (:func:`publisher_verdict`).

    rclpy hands no publisher id with a message, so the check is that such a node exists; while a
    publisher's node is still unknown (discovery) the event waits, up to :data:`GRAPH_WAIT_S`.
    A refused event is counted ``rejected`` on the node's ``diagnostics`` with the reason.
    """

    def __init__(self, node: Node, wait_s: float = GRAPH_WAIT_S) -> None:
        self.node, self.wait_s, self.pending = node, wait_s, []
        self.topic = node.resolve_topic_name(topics.EPISODE_EVENTS)

    def submit(self, event, accept) -> None:
        """Call ``accept(event)`` once its source is verified (now or from :meth:`poll`)."""
        verdict, reason = self._verdict(event)
        if verdict == "wait":
            self.pending.append((event, accept, time.monotonic()))
        else:
            self._settle(event, accept, verdict, reason)

    def poll(self) -> None:
        """Settle the events waiting for discovery."""
        waiting, self.pending = self.pending, []
        for event, accept, since in waiting:
            verdict, reason = self._verdict(event)
            if verdict == "wait" and time.monotonic() - since < self.wait_s:
                self.pending.append((event, accept, since))
            else:
                self._settle(event, accept, verdict, reason)

    def _verdict(self, event) -> tuple[str, str]:
        pubs = [(i.node_name, i.node_namespace)
                for i in self.node.get_publishers_info_by_topic(self.topic)]
        return publisher_verdict(event_source(event), self.node.get_namespace(), pubs)

    def _settle(self, event, accept, verdict: str, reason: str) -> None:
        if verdict == "ok":
            accept(event)
        else:
            self.node.inputs.guard.count(topics.EPISODE_EVENTS, "rejected",
                                         f"{event.kind} of episode {event.episode}: {reason}")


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


def declare_config(node: Node, cls: type, overrides: dict | None = None, checks=None,
                   runtime=None):
    """Declare ``cls``'s fields as parameters (CLI flags as defaults), validate, build ``cls``.

    Shared by the hev nodes: ranges/choices go into the descriptors, runtime sets are validated
    (``checks``: extra per-name checks returning a reason), and the config is rebuilt through
    ``configtools.from_dict`` so a bad value raises ``ConfigError`` naming the field.
    ``runtime``: the names the node applies when set at run time; every other field is declared
    read-only, so ``ros2 param set`` is refused instead of succeeding with no effect
    (None: all settable, the node's own callback decides).
    """
    overrides = overrides or {}
    specs = [dataclasses.replace(s, default=overrides.get(s.name, s.default))
             for s in configtools.parameter_specs(cls)]
    fixed = () if runtime is None else [s.name for s in specs if s.name not in set(runtime)]
    values = declare_from_specs(node, specs, read_only=fixed)
    add_validator(node, specs, checks)
    return configtools.from_dict(cls, {k: v for k, v in values.items() if v is not None})


