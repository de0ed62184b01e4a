"""hev_msgs_py.bag: the BagWriter adapter and reader, cross-read with rosbags and mcap_ros2."""
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from std_msgs.msg import String

from hev_msgs_py import bag, conversions as cv, qos
from hev_msgs_py.errors import BagError, BagExistsError, BagFormatError

SPEED_T = "/vehicle/speed"
EVENTS_T = "/episode/events"


def _write_sample(path: Path, n: int = 6) -> list:
    msgs = []
    with bag.BagWriter(path, custom_data={"made_by": "test"}) as writer:
        writer.add_topic(SPEED_T, "geometry_msgs/msg/TwistStamped", qos=[qos.STATE_QOS])
        writer.add_topic(EVENTS_T, "std_msgs/msg/String", qos=[qos.EVENTS_QOS])
        for k in range(n):
            speed = cv.vehicle_state_to_msgs(cv.VehicleState(k, k * 0.5, 2.0 * k, 0.1, 0.6,
                                                             200.0, 1.0))[0]
            writer.write(SPEED_T, 1_000 + k * 500_000_000, serialize_message(speed))
            msgs.append(speed)
        writer.write(EVENTS_T, 1_000 + n * 500_000_000, serialize_message(String(data="end")))
        assert writer.message_count == n + 1
    return msgs


def test_metadata_is_pinned_v9_mcap(tmp_path):
    _write_sample(tmp_path / "b")
    text = (tmp_path / "b" / "metadata.yaml").read_text()
    meta = yaml.safe_load(text)["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == 7 and meta["custom_data"] == {"made_by": "test"}
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"]
              for t in meta["topics_with_message_count"]}
    assert topics[EVENTS_T]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert topics[SPEED_T]["type_description_hash"].startswith("RIHS01_")


def test_read_back_with_rosbags_anyreader(tmp_path):
    sent = _write_sample(tmp_path / "b")
    with AnyReader([tmp_path / "b"]) as reader:
        conns = [c for c in reader.connections if c.topic == SPEED_T]
        got = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(conns)]
    assert [t for t, _ in got] == [1_000 + k * 500_000_000 for k in range(len(sent))]
    assert [m.twist.linear.x for _, m in got] == [m.twist.linear.x for m in sent]
    assert [m.header.frame_id for _, m in got] == [str(k) for k in range(len(sent))]


def test_read_back_with_mcap_and_ros2_decoder(tmp_path):
    sent = _write_sample(tmp_path / "b")
    with open(tmp_path / "b" / "b.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        got = [(ch.topic, m.log_time, dec) for _, ch, m, dec in reader.iter_decoded_messages()]
        assert reader.get_summary().statistics.message_count == len(sent) + 1
    speeds = [d.twist.linear.x for topic, _, d in got if topic == SPEED_T]
    assert speeds == [m.twist.linear.x for m in sent]
    assert got[-1][0] == EVENTS_T and got[-1][2].data == "end"


def test_reader_helper_info_and_raw_bytes(tmp_path):
    sent = _write_sample(tmp_path / "b")
    info = bag.bag_info(tmp_path / "b")
    assert info.message_count == 7 and info.start_ns == 1_000
    assert info.topics[EVENTS_T].qos[0].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert info.topics[SPEED_T].qos[0].depth == qos.STATE_DEPTH
    raw = [m for m in bag.read_bag(tmp_path / "b", topics=[SPEED_T])]
    from geometry_msgs.msg import TwistStamped
    assert [deserialize_message(m.data, TwistStamped) for m in raw] == sent
    assert list(bag.read_bag(tmp_path / "b", topics=["/absent"])) == []


def test_refuses_overwrite_bad_version_and_misuse(tmp_path):
    _write_sample(tmp_path / "b")
    with pytest.raises(BagExistsError, match="never overwritten"):
        bag.BagWriter(tmp_path / "b")
    with pytest.raises(BagFormatError, match="version"):
        bag.BagWriter(tmp_path / "c", version=8)
    with bag.BagWriter(tmp_path / "d") as writer:
        with pytest.raises(BagFormatError, match="add_topic"):
            writer.write("/x", 0, b"")
        writer.add_topic("/x", "std_msgs/msg/String")
        writer.add_topic("/x", "std_msgs/msg/String")          # same type: no-op
        with pytest.raises(BagFormatError, match="cannot add it again"):
            writer.add_topic("/x", "std_msgs/msg/Bool")
        with pytest.raises(BagFormatError, match="typestore"):
            writer.add_topic("/y", "my_msgs/msg/Custom")
        with pytest.raises(BagFormatError, match="t_ns"):
            writer.write("/x", 1.5, b"")
    with pytest.raises(BagError, match="not open"):
        writer.write("/x", 0, b"")
    with pytest.raises(BagError, match="does not exist"):
        bag.bag_info(tmp_path / "nope")


def test_exception_inside_block_still_leaves_a_readable_bag(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with bag.BagWriter(tmp_path / "b") as writer:
            writer.add_topic("/x", "std_msgs/msg/String")
            for i in range(3):
                writer.write("/x", i, serialize_message(String(data=str(i))))
            raise KeyboardInterrupt
    assert [deserialize_message(m.data, String).data for m in bag.read_bag(tmp_path / "b")] == \
        ["0", "1", "2"]


def test_qos_roundtrip():
    for profile in (qos.STATE_QOS, qos.EVENTS_QOS, qos.CLOCK_QOS):
        back = bag.qos_from_rosbags(bag.qos_to_rosbags(profile))
        assert (back.reliability, back.durability, back.depth, back.history) == \
            (profile.reliability, profile.durability, profile.depth, profile.history)
