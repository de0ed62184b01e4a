"""live_speed_source node: the cycle reference taken live from another stack's speed topic.

Subscribes ``input_topic`` (``nav_msgs/Odometry``: ``twist.twist.linear.x``, or
``geometry_msgs/TwistStamped``: ``twist.linear.x``; best-effort, so reliable and best-effort
publishers both match) and publishes what the cycle_player publishes: ``cycle/speed_ref`` and
``cycle/accel_ref`` per step, and an ``episode/events`` start (``info.source:
live_speed_source``) for vehicle_sim in real-time mode. Speed and acceleration per step come
from :class:`hev_sim.nodes.live_reference.LiveReference` (a local linear fit of the samples,
the cycles' mid-step convention; the sim runs ``dt_s + window_s/2`` behind the input). Sample
times are the messages' header stamps (the receive time when a stamp is zero); the stream
starts once a sim subscribes.

Stale input: no message for ``stale_periods`` periods (``dt_s / rate`` wall seconds each) is
reported on ``diagnostics`` (status ``hev/live/<node>``, level WARN, ``stale: true``) and the
reference stream stops, so vehicle_sim simulates nothing on invented speeds: it holds its last
step and, after its ``ref_timeout_s``, ends the episode as aborted with its summary. The next
message starts a new episode. Run ``live_speed_source --help`` for parameters.
"""
from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics
from hev_sim import configtools
from hev_sim.nodes.graph_runtime import InputDiagnostics, declare_config, make_pub, node_main
from hev_sim.nodes.live_reference import LiveReference, LiveSourceConfig

NODE_NAME = "live_speed_source"
"""Default node name (also the ``info.source`` of its episode events)."""
INPUT_DEPTH = 100
"""Queue depth of the input subscription (2 s of a 50 Hz stream)."""


def _input(cfg: LiveSourceConfig):
    """(message type, speed getter) of the configured input type."""
    if cfg.input_type == "odometry":
        from nav_msgs.msg import Odometry
        return Odometry, lambda m: m.twist.twist.linear.x
    from geometry_msgs.msg import TwistStamped
    return TwistStamped, lambda m: m.twist.linear.x


class LiveSpeedSource(Node):
    """Streams live speed samples as per-step references, one episode per unbroken stream."""

    def __init__(self, overrides: dict | None = None) -> None:
        super().__init__(NODE_NAME)
        self.cfg: LiveSourceConfig = declare_config(self, LiveSourceConfig, overrides)
        self.inputs = InputDiagnostics(self)
        self.pub_speed, self.pub_accel = (make_pub(self, name, qos.REF_QOS)
                                          for name in (topics.CYCLE_SPEED_REF, topics.CYCLE_ACCEL_REF))
        self.pub_events = make_pub(self, topics.EPISODE_EVENTS, qos.EVENTS_QOS)
        msg_type, self.speed_of = _input(self.cfg)
        self.io = Node(NODE_NAME + "_io", start_parameter_services=False)
        sensor = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=INPUT_DEPTH,
                            reliability=ReliabilityPolicy.BEST_EFFORT)
        try:
            self.io.create_subscription(msg_type, self.cfg.input_topic, self._on_input, sensor)
        except (InvalidTopicNameException, ValueError) as exc:
            self.io.destroy_node()
            raise configtools.ConfigError(
                f"input_topic {self.cfg.input_topic!r} is not a valid ROS topic name "
                f"({str(exc).splitlines()[0]}); give e.g. odom or /localization/kinematic_state"
            ) from None
        self.stale_s = self.cfg.stale_periods * self.cfg.dt_s / self.cfg.rate
        self.filter: LiveReference | None = None     # None: no stream running
        self.stamp0_s = 0.0                          # stamp of the stream's first sample
        self.episode, self.k_base, self.t0_s, self.steps_out = -1, 0, 0.0, 0
        self.last_rx, self.stale, self.received = time.monotonic(), False, 0
        self.get_logger().info(f"live_speed_source: {self.cfg.input_type} on "
                               f"{self.io.resolve_topic_name(self.cfg.input_topic)}, step "
                               f"{self.cfg.dt_s} s, stale after {self.stale_s:g} s")

    def _on_input(self, msg) -> None:
        if self.pub_speed.get_subscription_count() == 0:
            return                                   # no sim yet: nothing to drive
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        t_s = stamp if stamp > 0.0 else time.monotonic()
        self.last_rx, self.received = time.monotonic(), self.received + 1
        if self.filter is None:
            self.filter, self.stamp0_s, self.k_base = LiveReference(self.cfg), t_s, 0
            self._start_episode()
        if not self.filter.add(t_s - self.stamp0_s, float(self.speed_of(msg))):
            self.inputs.guard.count(self.cfg.input_topic, "rejected",
                                    "non-finite speed or a stamp not after the previous one")
            return
        for k, speed_mps, accel_mps2 in self.filter.ready():
            if k - self.k_base >= self.cfg.max_steps:
                self.k_base = k
                self._start_episode()
            step = k - self.k_base
            self.steps_out = step + 1
            ref = cv.CycleRef(step, self.t0_s + step * self.cfg.dt_s, speed_mps, accel_mps2)
            speed, accel = cv.cycle_ref_to_msgs(ref)
            self.pub_accel.publish(accel)
            self.pub_speed.publish(speed)

    def _start_episode(self) -> None:
        self.t0_s += self.steps_out * self.cfg.dt_s    # sim time runs on across episodes
        self.episode, self.steps_out = self.episode + 1, 0
        event = cv.EpisodeEvent("start", self.episode, f"live:{self.cfg.input_topic}",
                                self.cfg.max_steps, self.t0_s,
                                {"source": NODE_NAME, "dt_s": self.cfg.dt_s})
        self.pub_events.publish(cv.episode_event_to_msg(event))
        self._report(stale=False)

    def _report(self, stale: bool) -> None:
        """Publish the stream's status on ``diagnostics`` (WARN while stale)."""
        self.stale = stale
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if stale else DiagnosticStatus.OK,
            name=f"hev/live/{self.get_name()}",
            message=(f"no {self.cfg.input_topic} message for {self.stale_s:g} s" if stale
                     else f"{self.cfg.input_topic} live"),
            values=[KeyValue(key="stale", value=str(stale).lower()),
                    KeyValue(key="input_age_s", value=repr(time.monotonic() - self.last_rx)),
                    KeyValue(key="messages", value=str(self.received)),
                    KeyValue(key="episode", value=str(self.episode))])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self.inputs.pub.publish(msg)

    def poll(self) -> None:
        """Stale check: end the stream (report it) when the input stopped."""
        self.inputs.poll()
        if self.filter is not None and time.monotonic() - self.last_rx > self.stale_s:
            self.get_logger().warn(f"{self.cfg.input_topic}: no message for {self.stale_s:g} s;"
                                   f" stream {self.episode} ends (stale)")
            self.filter = None
            self._report(stale=True)


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``live_speed_source [--flags] [--ros-args ...]``."""
    return node_main(argv, LiveSourceConfig, NODE_NAME, __doc__, LiveSpeedSource,
                     (configtools.ConfigError,))


if __name__ == "__main__":
    sys.exit(main())
