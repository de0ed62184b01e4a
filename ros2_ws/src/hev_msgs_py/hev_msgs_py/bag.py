"""rosbag2 bags in MCAP storage: a small Writer-like adapter over rosbags, and a reader helper.

The format is pinned: rosbag2 metadata version :data:`BAG_VERSION` (what Jazzy's ``ros2 bag``
writes), storage ``mcap``, serialization ``cdr``, message definitions from the Jazzy typestore,
offered QoS profiles recorded per topic. Timestamps are int nanoseconds (``*_ns``). Errors are
:class:`~hev_msgs_py.errors.BagError` subclasses naming the path. Example::

    with BagWriter("bags/run1") as bag:                         # refuses to overwrite
        bag.add_topic("/vehicle/speed", "geometry_msgs/msg/TwistStamped", qos=[STATE_QOS])
        bag.write("/vehicle/speed", t_ns, serialize_message(msg))
    for m in read_bag("bags/run1"):
        print(m.topic, m.t_ns, len(m.data))

A bag left unfinished by a killed writer (no ``metadata.yaml``, no MCAP summary) is read with
``recover=True`` (:mod:`hev_msgs_py.bag_scan` reads its complete chunks); :meth:`BagWriter.flush`
bounds what such a kill loses. This module imports rclpy's QoS classes only (for the
conversions), no ROS context.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping, Sequence

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

from .errors import BagError, BagExistsError, BagFormatError

__all__ = ["BAG_VERSION", "STORAGE", "SERIALIZATION", "BagWriter", "BagMessage", "BagTopic",
           "BagInfo", "bag_info", "read_bag", "qos_to_rosbags", "qos_from_rosbags"]

BAG_VERSION = 9
"""rosbag2 metadata version written (Jazzy's; Humble reads only ≤ 8)."""
STORAGE = "mcap"
"""Storage plug-in written."""
SERIALIZATION = "cdr"
"""Serialization format of every message."""
_NS = 1_000_000_000
UNKNOWN_HISTORY_DEPTH = 1000
"""Keep-last depth replayed for a topic whose recorded history is 'unknown' (what a live
publisher's info reports, with depth 0): deep enough that a reliable burst is not overwritten."""


@lru_cache(maxsize=1)
def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def _qos_time(d: Duration) -> QosTime:
    sec, nsec = divmod(int(d.nanoseconds), _NS)
    return QosTime(sec=sec, nsec=nsec)


def qos_to_rosbags(profile: QoSProfile) -> Qos:
    """rclpy QoSProfile → the rosbags record written into metadata.yaml and the MCAP channel."""
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def qos_from_rosbags(qos: Qos) -> QoSProfile:
    """The rosbags QoS record of a recorded topic → an rclpy QoSProfile to republish with."""
    def dur(t: QosTime) -> Duration:
        return Duration(nanoseconds=t.sec * _NS + t.nsec)

    def known(policy, value, default):
        out = policy(value)          # a live publisher's profile reports history 'unknown'
        return default if out.name == "UNKNOWN" else out
    history = known(HistoryPolicy, qos.history.value, HistoryPolicy.KEEP_LAST)
    depth = max(int(qos.depth), 1) if history == HistoryPolicy(qos.history.value) \
        else UNKNOWN_HISTORY_DEPTH
    return QoSProfile(history=history, depth=depth,
                      reliability=known(ReliabilityPolicy, qos.reliability.value,
                                        ReliabilityPolicy.SYSTEM_DEFAULT),
                      durability=known(DurabilityPolicy, qos.durability.value,
                                       DurabilityPolicy.SYSTEM_DEFAULT),
                      deadline=dur(qos.deadline), lifespan=dur(qos.lifespan),
                      liveliness=known(LivelinessPolicy, qos.liveliness.value,
                                       LivelinessPolicy.SYSTEM_DEFAULT),
                      liveliness_lease_duration=dur(qos.liveliness_lease_duration),
                      avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


class BagWriter:
    """Write a rosbag2 bag (MCAP, metadata v9) from pre-serialized CDR messages.

    A context manager: the bag is opened on entry and always closed on exit — also when the
    block raises (KeyboardInterrupt included), so whatever was written stays readable.
    """

    def __init__(self, path: str | Path, *, version: int = BAG_VERSION,
                 custom_data: Mapping[str, str] | None = None) -> None:
        """Prepare a new bag at ``path`` (a directory that must not exist yet).

        Args:
            path: bag directory to create.
            version: rosbag2 metadata version; only :data:`BAG_VERSION` is supported.
            custom_data: string key/values stored in metadata.yaml (e.g. the command line).

        Raises:
            BagExistsError: ``path`` exists (bags are never overwritten).
            BagFormatError: unsupported ``version`` or non-string custom data.
        """
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.path = Path(path)
        if version != BAG_VERSION:
            raise BagFormatError(f"bag {self.path}: version={version!r} is not supported; "
                                 f"this project writes rosbag2 metadata version {BAG_VERSION}")
        if self.path.exists():
            raise BagExistsError(f"bag {self.path} exists already; choose a new path or remove "
                                 "the old bag (bags are never overwritten)")
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for key, value in (custom_data or {}).items():
            if not isinstance(value, str):
                raise BagFormatError(f"bag {self.path}: custom_data[{key!r}] must be a string")
            self._writer.set_custom_data(key, value)
        self._connections: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self.message_count = 0
        """Messages written so far."""
        self._state = "new"

    def __enter__(self) -> "BagWriter":
        self.open()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def open(self) -> None:
        """Create the bag directory and the MCAP file."""
        if self._state != "new":
            raise BagError(f"bag {self.path} was opened already")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer.open()
        self._state = "open"

    @property
    def topics(self) -> dict[str, str]:
        """``{topic: msgtype}`` of the topics added so far."""
        return dict(self._types)

    def add_topic(self, topic: str, msgtype: str, *, qos: Sequence[QoSProfile] = ()) -> None:
        """Register ``topic`` with ROS type ``msgtype`` (``pkg/msg/Type``) and its offered QoS.

        Adding the same topic again with the same type is a no-op.

        Raises:
            BagFormatError: a different type for a known topic, or a type the Jazzy typestore
                does not know.
        """
        self._check_open()
        if topic in self._types:
            if self._types[topic] != msgtype:
                raise BagFormatError(f"bag {self.path}: topic {topic} is {self._types[topic]}, "
                                     f"cannot add it again as {msgtype}")
            return
        if msgtype not in _typestore().fielddefs:
            raise BagFormatError(f"bag {self.path}: message type {msgtype!r} of {topic} is not "
                                 "in the ROS 2 Jazzy typestore; use a common_interfaces type")
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=_typestore(), serialization_format=SERIALIZATION,
            offered_qos_profiles=[qos_to_rosbags(q) for q in qos])
        self._types[topic] = msgtype

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Append one CDR-serialized message received at ``t_ns`` (int nanoseconds)."""
        self._check_open()
        try:
            conn = self._connections[topic]
        except KeyError:
            raise BagFormatError(f"bag {self.path}: topic {topic} was not added; call "
                                 "add_topic first") from None
        if not isinstance(t_ns, int) or t_ns < 0:
            raise BagFormatError(f"bag {self.path}: t_ns={t_ns!r} must be an int ≥ 0 (ns)")
        self._writer.write(conn, t_ns, data)
        self.message_count += 1

    def flush(self) -> bool:
        """Close the pending MCAP chunk and hand it to the OS now; returns whether there was one.

        rosbags closes a chunk only when it reaches 1 MiB, and a process killed before
        :meth:`close` loses the pending chunk; calling this every few seconds bounds that loss
        (the bag stays a valid MCAP stream; each chunk costs ~100 bytes of index). Uses the
        storage object of the pinned rosbags 0.11.9 writer; a no-op returning False where that
        has no pending-chunk interface.
        """
        self._check_open()
        storage = getattr(self._writer, "storage", None)
        chunk = getattr(storage, "chunk", None)
        if chunk is None or not hasattr(storage, "close_chunk") or not getattr(chunk, "msgs", None):
            return False
        storage.close_chunk()
        storage.bio.flush()
        return True

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml; safe to call twice."""
        if self._state != "open":
            return
        self._state = "closed"
        try:
            self._writer.close()
        except Exception as exc:  # noqa: BLE001 — re-raised as the project's error type
            raise BagError(f"bag {self.path}: closing failed: {exc}") from exc

    def _check_open(self) -> None:
        if self._state != "open":
            raise BagError(f"bag {self.path} is not open ({self._state}); use it as a context "
                           "manager or call open()")


@dataclass(frozen=True)
class BagMessage:
    """One recorded message."""

    topic: str
    """Topic name as recorded."""
    msgtype: str
    """ROS type, ``pkg/msg/Type``."""
    t_ns: int
    """Record (receive) time [ns]."""
    data: bytes
    """CDR bytes, publishable as they are."""


@dataclass(frozen=True)
class BagTopic:
    """One recorded topic."""

    name: str
    """Topic name."""
    msgtype: str
    """ROS type."""
    count: int
    """Number of messages."""
    qos: tuple[QoSProfile, ...]
    """Offered QoS profiles recorded for it."""


@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag."""

    topics: dict[str, BagTopic]
    """Recorded topics by name."""
    start_ns: int
    """Time of the first message [ns]."""
    end_ns: int
    """Time of the last message [ns]."""
    message_count: int
    """Number of messages."""


def _open_reader(path: str | Path) -> Any:
    from rosbags.highlevel import AnyReader
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} does not exist; check the path")
    try:
        reader = AnyReader([path], default_typestore=_typestore())
        reader.open()
    except Exception as exc:  # noqa: BLE001 — rosbags raises several unrelated types
        raise BagError(f"bag {path} cannot be read: {exc}; if a recorder was killed while "
                       f"writing it, read it with recover=True or repair it (hev-ems bag repair "
                       f"{path})") from exc
    return reader


def _recovered(path: str | Path, error: BagError):
    from .bag_scan import scan_mcap
    try:
        found = scan_mcap(path)
    except BagError:
        raise error from None
    if not found.messages:           # junk or an empty file: nothing recovered is an error
        raise BagError(f"bag {path} cannot be read and recovery found no complete message in "
                       f"it ({found.stopped_at or 'empty'}); nothing to recover") from None
    return found


def bag_info(path: str | Path, *, recover: bool = False) -> BagInfo:
    """Topics, counts, QoS and time span of the bag at ``path``.

    ``recover=True``: a bag that cannot be opened normally (a killed recorder's) is described by
    its readable messages (:func:`hev_msgs_py.bag_scan.scan_mcap`).
    """
    try:
        reader = _open_reader(path)
    except BagError as exc:
        if not recover:
            raise
        found = _recovered(path, exc)
        counts: dict[str, int] = {}
        for m in found.messages:
            counts[m.topic] = counts.get(m.topic, 0) + 1
        topics = {t: BagTopic(t, mt, counts.get(t, 0), tuple(qos_from_rosbags(x) for x in q))
                  for t, (mt, q) in found.topics.items()}
        times = [m.t_ns for m in found.messages] or [0]
        return BagInfo(topics, min(times), max(times), len(found.messages))
    try:
        topics: dict[str, BagTopic] = {}
        for conn in reader.connections:
            profiles = tuple(qos_from_rosbags(q) for q in getattr(conn.ext, "offered_qos_profiles",
                                                                  ()) or ())
            prev = topics.get(conn.topic)
            count = conn.msgcount + (prev.count if prev else 0)
            topics[conn.topic] = BagTopic(conn.topic, conn.msgtype, count, profiles)
        return BagInfo(topics, reader.start_time, reader.end_time,
                       sum(t.count for t in topics.values()))
    finally:
        reader.close()


def read_bag(path: str | Path, topics: Iterable[str] | None = None, *,
             recover: bool = False) -> Iterator[BagMessage]:
    """Yield the messages of a bag in time order (optionally only ``topics``).

    ``recover=True``: a bag that cannot be opened normally yields its readable messages.
    """
    try:
        reader = _open_reader(path)
    except BagError as exc:
        if not recover:
            raise
        wanted = set(topics) if topics is not None else None
        for m in _recovered(path, exc).messages:
            if wanted is None or m.topic in wanted:
                yield BagMessage(*m)
        return
    try:
        wanted = set(topics) if topics is not None else None
        conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
        if wanted is not None and not conns:
            return
        for conn, t_ns, data in reader.messages(connections=conns):
            yield BagMessage(conn.topic, conn.msgtype, int(t_ns), bytes(data))
    finally:
        reader.close()
