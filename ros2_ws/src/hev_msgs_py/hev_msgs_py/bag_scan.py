"""Scan an unfinished MCAP bag file (a recorder killed with SIGKILL) for its intact records.

Reads the file as a raw record stream (schemas, channels, then the messages of every complete
chunk) up to the first truncated or damaged record; see :mod:`hev_msgs_py.bag_recover` for the
repair and what a kill loses. Imports no other module of this package (``bag`` uses it).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from .errors import BagError

__all__ = ["RawMessage", "RecoveredBag", "mcap_file", "scan_mcap"]


class RawMessage(NamedTuple):
    """One readable message (the fields of :class:`hev_msgs_py.bag.BagMessage`)."""

    topic: str
    msgtype: str
    t_ns: int
    data: bytes


MAX_RECORD_BYTES = 2 ** 30
"""Largest MCAP record read while scanning (a damaged length field must not allocate GiBs)."""


@dataclass
class RecoveredBag:
    """What :func:`scan_mcap` could read from a (possibly unfinished) MCAP file."""

    path: Path
    """The .mcap file scanned."""
    topics: dict[str, tuple[str, list]] = field(default_factory=dict)
    """``{topic: (msgtype, [offered rosbags Qos, …])}`` of every channel seen."""
    messages: list[RawMessage] = field(default_factory=list)
    """Readable messages, in log-time order."""
    complete: bool = False
    """True when the file ended with a valid footer (nothing was lost)."""
    stopped_at: str = ""
    """Why the scan stopped early (empty when complete)."""


def mcap_file(path: str | Path) -> Path:
    """The .mcap file of a bag directory (or ``path`` itself if it is a file)."""
    path = Path(path)
    if path.is_file():
        return path
    if not path.is_dir():
        raise BagError(f"bag {path} does not exist; check the path")
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"bag {path} has no .mcap file; nothing to recover")
    if len(files) > 1:
        raise BagError(f"bag {path} has {len(files)} .mcap files; give one of them")
    return files[0]


def _qos(metadata: dict) -> list:
    from rosbags.rosbag2.metadata import parse_qos
    text = metadata.get("offered_qos_profiles", "")
    try:
        return list(parse_qos(text)) if text else []
    except Exception:  # noqa: BLE001 — damaged QoS text: republish with the defaults
        return []


def scan_mcap(path: str | Path) -> RecoveredBag:
    """Read every intact record of the bag's MCAP file (see the module docstring)."""
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader
    f = mcap_file(path)
    out = RecoveredBag(f)
    schemas: dict[int, str] = {}
    channels: dict[int, str] = {}
    with open(f, "rb") as fh:
        reader = StreamReader(fh, record_size_limit=MAX_RECORD_BYTES)
        try:
            for rec in reader.records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                    if rec.topic not in out.topics:
                        out.topics[rec.topic] = (schemas.get(rec.schema_id, ""), _qos(rec.metadata))
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    topic = channels[rec.channel_id]
                    out.messages.append(RawMessage(topic, out.topics[topic][0], int(rec.log_time),
                                                   bytes(rec.data)))
                elif isinstance(rec, Footer):
                    out.complete = True
        except Exception as exc:  # noqa: BLE001 — the first damaged record ends the scan
            out.stopped_at = f"{type(exc).__name__}: {exc}"[:200]
    out.messages.sort(key=lambda m: m.t_ns)
    return out
