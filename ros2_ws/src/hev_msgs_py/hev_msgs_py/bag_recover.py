"""Recover the readable messages of an unfinished bag (a recorder killed with SIGKILL).

A rosbag2 MCAP bag gets its summary, index and ``metadata.yaml`` only when the writer closes;
a killed recorder leaves a ``.mcap`` that rosbags, ``ros2 bag`` and :func:`hev_msgs_py.bag.read_bag`
refuse. Its complete chunks are still there: :func:`scan_mcap` reads the file as a raw record
stream (schemas, channels, then the messages of every complete chunk) up to the first truncated
or damaged record, and :func:`repair_bag` rewrites what it found into a new, valid bag (MCAP with
summary, ``metadata.yaml``, each topic's recorded QoS), leaving the damaged bag untouched.

How much a kill loses: the recorder closes (and flushes) its pending chunk every
``chunk_max_s`` seconds (:class:`hev_msgs_py.nodes.bag_recorder.RecorderConfig`, 1 s by default)
and whenever it reaches 1 MiB, so a SIGKILL loses at most the last ``chunk_max_s`` seconds.

Command line: ``hev-ems bag repair BAG [OUT]`` or ``python -m hev_msgs_py.bag_recover BAG [OUT]``
(``OUT`` defaults to ``BAG.repaired``); ``bag_player --recover true`` plays such a bag directly.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path

from .bag import BagMessage, BagWriter, qos_from_rosbags
from .errors import BagError

__all__ = ["RecoveredBag", "mcap_file", "scan_mcap", "repair_bag", "main"]

MAX_RECORD_BYTES = 2 ** 30
"""Largest MCAP record read while scanning (a damaged length field must not allocate GiBs)."""


@dataclass
class RecoveredBag:
    """What :func:`scan_mcap` could read from a (possibly unfinished) MCAP file."""

    path: Path
    """The .mcap file scanned."""
    topics: dict[str, tuple[str, list]] = field(default_factory=dict)
    """``{topic: (msgtype, [offered rclpy QoSProfile, …])}`` of every channel seen."""
    messages: list[BagMessage] = field(default_factory=list)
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
        return [qos_from_rosbags(q) for q in parse_qos(text)] if text else []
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
                    out.messages.append(BagMessage(topic, out.topics[topic][0], int(rec.log_time),
                                                   bytes(rec.data)))
                elif isinstance(rec, Footer):
                    out.complete = True
        except Exception as exc:  # noqa: BLE001 — the first damaged record ends the scan
            out.stopped_at = f"{type(exc).__name__}: {exc}"[:200]
    out.messages.sort(key=lambda m: m.t_ns)
    return out


def repair_bag(src: str | Path, dst: str | Path | None = None) -> tuple[Path, RecoveredBag]:
    """Write the readable messages of bag ``src`` into a new valid bag ``dst``.

    Args:
        src: the damaged bag (directory or .mcap file); it is not modified.
        dst: the new bag directory (must not exist); default ``<src>.repaired``.

    Returns:
        (the new bag's path, the scan result).

    Raises:
        BagError: ``src`` has no readable .mcap, or ``dst`` exists.
    """
    src = Path(src)
    dst = Path(dst) if dst else src.with_name(src.name + ".repaired")
    found = scan_mcap(src)
    if not found.topics:
        raise BagError(f"bag {src}: no readable channel in {found.path.name} "
                       f"({found.stopped_at or 'empty'}); nothing to recover")
    with BagWriter(dst, custom_data={"repaired_from": str(src),
                                     "repair_note": found.stopped_at or "complete"}) as w:
        for topic, (msgtype, qos) in found.topics.items():
            w.add_topic(topic, msgtype, qos=qos)
        for m in found.messages:
            w.write(m.topic, m.t_ns, m.data)
    return dst, found


def main(argv: list[str] | None = None) -> int:
    """``python -m hev_msgs_py.bag_recover BAG [OUT]``: repair, print a summary; 2 on errors."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not 1 <= len(argv) <= 2 or argv[0].startswith("-"):
        print("usage: bag_recover BAG [OUT]  (OUT defaults to BAG.repaired)", file=sys.stderr)
        return 2
    try:
        dst, found = repair_bag(argv[0], argv[1] if len(argv) > 1 else None)
    except BagError as exc:
        print(f"bag repair: error: {exc}", file=sys.stderr)
        return 2
    span = ((found.messages[-1].t_ns - found.messages[0].t_ns) / 1e9) if found.messages else 0.0
    print(f"bag repair: {len(found.messages)} messages on {len(found.topics)} topics "
          f"({span:.1f} s) written to {dst}"
          + ("" if found.complete else f"; the source ended early ({found.stopped_at})"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
