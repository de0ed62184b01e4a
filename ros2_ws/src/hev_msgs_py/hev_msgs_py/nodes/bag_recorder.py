"""bag_recorder: record topics raw (CDR) into a rosbag2 MCAP bag, closed cleanly on SIGINT/SIGTERM.

Run ``bag_recorder --bag-path bags/run1 --topics vehicle/speed,ems/engine_cmd`` (or
``ros2 run hev_msgs_py bag_recorder --ros-args -p bag_path:=bags/run1``). Topics are subscribed
as soon as a publisher appears, with a QoS compatible with every offered profile; the offered
profiles are written into the bag. Record time is the node clock (sim time with
``use_sim_time:=true``). The pending chunk is flushed every ``chunk_max_s`` (1 s) of wall time,
so a recorder killed with SIGKILL loses at most that long; its bag is then read with
``read_bag(..., recover=True)``, ``bag_player --recover true`` or repaired with
``hev-ems bag repair`` (:mod:`hev_msgs_py.bag_recover`).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass, field

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from hev_msgs_py.bag import BagWriter
from hev_msgs_py.errors import BagFormatError, HevMsgsError
from hev_msgs_py.config import parameter_specs
from hev_msgs_py.nodes.runtime import (message_class, parse_node_flags, spin_until_shutdown,
                                       start_ros, try_shutdown)
from hev_msgs_py.params import declare_from_specs, parameter_overrides

SKIPPED_TOPICS = frozenset({"/rosout", "/parameter_events"})
"""Topics never recorded when recording 'all'."""


@dataclass(frozen=True)
class RecorderConfig:
    """Parameters of the bag_recorder node."""

    bag_path: str = ""
    """Bag directory to create (must not exist yet)."""
    topics: tuple = ()
    """Topics to record (relative names resolve in the node namespace); empty = all seen."""
    discovery_period_s: float = field(default=0.1, metadata={"range": (0.01, 10.0)})
    """How often to look for new publishers [s]."""
    queue_depth: int = field(default=1000, metadata={"range": (1, 100000)})
    """Subscription queue depth (keep-last) per topic."""
    chunk_max_s: float = field(default=1.0, metadata={"range": (0.05, 3600.0)})
    """Flush the pending MCAP chunk this often [s] (wall time): the most a SIGKILL loses."""


SPECS = parameter_specs(RecorderConfig)


def _wall_clock():
    """A steady clock for the flush timer (it must run under use_sim_time too)."""
    from rclpy.clock import Clock, ClockType
    return Clock(clock_type=ClockType.STEADY_TIME)


class BagRecorder(Node):
    """Subscribes raw to the configured topics and appends every message to a BagWriter."""

    def __init__(self, **kwargs) -> None:
        super().__init__("bag_recorder", **kwargs)
        values = declare_from_specs(self, SPECS, read_only={s.name for s in SPECS})
        if not values["bag_path"]:
            raise HevMsgsError("parameter 'bag_path' is empty; give the bag directory to create")
        self._wanted = [self._resolved(t) for t in (values["topics"] or ())]
        self._depth = values["queue_depth"]
        self.failed: str = ""
        """Why recording stopped early (a write failed: disk full, file too large), or ''."""
        self.writer = BagWriter(values["bag_path"],
                                custom_data={"recorder": "hev_msgs_py bag_recorder"})
        try:
            self.writer.open()
        except OSError as exc:
            raise HevMsgsError(f"cannot create bag {values['bag_path']}: "
                               f"{exc.strerror or exc}; give a writable bag_path") from None
        self._subs: dict[str, object] = {}
        self.create_timer(values["discovery_period_s"], self._discover)
        self._flush_timer = self.create_timer(values["chunk_max_s"], self._flush,
                                              clock=_wall_clock())
        self.get_logger().info(f"recording to {self.writer.path} "
                               f"(topics: {self._wanted or 'all'})")

    def _resolved(self, topic: str) -> str:
        try:
            return self.resolve_topic_name(topic)
        except Exception as exc:  # noqa: BLE001 - rclpy raises its own RCLError/ValueError types
            raise HevMsgsError(f"parameter 'topics': {topic!r} is not a valid ROS topic name "
                               f"({str(exc).splitlines()[0][:120]}); use names like "
                               "vehicle/speed") from None

    def _write(self, topic: str, data: bytes) -> None:
        if self.failed:
            return
        try:
            self.writer.write(topic, self.get_clock().now().nanoseconds, data)
        except OSError as exc:
            self._fail(exc)

    def _flush(self) -> None:
        if self.failed:
            return
        try:
            self.writer.flush()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """A write failed (ENOSPC, EFBIG, EIO): stop recording; main closes the bag and exits."""
        self.failed = (f"writing {self.writer.path} failed: {exc.strerror or exc}; recording "
                       f"stopped after {self.writer.message_count} messages")

    def _candidates(self) -> list[str]:
        if self._wanted:
            return self._wanted
        return [name for name, _ in self.get_topic_names_and_types()
                if name not in SKIPPED_TOPICS]

    def _discover(self) -> None:
        for topic in self._candidates():
            if topic in self._subs:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            try:
                self._subscribe(topic, infos[0].topic_type, [i.qos_profile for i in infos])
            except (BagFormatError, ValueError) as exc:     # unknown type: skip, keep recording
                self._subs[topic] = None
                self.get_logger().error(f"not recording {topic}: {exc}")

    def _subscribe(self, topic: str, type_name: str, offered: list) -> None:
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._depth,
                         reliability=(ReliabilityPolicy.RELIABLE if reliable
                                      else ReliabilityPolicy.BEST_EFFORT),
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                     else DurabilityPolicy.VOLATILE))
        msg_class = message_class(type_name)
        self.writer.add_topic(topic, type_name, qos=offered)
        self._subs[topic] = self.create_subscription(
            msg_class, topic, lambda data, t=topic: self._write(t, data), qos, raw=True)
        self.get_logger().info(f"recording {topic} [{type_name}]")

    def close(self) -> bool:
        """Close the bag (summary + metadata.yaml) and print one line — with the write failure
        first, when recording stopped on one (:attr:`failed`); False if closing failed (its
        complete chunks stay readable: ``bag_player --recover true``, ``hev-ems bag repair``)."""
        # print, not the ROS logger: the context is usually shut down by now (SIGINT/SIGTERM)
        head = f"bag_recorder: {self.failed}; " if self.failed else "bag_recorder: "
        try:
            self.writer.close()
        except HevMsgsError as exc:
            cause = getattr(exc.__cause__, "strerror", None) or exc.__cause__ or exc
            print(f"{head}{self.writer.path} could not be finished ({cause}); its complete "
                  f"chunks are readable with bag_player --recover true or hev-ems bag repair "
                  f"{self.writer.path}", file=sys.stderr, flush=True)
            return False
        print(f"{head}bag closed: {self.writer.message_count} messages in {self.writer.path}",
              file=sys.stderr if self.failed else sys.stdout, flush=True)
        return True


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``bag_recorder [flags] [--ros-args …]``; 2 on a bad parameter, an
    uncreatable bag or a failed write (one line each, the bag closed as far as it can be)."""
    values, init_args = parse_node_flags([sys.argv[0], *(sys.argv[1:] if argv is None else argv)],
                                         RecorderConfig, "bag_recorder", __doc__, epilog=None)
    stop = start_ros(init_args)
    node, rc = None, 0
    try:
        node = BagRecorder(parameter_overrides=parameter_overrides(values, SPECS))
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spin_until_shutdown(executor, executor.context, lambda: stop() or bool(node.failed))
        if node.failed:                  # reported by close(), in its one line
            rc = 2
    except HevMsgsError as exc:
        print(f"bag_recorder: {exc}", file=sys.stderr)
        rc = 2
    finally:
        if node is not None:
            rc = rc if node.close() else 2
            node.destroy_node()
        try_shutdown()
    return rc


if __name__ == "__main__":
    sys.exit(main())
