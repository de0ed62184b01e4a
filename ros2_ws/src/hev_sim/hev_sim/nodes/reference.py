"""Cycle references a player streams: a named cycle, a CSV file or the speed topic of an MCAP bag.

Beside :mod:`hev_sim.nodes.core`, rclpy-free: the bag is
read with rosbags. :func:`load_reference` is what ``cycle_player`` calls for its ``cycle`` param.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hev_sim.cycles.cycle import CycleError, cycle_from_samples, printable_text
from hev_sim.cycles.files import check_readable
from hev_sim.cycles.library import get_cycle
from hev_sim.errors import HevSimError

class ReferenceLoadError(HevSimError):
    """The requested reference (cycle name, CSV or bag) cannot be loaded; the message says why."""


@dataclass(frozen=True, eq=False)
class Reference:
    """What a player streams: per-step speed and acceleration (the :class:`Cycle` convention)."""

    name: str
    """Cycle name (or ``bag:<file>`` for a bag)."""
    dt_s: float
    """Step length, s."""
    speed_mps: np.ndarray
    """(N,) speed of step k (Cycle.speed_mps), m/s."""
    accel_mps2: np.ndarray
    """(N,) acceleration of step k (Cycle.accel_mps2), m/s²."""

    @property
    def n_steps(self) -> int:
        """Number of steps N."""
        return int(self.speed_mps.size)

    @classmethod
    def from_cycle(cls, cycle) -> "Reference":
        """The reference of a :class:`hev_sim.cycles.cycle.Cycle`."""
        return cls(cycle.name, float(cycle.dt_s), np.asarray(cycle.speed_mps),
                   np.asarray(cycle.accel_mps2))


def load_reference(source: str, bag_topic: str = "cycle/speed_ref",
                   bag_accel_topic: str = "cycle/accel_ref") -> Reference:
    """Load the reference a player streams.

    Args:
        source: a built-in cycle name (case-insensitive), a cycle file of any form
            :func:`hev_sim.cycles.library.load_cycle` reads (``.csv``, ``.mat``, … with ``?options``),
            or an MCAP bag (``.mcap`` file or rosbag2 folder) holding ``bag_topic``.
        bag_topic: TwistStamped topic whose ``twist.linear.x`` (m/s) is the speed, for bags.
        bag_accel_topic: AccelStamped topic with the per-step acceleration; when the bag lacks
            it (or it is empty) the speed samples are taken as the trace and differentiated.

    Raises:
        ReferenceLoadError: unknown name, unreadable file, or a bag without the topic.
    """
    path = Path(source)
    try:
        if path.suffix.lower() == ".mcap" or (path / "metadata.yaml").exists():
            check_readable(path)                        # a FIFO would block the node for ever
            return _reference_from_bag(path, bag_topic, bag_accel_topic)
        return Reference.from_cycle(get_cycle(source))  # a name or any cycle file
    except CycleError as exc:
        raise ReferenceLoadError(f"cycle '{source}': {exc}") from None


def _read_topic(reader, topic: str) -> tuple[list[float], list[float]]:
    """(stamps s, x values) of a Twist/AccelStamped topic (matched by suffix, so namespaced)."""
    want = topic.strip("/")
    conns = [c for c in reader.connections if c.topic.strip("/").endswith(want)]
    stamps, values = [], []
    for conn, _t_ns, raw in reader.messages(connections=conns[:1]):
        msg = reader.deserialize(raw, conn.msgtype)
        vec = msg.twist.linear if hasattr(msg, "twist") else msg.accel.linear
        stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        values.append(float(vec.x))
    return stamps, values


def _reference_from_bag(path: Path, topic: str, accel_topic: str) -> Reference:
    """Rebuild a reference from a bag's speed (and, if present, acceleration) topic."""
    from rosbags.highlevel import AnyReader
    try:
        with AnyReader([path]) as reader:
            stamps, speeds = _read_topic(reader, topic)
            _, accels = _read_topic(reader, accel_topic) if accel_topic else ([], [])
            topics = sorted({c.topic for c in reader.connections})
    except Exception as exc:  # rosbags raises several unrelated types for unreadable bags
        raise ReferenceLoadError(f"bag {path} cannot be read: {exc}; give an MCAP file or a "
                                 f"rosbag2 folder with metadata.yaml") from None
    if len(speeds) < 2:
        raise ReferenceLoadError(f"bag {path}: topic '{topic}' has {len(speeds)} samples "
                                 f"(need ≥ 2); topics in the bag: {topics}")
    dt_s = round(float(np.median(np.diff(stamps))), 6) or 1.0
    name = printable_text(f"bag:{path.name}")
    if len(accels) == len(speeds):
        return Reference(name, dt_s, np.asarray(speeds), np.asarray(accels))
    t_s = np.asarray(stamps) - stamps[0]
    cyc = cycle_from_samples(name, t_s, np.asarray(speeds), dt_s=dt_s,
                             source=f"bag {path} topic {topic}")
    return Reference.from_cycle(cyc)
