"""bag_player: republish a rosbag2 bag raw (CDR) with its original timing, a rate factor, /clock.

Run ``bag_player --bag-path bags/run1 --rate 2 --clock true`` (or ``ros2 run hev_msgs_py
bag_player --ros-args -p bag_path:=bags/run1``). Recorded absolute names are published relative
to the node namespace by default, so ``--ros-args -r __ns:=/car2`` moves a whole run; single
topics are renamed with ``--remap old:=new``. Each topic gets its recorded offered QoS.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from hev_msgs_py.bag import bag_info, read_bag
from hev_msgs_py.compat_rclpy import is_rcl_error
from hev_msgs_py.config import parameter_specs
from hev_msgs_py.errors import HevMsgsError, ParamError
from hev_msgs_py.nodes.runtime import (message_class, parse_node_flags, spin_once_safe,
                                       spin_until_shutdown, start_ros, try_shutdown)
from hev_msgs_py.params import declare_from_specs, parameter_overrides
from hev_msgs_py.qos import CLOCK_QOS, STATE_QOS
from hev_msgs_py.topics import CLOCK

GLOBAL_TOPICS = frozenset({CLOCK, "/rosout", "/parameter_events", "/tf", "/tf_static"})
"""Recorded topics kept absolute (never moved into the node namespace)."""
SLEEP_MARGIN_S = 0.002
"""Wake this long before a message is due, then spin until it is (publish lateness ≪ 1 ms)."""


@dataclass(frozen=True)
class PlayerConfig:
    """Parameters of the bag_player node."""

    bag_path: str = ""
    """Bag directory (or .mcap file) to play."""
    rate: float = field(default=1.0, metadata={"range": (0.001, 1000.0)})
    """Playback speed factor (2 = twice as fast as recorded)."""
    clock: bool = False
    """Publish /clock with the record time before each message."""
    topics: tuple = ()
    """Recorded topic names to play; empty = all."""
    remap: tuple = ()
    """Renames as 'recorded:=published' entries."""
    relative: bool = True
    """Publish recorded absolute names relative to the node namespace (globals stay absolute)."""
    wait_subscribers: int = field(default=0, metadata={"range": (0, 1000)})
    """Before playing, wait until every played topic has this many subscribers."""
    wait_timeout_s: float = field(default=10.0, metadata={"range": (0.0, 3600.0)})
    """Longest wait for subscribers [s]; then play anyway (logged)."""
    delay_s: float = field(default=0.0, metadata={"range": (0.0, 3600.0)})
    """Pause after the subscriber wait, before the first message [s] (lets the subscribers'
    side of discovery finish, so the first reliable message is not held back)."""
    linger_s: float = field(default=0.5, metadata={"range": (0.0, 60.0)})
    """Keep the node alive this long after the last message so reliable topics deliver [s]."""
    recover: bool = False
    """Play a bag a killed recorder left unfinished: its readable messages (bag_recover)."""


SPECS = parameter_specs(PlayerConfig)


def _parse_remaps(entries: tuple) -> dict[str, str]:
    out = {}
    for entry in entries:
        old, sep, new = entry.partition(":=")
        if not sep or not old or not new:
            raise ParamError(f"parameter 'remap': entry {entry!r} must look like 'old:=new'")
        out[old] = new
    return out


class BagPlayer(Node):
    """Creates one raw publisher per recorded topic; :meth:`play` replays the messages."""

    def __init__(self, **kwargs) -> None:
        super().__init__("bag_player", **kwargs)
        self.cfg = PlayerConfig(**declare_from_specs(self, SPECS,
                                                     read_only={s.name for s in SPECS}))
        if not self.cfg.bag_path:
            raise ParamError("parameter 'bag_path' is empty; give the bag to play")
        info = bag_info(self.cfg.bag_path, recover=self.cfg.recover)
        remaps = _parse_remaps(self.cfg.remap or ())
        wanted = set(self.cfg.topics or info.topics)
        missing = wanted - set(info.topics)
        if missing:
            raise ParamError(f"parameter 'topics': {sorted(missing)} not in the bag; it has "
                             f"{sorted(info.topics)}")
        self.info, self._pubs = info, {}
        for name in sorted(wanted):
            rec = info.topics[name]
            self._pubs[name] = self.create_publisher(
                message_class(rec.msgtype), self._published_name(name, remaps),
                rec.qos[0] if rec.qos else STATE_QOS)
        self._clock = self.create_publisher(Clock, CLOCK, CLOCK_QOS) if self.cfg.clock else None
        self.published = 0
        """Messages published so far."""
        self.should_stop = lambda: False
        """Polled between messages: True ends the wait or the playback (SIGINT/SIGTERM)."""

    def _published_name(self, name: str, remaps: dict[str, str]) -> str:
        if name in remaps:
            return remaps[name]
        if self.cfg.relative and name not in GLOBAL_TOPICS:
            return name.lstrip("/")
        return name

    def wait_for_subscribers(self, executor) -> None:
        """Spin until every publisher has ``wait_subscribers`` matches (or the timeout)."""
        need, deadline = self.cfg.wait_subscribers, time.monotonic() + self.cfg.wait_timeout_s
        while need and self.context.ok() and time.monotonic() < deadline:
            pubs = [*self._pubs.values(), *([self._clock] if self._clock else [])]
            if all(p.get_subscription_count() >= need for p in pubs):
                return
            if not spin_once_safe(executor, self.context, 0.01, self.should_stop):
                return
        if need:
            self.get_logger().warning(f"not every topic has {need} subscriber(s) after "
                                      f"{self.cfg.wait_timeout_s} s; playing anyway")

    def play(self, executor) -> None:
        """Publish every message at ``t0 + (t_rec − t_rec0) / rate``; stops on shutdown.

        ``t0`` is taken after the first message is out: the first publish of a process pays a
        one-off set-up (a few ms) that must not delay the rest of the schedule.
        """
        messages = read_bag(self.cfg.bag_path, topics=self._pubs, recover=self.cfg.recover)
        first = next(messages, None)                 # opens the bag before the clock starts
        if first is None:
            return
        if not self._publish_safe(first):
            return
        t_rec0, t0 = first.t_ns, time.monotonic_ns()
        for msg in messages:
            due = t0 + int((msg.t_ns - t_rec0) / self.cfg.rate)
            while (late := due - time.monotonic_ns()) > SLEEP_MARGIN_S * 1e9:
                if not spin_once_safe(executor, self.context, late / 1e9 - SLEEP_MARGIN_S,
                                      self.should_stop):
                    return
            while time.monotonic_ns() < due:
                pass                                  # the last ≤ 2 ms: no scheduler wake-up
            if not self._publish_safe(msg):
                return

    def _publish_safe(self, msg) -> bool:
        """Publish ``msg`` (and /clock); False when stopped or ROS was shut down."""
        if self.should_stop():
            return False
        try:
            if self._clock is not None:
                self._clock.publish(_clock(msg.t_ns))
            self._pubs[msg.topic].publish(msg.data)
        except Exception as exc:  # noqa: BLE001 - judged below
            if not is_rcl_error(exc) or self.context.ok():
                raise
            return False
        self.published += 1
        return True


def _clock(t_ns: int) -> Clock:
    out = Clock()
    out.clock.sec, out.clock.nanosec = divmod(t_ns, 1_000_000_000)
    return out


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``bag_player [flags] [--ros-args …]``."""
    values, init_args = parse_node_flags([sys.argv[0], *(sys.argv[1:] if argv is None else argv)],
                                         PlayerConfig, "bag_player", __doc__, epilog=None)
    stop = start_ros(init_args)
    node = None
    try:
        node = BagPlayer(parameter_overrides=parameter_overrides(values, SPECS))
        node.should_stop = stop
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.wait_for_subscribers(executor)
        start = time.monotonic() + node.cfg.delay_s
        spin_until_shutdown(executor, executor.context,
                            lambda: stop() or time.monotonic() >= start, 0.01)
        node.play(executor)
        end = time.monotonic() + node.cfg.linger_s
        spin_until_shutdown(executor, executor.context, lambda: stop() or time.monotonic() > end)
        print(f"bag_player: published {node.published} messages", flush=True)
        return 0
    except HevMsgsError as exc:
        print(f"bag_player: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
