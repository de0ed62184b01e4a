"""QoS profiles of the hev-ems graph, built once and shared by every publisher and subscriber.

Silent QoS mismatches are the most common ROS 2 failure, so nodes never build their own
profiles: they import these.

| profile | reliability | durability | history | used by |
|---|---|---|---|---|
| ``STATE_QOS`` | reliable | volatile | keep last ``STATE_DEPTH`` | per-step topics |
| ``COMMAND_QOS`` | reliable | volatile | keep last ``COMMAND_DEPTH`` | ``ems/engine_cmd`` |
| ``EVENTS_QOS`` | reliable | transient local | keep last ``EVENTS_DEPTH`` | ``episode/events`` |
| ``CLOCK_QOS`` | reliable | volatile | keep last 1 | ``/clock`` publisher |
| ``DIAGNOSTICS_QOS`` | reliable | transient local | keep last 1 | ``diagnostics`` (input counts) |
| ``REF_QOS`` | reliable | volatile | keep last ``REF_STREAM_DEPTH`` | streamed cycle references |

Reliable + volatile is what lock-step needs (no lost step, no replay of stale steps to a late
joiner). Episode events are transient-local so a node that starts late still learns which
episode is running. ``CLOCK_QOS`` is reliable; rclpy's own ``/clock`` subscriber is
best-effort, which a reliable publisher serves. :func:`deep_qos` gives any of them a deeper
history (depth is not part of QoS compatibility).
"""
from __future__ import annotations

import copy

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["STATE_DEPTH", "COMMAND_DEPTH", "EVENTS_DEPTH", "STATE_QOS", "COMMAND_QOS",
           "EVENTS_QOS", "CLOCK_QOS", "DIAGNOSTICS_QOS", "REF_STREAM_DEPTH", "REF_QOS", "PROFILES",
           "profile", "deep_qos"]

STATE_DEPTH = 10
"""Queue depth of per-step topics: lock-step keeps at most one step in flight, 10 is slack."""
COMMAND_DEPTH = 10
"""Queue depth of the engine command topic (same reasoning as ``STATE_DEPTH``)."""
EVENTS_DEPTH = 20
"""Episode events kept for late joiners (start + end of the last 10 episodes)."""
REF_STREAM_DEPTH = 4096
"""History depth of the streamed cycle references (cycle_player → vehicle_sim): the player runs
up to ``window`` steps ahead, so the queue must hold that many (STATE_QOS keeps only 10)."""

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=STATE_DEPTH,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""Per-step state topics (cycle/speed_ref, vehicle/*)."""

COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=COMMAND_DEPTH,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""The engine power command."""

EVENTS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=EVENTS_DEPTH,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Episode start/end events (latched for late joiners)."""

CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""The ``/clock`` publisher (compatible with rclpy's best-effort time-source subscriber)."""

DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""A node's latest input counts (latched: a late reader gets the current counts of each node)."""
REF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=REF_STREAM_DEPTH,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
"""STATE_QOS (reliable, volatile, keep-last) with :data:`REF_STREAM_DEPTH`; QoS-compatible with
every STATE_QOS endpoint (depth is not part of the compatibility check)."""

PROFILES: dict[str, QoSProfile] = {"state": STATE_QOS, "command": COMMAND_QOS,
                                   "events": EVENTS_QOS, "clock": CLOCK_QOS,
                                   "diagnostics": DIAGNOSTICS_QOS}
"""Profiles by the short name used in :mod:`hev_msgs_py.topics`."""


def profile(name: str) -> QoSProfile:
    """Return the shared profile called ``name`` (one of :data:`PROFILES`).

    Raises:
        KeyError: naming the known profiles.
    """
    try:
        return PROFILES[name]
    except KeyError:
        raise KeyError(f"unknown QoS profile {name!r}; known: {sorted(PROFILES)}") from None


def deep_qos(base: QoSProfile, depth: int = REF_STREAM_DEPTH) -> QoSProfile:
    """A copy of ``base`` with a deeper keep-last history (``base`` itself is never modified).

    The per-step publishers use it: a reliable keep-last writer overwrites samples a slow
    subscriber (bag recorder, test probe) has not acknowledged yet, so depth 10 loses messages
    under load while the lock-step pair itself never lags.
    """
    out = copy.copy(base)
    out.depth = int(depth)
    return out
