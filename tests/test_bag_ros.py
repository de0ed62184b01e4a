"""bag_recorder / bag_player nodes across processes: clean close on signals, faithful replay."""
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import TwistStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from hev_msgs_py import bag, conversions as cv, qos
from ros_helpers import ros_domain  # noqa: F401  (fixture)

CONFIG = Path(__file__).resolve().parents[1] / "ros2_ws" / "src" / "hev_msgs_py" / "config"
TIMING_MEDIAN_S = 0.025
"""Bound on the median replay timing error. The design goal is ±5 ms per message (docs/architecture.md,
"Measurements behind the code"); a test on shared cores cannot hold a scheduler to that, so it
asserts what a correct player always achieves."""
TIMING_EARLY_S = 0.05
"""Bound on how early any message may arrive against the median offset. Load only ever delays a
message (a stalled player or reader), so lateness has no hard bound here; arriving early is a
player bug and shows whatever the load."""
RATE_RTOL = 0.2
"""Bound on the replayed time scale against 1/rate, estimated robustly (Theil-Sen: the median of
the pairwise slopes ignores a minority of stalled messages); a player ignoring the rate is off by
150 % at rate 2.5."""
ACK_TIMEOUT_S = 30.0
"""Bound for the recorder's reader to acknowledge every message (reliable QoS)."""


@pytest.mark.parametrize("script,bad_flag", [("bag_recorder", "--queue-depth=0"),
                                             ("bag_player", "--rate=5000")])
