"""Bags of a recorder killed with SIGKILL: bounded loss, recovery read, repair, replay."""
from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from std_msgs.msg import String

from hev_msgs_py import bag, qos
from hev_msgs_py.bag_recover import repair_bag, scan_mcap
from hev_msgs_py.errors import BagError
from ros_helpers import ros_domain  # noqa: F401  (fixture)

WAIT_S = 60.0
"""Generous bound on every wait for an event (each takes well under a second on free cores)."""

_WRITER = textwrap.dedent("""
    import os, signal, sys
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    from hev_msgs_py import bag, qos
    w = bag.BagWriter(sys.argv[1])
    w.open()
    w.add_topic("/chatter", "std_msgs/msg/String", qos=[qos.EVENTS_QOS])
    for i in range(int(sys.argv[2])):
        w.write("/chatter", 1_000_000_000 + i * 10_000_000, serialize_message(String(data=f"m{i}")))
        if i % 10 == 9:
            w.flush()
    os.kill(os.getpid(), signal.SIGKILL)                   # no close(): no summary, no metadata
""")


def _killed_bag(path: Path, n: int) -> None:
    proc = subprocess.run([sys.executable, "-c", _WRITER, str(path), str(n)], timeout=WAIT_S,
                          capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    assert not (path / "metadata.yaml").exists()


def test_killed_writer_loses_only_the_unflushed_chunk_and_is_repaired(tmp_path):
    src = tmp_path / "run"
    _killed_bag(src, 35)                                   # flushed after 10, 20, 30 messages
    with pytest.raises(BagError, match="bag repair"):
        list(bag.read_bag(src))
    found = scan_mcap(src)
    assert not found.complete and found.stopped_at
    got = [deserialize_message(m.data, String).data for m in bag.read_bag(src, recover=True)]
    assert got == [f"m{i}" for i in range(30)]
    assert bag.bag_info(src, recover=True).topics["/chatter"].count == 30
    dst, _ = repair_bag(src)
    assert dst == tmp_path / "run.repaired" and (dst / "metadata.yaml").exists()
    with AnyReader([dst]) as reader:                        # the third-party reader accepts it
        texts = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()]
        durability = reader.connections[0].ext.offered_qos_profiles[0].durability.name
    assert texts == got and durability == "TRANSIENT_LOCAL"  # recorded QoS carried over
    with pytest.raises(BagError, match="exists already"):
        repair_bag(src, dst)


def test_repair_cli_and_errors(tmp_path, capsys):
    from hev_ems_agent import cli
    src = tmp_path / "run"
    _killed_bag(src, 12)
    assert cli.main(["bag", "repair", str(src), str(tmp_path / "fixed")]) == 0
    assert "10 messages on 1 topics" in capsys.readouterr().out
    assert bag.bag_info(tmp_path / "fixed").message_count == 10
    assert cli.main(["bag", "repair", str(tmp_path / "absent")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk.mcap").write_bytes(b"not an mcap at all")
    assert cli.main(["bag", "repair", str(tmp_path / "junk")]) == 2
    assert "no readable channel" in capsys.readouterr().err


@pytest.mark.ros
def test_sigkilled_recorder_bag_is_recovered_and_replayed(ros_domain, tmp_path):
    path = tmp_path / "run"
    node = ros_domain.node("talker")
    chatter = node.create_publisher(String, "chatter", qos.STATE_QOS)
    rec = ros_domain.start(["bag_recorder", "--bag-path", str(path), "--topics", "chatter",
                            "--chunk-max-s", "0.5"])
    ros_domain.wait_for_match(chatter, 1, timeout_s=WAIT_S)
    rec.wait_for_output("recording /chatter", timeout_s=WAIT_S)
    sent = [f"m{i}" for i in range(40)]
    for text in sent:
        chatter.publish(String(data=text))
        ros_domain.spin_for(0.01)
    t_last = time.monotonic()

    def on_disk() -> int:                                 # messages readable without a close
        try:
            return len(scan_mcap(path).messages)
        except BagError:
            return 0
    ros_domain.spin_until(lambda: on_disk() == len(sent), WAIT_S, "every message flushed")
    lag_s = time.monotonic() - t_last
    rec.send(signal.SIGKILL)
    rec.wait(timeout_s=WAIT_S)
    print(f"last message on disk {lag_s:.2f} s after it was published (chunk_max_s 0.5)")
    with pytest.raises(BagError):
        bag.bag_info(path)
    got = [deserialize_message(m.data, String).data for m in bag.read_bag(path, recover=True)]
    assert got == sent
    listener = ros_domain.node("listener")
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)   # no drop when slow
    heard = ros_domain.collect(listener, String, "/chatter", deep)
    player = ros_domain.start(["bag_player", "--bag-path", str(path), "--recover", "true",
                               "--wait-subscribers", "1", "--delay-s", "0.3"])
    ros_domain.spin_until(lambda: len(heard) == len(sent) or not player.alive(), WAIT_S,
                          "replayed messages")
    ros_domain.spin_for(1.0)
    assert [m.data for m in heard.msgs] == sent, (len(heard), player.output())
    assert player.wait(timeout_s=WAIT_S) == 0, player.output()
    assert [m.data for m in heard.msgs] == sent
