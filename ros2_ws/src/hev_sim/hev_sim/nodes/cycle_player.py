"""cycle_player node: streams a drive cycle's per-step reference to the vehicle sim.

Plays a built-in cycle (``cycle:=NEDC``), a CSV file, or the speed topic of an MCAP bag
(``cycle:=bags/nedc_infer``), ``loops`` times (0 = forever). Publishes ``cycle/speed_ref`` and
``cycle/accel_ref`` (stamp = sim time, frame_id = step) and announces every episode on
``episode/events`` (``kind: start``, ``info.source: cycle_player``, ``info.dt_s``); it starts the
next loop when the sim reports the episode's end, and exits after the last one.

lockstep: the references stream ahead of the sim's last published step (``vehicle/speed``) by at
most ``window`` steps, so only the sim ⇄ agent exchange is a per-step round trip.
realtime: one reference every dt/rate wall seconds. Run ``cycle_player --help`` for parameters.
"""
from __future__ import annotations

import sys
import time

from rclpy.node import Node

from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics, validation
from hev_msgs_py.compat_rclpy import take_all, take_subscription
from hev_msgs_py.bounds import safe_text
from hev_sim.nodes.core import CyclePlayerConfig, end_problem, event_source
from hev_sim.nodes.graph_runtime import (EventGate, InputDiagnostics, declare_config,
                                         episode_event_or_warn, node_main)
from hev_sim.nodes.reference import load_reference, ReferenceLoadError

NODE_NAME = "cycle_player"
"""Default node name."""
RESEND_S = 5.0
"""Lock-step: when the sim has not advanced for this long (wall s), the references streamed
ahead of it are sent again: a junk flood faster than the sim can refuse it pushes the oldest
messages, streamed references included, out of the sim's queue. Well inside the sim's
``ref_timeout_s`` (30 s); longer than a slow agent's step, so re-sends stay rare."""
LINGER_S = 0.5
"""Wall seconds the node keeps spinning after its last event so late readers receive it."""