def test_help_and_flag_errors_work_without_ros(script, bad_flag, tmp_path):
    exe = Path(sys.executable).parent / script
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    out = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert "--bag-path" in out.stdout
    out = subprocess.run([str(exe), bad_flag], capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 2 and "is outside" in out.stderr


@pytest.mark.ros
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_recorder_closes_readable_bag_on_signal(ros_domain, tmp_path, sig):
    path = tmp_path / "run"
    node = ros_domain.node("talker")
    events = node.create_publisher(String, "episode/events", qos.EVENTS_QOS)
    events.publish(String(data="start"))            # before the recorder: latched, still recorded
    if sig == signal.SIGINT:       # console script + flags
        rec = ros_domain.start(["bag_recorder", "--bag-path", str(path),
                                "--topics", "chatter,episode/events"])
    else:                          # python -m + the package's YAML file + -p overrides
        rec = ros_domain.start(["-m", "hev_msgs_py.nodes.bag_recorder", "--ros-args",
                                "--params-file", str(CONFIG / "bag_recorder.yaml"),
                                "-p", f"bag_path:={path}",
                                "-p", "topics:=[chatter, episode/events]"])
    chatter = node.create_publisher(String, "chatter", qos.STATE_QOS)
    ros_domain.wait_for_match(chatter, 1, timeout_s=15)
    ros_domain.wait_for_match(events, 1, timeout_s=15)
    sent = [f"m{i}" for i in range(30)]
    for text in sent:
        chatter.publish(String(data=text))
        ros_domain.spin_for(0.005)
    rec.wait_for_output("recording /episode/events", timeout_s=60)
    from rclpy.duration import Duration
    for pub in (chatter, events):                   # the event: every message acknowledged
        assert pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
    from hev_msgs_py.bag_scan import scan_mcap      # ... then written: its chunks are flushed
    ros_domain.spin_until(lambda: len(scan_mcap(path / "run.mcap").messages) >= 31,
                          ACK_TIMEOUT_S, "31 messages in the recorder's flushed chunks")
    rec.send(sig)
    assert rec.wait(timeout_s=10) == 0, rec.output()
    assert "bag closed: 31 messages" in rec.output()
    with AnyReader([path]) as reader:
        got = [(c.topic, reader.deserialize(raw, c.msgtype).data)
               for c, _, raw in reader.messages()]
        qos_events = [c.ext.offered_qos_profiles for c in reader.connections
                      if c.topic == "/episode/events"][0]
    assert [d for t, d in got if t == "/chatter"] == sent
    assert ("/episode/events", "start") in got
    assert qos_events[0].durability.name == "TRANSIENT_LOCAL"
    with open(path / "run.mcap", "rb") as fh:
        decoded = [d.data for _, ch, _, d in make_reader(
            fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
            if ch.topic == "/chatter"]
    assert decoded == sent
    if sig == signal.SIGINT:       # a second run on the same path must not touch the bag
        again = ros_domain.start(["bag_recorder", "--bag-path", str(path)])
        assert again.wait(timeout_s=20) == 2 and "exists already" in again.output()
        assert bag.bag_info(path).message_count == 31


def _make_bag(path: Path, n: int = 25, seed: int = 5) -> list[int]:
    rng = np.random.default_rng(seed)
    t_ns = (1_000_000_000 + np.cumsum(rng.integers(20, 60, n)) * 1_000_000).tolist()
    with bag.BagWriter(path) as writer:
        writer.add_topic("/vehicle/speed", "geometry_msgs/msg/TwistStamped", qos=[qos.STATE_QOS])
        writer.add_topic("/episode/events", "std_msgs/msg/String", qos=[qos.EVENTS_QOS])
        writer.write("/episode/events", t_ns[0] - 1, serialize_message(String(data="start")))
        for k, t in enumerate(t_ns):
            state = cv.VehicleState(k, t / 1e9, float(k), 0.0, 0.6, 200.0, 0.0)
            writer.write("/vehicle/speed", t, serialize_message(cv.vehicle_state_to_msgs(state)[0]))
    return [t_ns[0] - 1, *t_ns]


class FakeMonotonic:
    """``time.monotonic_ns`` for :meth:`BagPlayer.play`: every read advances it by 1 µs, a
    sleep (the player's ``spin_once_safe`` wait) by the timeout asked. The player's busy-wait
    ends at the first read at or past a message's due time, so a publish lands in
    [due, due + 2 µs] when the player schedules right (two reads when it was already due)."""

    TICK_NS = 1000

    def __init__(self, start_ns: int) -> None:
        self.now, self.last = start_ns, start_ns

    def monotonic_ns(self) -> int:
        self.last, self.now = self.now, self.now + self.TICK_NS
        return self.last

    def sleep(self, _executor, _context, timeout_s: float, _stop=None) -> bool:
        self.now += round(timeout_s * 1e9)
        return True


@pytest.mark.parametrize("rate", [1.0, 2.5])
def test_player_schedules_every_publish_at_t0_plus_recorded_offset_over_rate(
        tmp_path, monkeypatch, rate):
    """The schedule itself, without DDS: message k is published at t0 + (t_k − t_0) / rate (to
    two reads of the fake clock, 2 µs), with t0 read after the first publish, whose one-off set-up (7 ms
    here) must not shift the rest."""
    from types import SimpleNamespace
    from hev_msgs_py.nodes import bag_player as bp
    setup_ns, times = 7_000_000, _make_bag(tmp_path / "b")
    clock = FakeMonotonic(start_ns=5 * 10**12)
    monkeypatch.setattr(bp, "time", SimpleNamespace(monotonic_ns=clock.monotonic_ns))
    monkeypatch.setattr(bp, "spin_once_safe", clock.sleep)
    published = []

    def publish(msg) -> bool:
        published.append((clock.last, clock.now, msg.t_ns))
        if len(published) == 1:
            clock.now += setup_ns
        return True
    player = SimpleNamespace(cfg=SimpleNamespace(bag_path=str(tmp_path / "b"), rate=rate,
                                                 recover=False),
                             _pubs={"/vehicle/speed": None, "/episode/events": None},
                             context=None, should_stop=lambda: False, _publish_safe=publish)
    bp.BagPlayer.play(player, None)
    assert [t for *_, t in published] == times             # every message, in record order
    t0 = published[0][1] + setup_ns                        # the first read after that publish
    late_ns = [last - (t0 + int((t - times[0]) / rate)) for last, _, t in published[1:]]
    assert all(0 <= d <= 2 * FakeMonotonic.TICK_NS for d in late_ns), late_ns


@pytest.mark.ros
@pytest.mark.parametrize("rate", [1.0, 2.5])
def test_player_replays_sequence_timing_clock_in_namespace(ros_domain, tmp_path, rate):
    times = _make_bag(tmp_path / "b")
    recorded = [m.data for m in bag.read_bag(tmp_path / "b", topics=["/vehicle/speed"])]
    node = ros_domain.node("listener")
    speeds = ros_domain.collect(node, TwistStamped, "/car2/vehicle/speed", qos.STATE_QOS, raw=True)
    remap = rate != 1.0                    # second case: also rename one topic
    events_topic = "/all_events" if remap else "/car2/episode/events"
    events = ros_domain.collect(node, String, events_topic, qos.EVENTS_QOS)
    clock = ros_domain.collect(node, Clock, "/clock", qos.CLOCK_QOS)
    player = ros_domain.start(["bag_player", "--bag-path", str(tmp_path / "b"), "--rate", str(rate),
                               "--clock", "true", "--wait-subscribers", "1", "--delay-s", "0.5",
                               *(["--remap", "/episode/events:=/all_events"] if remap else []),
                               "--ros-args", "-r", "__ns:=/car2"])
    ros_domain.spin_until(lambda: len(speeds) == len(recorded), timeout_s=20,
                          what=f"{len(recorded)} replayed speeds")
    ros_domain.spin_for(0.2)
    assert player.stop() == 0, player.output()
    assert speeds.msgs == recorded                         # same bytes, same order, nothing extra
    assert [m.data for m in events.msgs] == ["start"]
    clock_ns = [c.clock.sec * 10**9 + c.clock.nanosec for c in clock.msgs]
    # /clock is keep-last 1: a burst may collapse to its latest value, never reorder or invent
    assert clock_ns[-1] == times[-1] and set(clock_ns) <= set(times)
    assert clock_ns == sorted(clock_ns) and len(clock_ns) >= len(times) // 2
    # timing smoke test (the schedule is exact in the test above): DDS receive times against the
    # recorded times / rate, up to one constant latency, on a loaded machine
    offset_s = (np.array(speeds.received_ns) - np.array(times[1:]) / rate) / 1e9
    err = offset_s - np.median(offset_s)
    assert np.median(np.abs(err)) <= TIMING_MEDIAN_S, f"median replay timing error {err}"
    assert err.min() >= -TIMING_EARLY_S, f"a message arrived {-err.min() * 1e3:.1f} ms early"
    rec_s, got_s = np.array(times[1:]) / 1e9, np.array(speeds.received_ns) / 1e9
    i, j = np.triu_indices(len(rec_s), k=1)
    scale = float(np.median((got_s[j] - got_s[i]) / (rec_s[j] - rec_s[i])))
    assert scale == pytest.approx(1.0 / rate, rel=RATE_RTOL), f"replay time scale {scale}"


@pytest.mark.ros
def test_player_stops_cleanly_mid_play_and_rejects_a_missing_bag(ros_domain, tmp_path):
    _make_bag(tmp_path / "b")
    node = ros_domain.node("listener")
    speeds = ros_domain.collect(node, TwistStamped, "vehicle/speed", qos.STATE_QOS)
    player = ros_domain.start(["bag_player", "--bag-path", str(tmp_path / "b"),
                               "--rate", "0.01"])   # ~100 s of playback
    ros_domain.spin_until(lambda: len(speeds) >= 1, timeout_s=20, what="the first message")
    player.send(signal.SIGINT)
    assert player.wait(timeout_s=10) == 0, player.output()
    assert len(speeds) < 5
    missing = ros_domain.start(["bag_player", "--bag-path", str(tmp_path / "absent")])
    assert missing.wait(timeout_s=20) == 2
    assert "absent does not exist" in missing.output()


@pytest.mark.parametrize("name", ["bag_recorder", "bag_player"])
def test_config_yaml_matches_node_config(name):
    import yaml
    from hev_msgs_py import params as hp
    from hev_msgs_py.nodes import bag_player, bag_recorder
    module = {"bag_recorder": bag_recorder, "bag_player": bag_player}[name]
    values = yaml.safe_load((CONFIG / f"{name}.yaml").read_text())[name]["ros__parameters"]
    specs = {s.name: s for s in module.SPECS}
    assert set(values) <= set(specs), set(values) - set(specs)
    for key, value in values.items():
        assert hp.check_value(specs[key], value) is None
