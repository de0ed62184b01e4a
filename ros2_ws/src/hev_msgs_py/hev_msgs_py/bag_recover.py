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
from pathlib import Path

from .bag import BagWriter, qos_from_rosbags
from .bag_scan import RecoveredBag, mcap_file, scan_mcap
from .errors import BagError

__all__ = ["RecoveredBag", "mcap_file", "scan_mcap", "repair_bag", "main"]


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
            w.add_topic(topic, msgtype, qos=[qos_from_rosbags(q) for q in qos])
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