class CyclePlayer(Node):
    """Streams a :class:`hev_sim.nodes.reference.Reference`, one episode per loop."""

    def __init__(self, overrides: dict | None = None) -> None:
        super().__init__(NODE_NAME)
        self.cfg: CyclePlayerConfig = declare_config(self, CyclePlayerConfig, overrides,
                                                     runtime=())
        self.ref = load_reference(self.cfg.cycle, self.cfg.bag_topic, self.cfg.bag_accel_topic)
        self.inputs = InputDiagnostics(self)
        self.gate = EventGate(self)                   # ends only from a real vehicle_sim
        st, ev = qos.STATE_QOS, qos.EVENTS_QOS
        self.pub_speed = self.create_publisher(topics.topic(topics.CYCLE_SPEED_REF).msg_type,
                                               topics.CYCLE_SPEED_REF, qos.REF_QOS)
        self.pub_accel = self.create_publisher(topics.topic(topics.CYCLE_ACCEL_REF).msg_type,
                                               topics.CYCLE_ACCEL_REF, qos.REF_QOS)
        self.pub_events = self.create_publisher(topics.topic(topics.EPISODE_EVENTS).msg_type,
                                                topics.EPISODE_EVENTS, ev)
        # per-step entities: the sim's progress is taken (drained in poll), never spun
        self.io = Node(NODE_NAME + "_io", start_parameter_services=False)
        self.taken = Node(NODE_NAME + "_take", start_parameter_services=False)
        self.sub_progress = take_subscription(     # deep: junk must not push progress out
            self.taken, topics.topic(topics.VEHICLE_SPEED).msg_type, topics.VEHICLE_SPEED,
            qos.deep_qos(st))
        self.create_subscription(topics.topic(topics.EPISODE_EVENTS).msg_type,
                                 topics.EPISODE_EVENTS, self._on_event, ev)
        self.episode, self.next_k, self.sim_k, self.t0_s = -1, 0, -1, 0.0
        self.started_wall, self.finished_wall = time.monotonic(), None
        self.progress_wall = self.started_wall        # when the sim last advanced
        self.timer = None
        if self.cfg.mode == "realtime":
            self.timer = self.io.create_timer(self.ref.dt_s / self.cfg.rate, self._on_tick)
        self.get_logger().info(f"cycle_player: {self.ref.name}, {self.ref.n_steps} steps of "
                               f"{self.ref.dt_s} s, loops={self.cfg.loops}, {self.cfg.mode}")

    @property
    def finished(self) -> bool:
        """True once the last loop ended and the linger time passed."""
        return (self.finished_wall is not None
                and time.monotonic() - self.finished_wall > LINGER_S)

    def poll(self) -> None:
        """Start the first episode once a sim subscribes; then follow the sim's progress."""
        self.inputs.poll()
        self.gate.poll()
        checked = [self.inputs.check(topics.VEHICLE_SPEED, validation.progress_step_checked,
                                     m, self.ref.n_steps) for m in take_all(self.sub_progress)]
        if self.episode >= 0:          # (drained before too: no stale step waits in the queue)
            steps = [c.value for c in checked if c.value is not None]
            if steps and max(steps) > self.sim_k:
                self.sim_k, self.progress_wall = max(steps), time.monotonic()
                self._pump()
            elif time.monotonic() - self.progress_wall > RESEND_S:
                self._resend()
            return
        waited = time.monotonic() - self.started_wall
        matched = min(self.pub_speed.get_subscription_count(),
                      self.pub_accel.get_subscription_count())     # both: volatile streams
        if matched < self.cfg.min_subscribers and waited < self.cfg.start_timeout_s:
            return
        self._start_episode(0)

    def _start_episode(self, episode: int) -> None:
        if self.episode >= 0:
            self.t0_s += self.ref.n_steps * self.ref.dt_s
        self.episode, self.next_k, self.sim_k = episode, 0, -1
        self.progress_wall = time.monotonic()
        event = cv.EpisodeEvent("start", episode, self.ref.name, self.ref.n_steps, self.t0_s,
                                {"source": NODE_NAME, "dt_s": self.ref.dt_s})
        self.pub_events.publish(cv.episode_event_to_msg(event))
        self._pump()

    def _publish_ref(self, k: int) -> None:
        ref = cv.CycleRef(k, self.t0_s + k * self.ref.dt_s, float(self.ref.speed_mps[k]),
                          float(self.ref.accel_mps2[k]))
        speed, accel = cv.cycle_ref_to_msgs(ref)
        self.pub_accel.publish(accel)
        self.pub_speed.publish(speed)

    def _pump(self) -> None:
        """Lock-step: keep the references up to ``window`` steps ahead of the sim."""
        if self.cfg.mode != "lockstep":
            return
        limit = min(self.ref.n_steps, self.sim_k + 1 + self.cfg.window)
        while self.next_k < limit:
            self._publish_ref(self.next_k)
            self.next_k += 1

    def _resend(self) -> None:
        """Lock-step: the sim has not advanced for RESEND_S; send the references ahead again."""
        self.progress_wall = time.monotonic()
        if self.cfg.mode != "lockstep" or self.finished_wall is not None:
            return
        steps = range(self.sim_k + 1, self.next_k)
        if steps:
            self.get_logger().info(f"the sim has not advanced for {RESEND_S} s: references "
                                   f"{steps.start}..{steps.stop - 1} sent again",
                                   throttle_duration_sec=5.0)
        for k in steps:
            self._publish_ref(k)

    def _on_tick(self) -> None:
        """Real-time: one reference per dt/rate."""
        if self.episode >= 0 and self.next_k < self.ref.n_steps:
            self._publish_ref(self.next_k)
            self.next_k += 1

    def _on_event(self, msg) -> None:
        event = episode_event_or_warn(self, msg)
        if event is None or event_source(event) != "vehicle_sim" or event.kind != "end":
            return
        self.gate.submit(event, self._on_end)

    def _on_end(self, event) -> None:
        """A verified sim's end: the next loop, or done, if it ends the episode played."""
        if self.finished_wall is not None or self.episode < 0:
            return
        problem = end_problem(event, self.episode, safe_text(self.ref.name), self.ref.n_steps)
        if problem:
            self.inputs.guard.count(topics.EPISODE_EVENTS, "rejected", problem)
            return
        if self.cfg.loops == 0 or self.episode + 1 < self.cfg.loops:
            self._start_episode(self.episode + 1)
            return
        done = cv.EpisodeEvent("end", self.episode, self.ref.name, self.ref.n_steps,
                               self.t0_s + self.ref.n_steps * self.ref.dt_s,
                               {"source": NODE_NAME, "all_done": True})
        self.pub_events.publish(cv.episode_event_to_msg(done))
        self.get_logger().info(f"played {self.episode + 1} episode(s) of {self.ref.name}; done")
        self.inputs.publish()
        self.finished_wall = time.monotonic()


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``cycle_player [--flags] [--ros-args ...]``; returns 0 when done."""
    return node_main(argv, CyclePlayerConfig, NODE_NAME, __doc__, CyclePlayer,
                     (ReferenceLoadError,),
                     lambda node: {"fast_timeout_s": 0.01, "should_stop": lambda: node.finished})


if __name__ == "__main__":
    sys.exit(main())
