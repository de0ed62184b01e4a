"""vehicle_sim node: the Prius model stepped by the cycle reference and the EMS's engine command.

Subscribes ``cycle/speed_ref`` + ``cycle/accel_ref`` (the player streams them ahead),
``ems/engine_cmd`` and ``episode/events``; publishes ``vehicle/speed|accel|battery`` (state at the
start of step k), ``vehicle/energy`` (outcome of step k), ``episode/events`` and ``/clock``.
Lock-step: step k advances when the command stamped k arrives, or after ``cmd_timeout_s`` with
the fallback command (logged). Real-time: a timer at dt/rate applies the latest command (ZOH).
``state_topics_every`` N > 1 thins the standard-typed topics to every Nth step (lean lock-step;
the agent's inputs, ``vehicle/step`` and the last ``vehicle/energy``, are unchanged).
All logic is in :class:`hev_sim.nodes.core.SimCore`; run ``vehicle_sim --help`` for parameters.
"""
from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rclpy.serialization import deserialize_message

from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics, validation
from hev_msgs_py.compat_rclpy import take_one, take_subscription
from hev_msgs_py.errors import ConversionError
from hev_msgs_py.step_record import step_record_to_msg
from hev_sim.nodes.core import (REF_LOOKAHEAD_MAX, SimCore, VehicleSimConfig, event_source,
                                publishes_state_topics, start_problem)
from hev_sim.nodes.graph_runtime import (EventGate, InputDiagnostics, declare_config,
                                         episode_event_or_warn, make_pub, node_main)
from hev_sim.nodes.message_bounds import message_bounds

NODE_NAME = "vehicle_sim"
"""Default node name."""
REFERENCE_SOURCES = ("cycle_player", "live_speed_source")
"""Nodes whose episode starts the sim runs (a cycle, or a live stream: hev_sim.nodes.live_speed_source)."""
START_QUEUE_MAX = qos.EVENTS_DEPTH
"""Most episode starts queued behind the running one (more are dropped, counted)."""
DRAIN_MAX = 4096
"""Most references taken per topic and read: a flood faster than the sim can refuse it still
leaves the stepping loop its turn (= the reference queue depth)."""
DRAIN_PERIOD_S = 0.005
"""Longest interval between two reads of the reference queues during an episode, s: a 10 kHz
junk flood adds 50 messages per read, far below the queue's REF_STREAM_DEPTH, so junk never
pushes a real reference out (it did when the queues were read only when a step needed one)."""


class VehicleSim(Node):
    """ROS wrapper of :class:`SimCore` (one vehicle, one episode at a time)."""

    def __init__(self, overrides: dict | None = None) -> None:
        super().__init__(NODE_NAME)
        self.cfg: VehicleSimConfig = declare_config(self, VehicleSimConfig, overrides, runtime=())
        self.core = SimCore(self.cfg)
        self.inputs = InputDiagnostics(self, message_bounds(self.core.pt.params))
        st, ev = qos.REF_QOS, qos.EVENTS_QOS      # STATE_QOS, deep history for slow recorders
        self.pub_speed, self.pub_accel, self.pub_batt, self.pub_energy = (
            make_pub(self, name, st) for name in (topics.VEHICLE_SPEED, topics.VEHICLE_ACCEL,
                                                  topics.VEHICLE_BATTERY, topics.VEHICLE_ENERGY))
        self.pub_step = make_pub(self, topics.VEHICLE_STEP, st)     # the agent's one trigger
        self.pub_events = make_pub(self, topics.EPISODE_EVENTS, ev)
        self.pub_clock = make_pub(self, topics.CLOCK, qos.CLOCK_QOS)
        self.create_subscription(topics.topic(topics.EPISODE_EVENTS).msg_type,
                                 topics.EPISODE_EVENTS, self._on_event, ev)
        # per-step entities: the command wakes the fast executor; references are taken
        self.io = Node(NODE_NAME + "_io", start_parameter_services=False)
        self.refs = Node(NODE_NAME + "_refs", start_parameter_services=False)
        self.sub_cmd = self.io.create_subscription(topics.topic(topics.EMS_ENGINE_CMD).msg_type,
                                                   topics.EMS_ENGINE_CMD, self._on_cmd,
                                                   qos.deep_qos(qos.COMMAND_QOS))
        self.sub_speed_ref, self.sub_accel_ref = (     # raw: junk refused before decoding
            take_subscription(self.refs, topics.topic(name).msg_type, name, qos.REF_QOS, raw=True)
            for name in (topics.CYCLE_SPEED_REF, topics.CYCLE_ACCEL_REF))
        self.gate = EventGate(self)                   # starts only from a real reference source
        self.drained_wall = 0.0
        self.queued: list[cv.EpisodeEvent] = []
        self.begun: cv.EpisodeEvent | None = None    # the start event of the running episode
        self.published_k = -1            # step whose state is out, awaiting its command
        self.sent_wall = 0.0             # wall time that state went out
        self.episode_wall = 0.0          # wall time the episode began (agent wait)
        self.latest_cmd: tuple[int, float] | None = None   # real-time: (step, W) of the last
        self.ref_wait_since: float | None = None          # wall time step k's ref was awaited
        self.wall = {"agent_s": 0.0, "sim_s": 0.0}
        self.voltage_v, self.current_a = 0.0, 0.0
        self.last_report: cv.EnergyReport | None = None
        self.timer = None
        if self.cfg.mode == "realtime":
            self.timer = self.io.create_timer(1.0 / self.cfg.rate, self._on_tick)
        self.get_logger().info(f"vehicle_sim ready ({self.cfg.mode}, SoC0={self.cfg.soc_init})")

    # -- inputs ---------------------------------------------------------------------------
    def _on_event(self, msg) -> None:
        event = episode_event_or_warn(self, msg)
        if event is None:
            return
        if event_source(event) in REFERENCE_SOURCES and event.kind == "start":
            self.gate.submit(event, self._queue_start)

    def _queue_start(self, event) -> None:
        """A start from a verified reference source (cycle_player or live_speed_source): queued
        if consistent with the episodes (counted otherwise)."""
        problem = start_problem(event, self.begun, self.queued, START_QUEUE_MAX)
        if problem:
            self.inputs.guard.count(topics.EPISODE_EVENTS, "rejected", problem)
            return
        self.queued.append(event)
        self._maybe_begin()

    def _maybe_begin(self) -> None:
        if self.core.active or not self.queued:
            return
        event = self.queued.pop(0)
        if self.begun is not None and event.episode == self.begun.episode:
            self.core.restore_refs()     # two starts of one episode: one stream's refs, kept
        self.begun = event
        dt_s = validation.start_dt_s(event, self.inputs.bounds)    # checked on arrival
        self.core.begin(event.episode, event.cycle, event.n_steps, dt_s)
        self.latest_cmd, self.ref_wait_since = None, None
        if self.timer is not None:
            self.timer.timer_period_ns = int(1e9 * dt_s / self.cfg.rate)
        self.published_k, self.episode_wall = -1, time.monotonic()
        self.wall = {"agent_s": 0.0, "sim_s": 0.0}   # wall time waiting for / computing steps
        self._event("start", {"soc_init": self.cfg.soc_init})
        self._maybe_publish_state()

    def drain_refs(self) -> None:
        """Take every waiting cycle reference (speed, then accel) into the core.

        A step is accepted up to :data:`REF_LOOKAHEAD_MAX` ahead of the sim, beyond the running
        episode's length too (a forged short start must not discard the real stream's), and,
        while an episode runs, not already simulated.
        """
        self.drained_wall = time.monotonic()
        n_steps = self.core.k + REF_LOOKAHEAD_MAX
        for sub, topic, key, kind in (
                (self.sub_speed_ref, topics.CYCLE_SPEED_REF, "speed_mps", "speed"),
                (self.sub_accel_ref, topics.CYCLE_ACCEL_REF, "accel_mps2", "accel")):
            for msg in self._take_refs(sub, topic, kind, n_steps):
                res = self.inputs.check(topic, validation.reference_checked, msg, kind, n_steps)
                if res.step is None:
                    continue                     # unreadable step: dropped (counted, logged)
                if self.core.active and res.step < self.core.k:
                    self.inputs.guard.count(topic, "rejected", f"{topic} step {res.step}: "
                                            f"already simulated (the sim is at {self.core.k})")
                    continue
                value = float("nan") if res.value is None else res.value   # NaN: the core holds
                if self.core.add_ref(res.step, **{key: value}) != "ok":
                    self.get_logger().warn(f"reference step {res.step} {key} sanitised "
                                           "(NaN/inf/out of bounds)", throttle_duration_sec=1.0)

    def _take_refs(self, sub, topic: str, kind: str, n_steps: int) -> list:
        """At most :data:`DRAIN_MAX` waiting references of ``sub``, deserialized; junk whose
        step cannot be read from the bytes is refused (counted) without decoding it."""
        out = []
        for _ in range(DRAIN_MAX):
            data = take_one(sub)
            if data is None:
                break
            try:
                validation.reference_step_of_cdr(data, self.inputs.bounds, kind, n_steps)
            except ConversionError as exc:
                self.inputs.guard.count(topic, "rejected", str(exc))
                continue
            out.append(deserialize_message(data, sub.msg_type))
        return out

    def _on_cmd(self, msg) -> None:
        res = self.inputs.check(topics.EMS_ENGINE_CMD, validation.engine_command_checked, msg)
        if res.step is None:
            return                                   # no step: nothing to answer (counted)
        step, power_w = res.step, (float("nan") if res.value is None else res.value)
        if self.cfg.mode == "realtime":
            if res.value is not None and step <= self.published_k:
                self.latest_cmd = (step, power_w)    # a future step is not a command yet
        elif step == self.published_k and step == self.core.k:
            self._advance(power_w)

    # -- stepping -------------------------------------------------------------------------
    def _agent_present(self) -> bool:
        """Both directions matched (not just discovered): commands in, step records out."""
        return (self.sub_cmd.get_publisher_count() > 0
                and self.pub_step.get_subscription_count() > 0)

    def _in_handshake(self) -> bool:
        """Step 0 not yet answered and the episode's agent_wait_s not yet spent."""
        return (self.core.k == 0
                and time.monotonic() - self.episode_wall < self.cfg.agent_wait_s)

    def _maybe_publish_state(self) -> None:
        core = self.core
        if core.active and not core.ready:
            self.drain_refs()
        if not core.ready or self.published_k == core.k:
            return
        if self._in_handshake() and not self._agent_present():
            return                       # poll() retries until the agent shows up
        st = core.state()
        state = cv.VehicleState(st.step, st.t_s, st.speed_mps, st.accel_mps2,
                                min(max(st.soc, 0.0), 1.0), self.voltage_v, self.current_a)
        # the agent's trigger first: the other topics go out while the agent computes
        self.pub_step.publish(step_record_to_msg(state, self.last_report if core.k else None))
        self.published_k, self.sent_wall = core.k, time.monotonic()
        if self.cfg.publish_clock:
            self.pub_clock.publish(cv.clock_msg(st.t_s))
        if publishes_state_topics(st.step, self.cfg.state_topics_every):
            speed, accel, batt = cv.vehicle_state_to_msgs(state)
            self.pub_speed.publish(speed)
            self.pub_accel.publish(accel)
            self.pub_batt.publish(batt)
        if core.k and self.last_report is not None:
            self._publish_energy(self.last_report)

    def _publish_energy(self, report: cv.EnergyReport) -> None:
        """``vehicle/energy`` of a finished step (every step, or thinned; the last one always)."""
        if publishes_state_topics(report.step, self.cfg.state_topics_every, report.done):
            self.pub_energy.publish(cv.energy_to_msg(report))

    def _advance(self, power_w: float | None, cmd_step: int | None = None) -> None:
        t_cmd = time.monotonic()
        self.wall["agent_s"] += t_cmd - self.sent_wall
        rec = self.core.apply(power_w, cmd_step)
        note = f"step {rec.step}: command {power_w} → {rec.cmd_status}, " \
               f"applied {rec.power_eng_cmd_w:.0f} W"
        if rec.cmd_status == "clamped":          # one throttle per kind (per call site)
            self.get_logger().warn(note, throttle_duration_sec=1.0)
        elif rec.cmd_status != "ok":
            self.get_logger().warn(note, throttle_duration_sec=1.0)
        self.voltage_v, self.current_a = rec.voltage_batt_v, rec.current_batt_a
        extras = {"power_eng_cmd_w": rec.power_eng_cmd_w, "current_batt_a": self.current_a,
                  "voltage_batt_v": self.voltage_v,
                  "cmd_fallback": float(rec.cmd_status in ("fallback", "rejected"))}
        report = cv.EnergyReport(step=rec.step, t_s=rec.t_s, fuel_rate_g_s=rec.fuel_rate_g_s,
                                 fuel_g=rec.fuel_g, power_batt_w=rec.power_batt_w,
                                 power_eng_w=rec.power_eng_w, soc=rec.soc,
                                 limit_flags=rec.limit_flags, episode=rec.episode, done=rec.done,
                                 extras=extras)
        self.last_report = report
        self.wall["sim_s"] += time.monotonic() - t_cmd
        if rec.done:
            self._publish_energy(report)         # the last one: the agent's done
            self._event("end", {**self.core.summary(), "wall": dict(self.wall)})
            self.inputs.publish()
            self.get_logger().info(f"episode {rec.episode} done: {self.core.summary()}, "
                                   f"wall {self.wall}")
            self._maybe_begin()
        else:
            self._maybe_publish_state()

    def _on_tick(self) -> None:
        """Real-time mode: apply the latest command (ZOH) to the published step, then the next.

        A command more than ``cmd_max_age_steps`` steps old (or none yet this episode) is stale:
        the step runs on the fallback (``cmd_status`` fallback, ``cmd_fallback`` = 1), logged.
        """
        if self.published_k == self.core.k and self.core.active:
            cmd = self.latest_cmd
            if cmd is not None and self.core.k - cmd[0] <= self.cfg.cmd_max_age_steps:
                self._advance(cmd[1], cmd[0])
                return
            age = "none this episode" if cmd is None else f"{self.core.k - cmd[0]} steps old"
            self.get_logger().warn(f"step {self.core.k}: latest command {age} (limit "
                                   f"{self.cfg.cmd_max_age_steps}); fallback",
                                   throttle_duration_sec=1.0)
            self._advance(None)
        else:
            self._maybe_publish_state()

    def poll(self) -> None:
        """Lock-step housekeeping between callbacks: command timeout, late agent start."""
        self.inputs.poll()
        self.gate.poll()
        if not self.core.active:
            return
        if time.monotonic() - self.drained_wall >= DRAIN_PERIOD_S:
            self.drain_refs()              # a flood must not outgrow the queue between steps
        if self._ref_timed_out():
            return
        if self.cfg.mode != "lockstep":
            self.drain_refs()
            return
        if self.published_k != self.core.k:
            self._maybe_publish_state()
        elif time.monotonic() - self.sent_wall <= self.cfg.cmd_timeout_s:
            return
        elif self._in_handshake():           # step 0 unanswered: re-send, the clock waits
            self.get_logger().info("no answer to step 0 yet; re-sending it (handshake)",
                                   throttle_duration_sec=1.0)
            self.published_k = -1
            self._maybe_publish_state()
        else:
            self.get_logger().warn(f"no command for step {self.core.k} within "
                                   f"{self.cfg.cmd_timeout_s} s; fallback",
                                   throttle_duration_sec=1.0)
            self._advance(None)

    def _ref_timed_out(self) -> bool:
        """End the episode (aborted) when step k's reference is ``ref_timeout_s`` overdue."""
        if self.core.ready:
            self.ref_wait_since = None
            return False
        now = time.monotonic()
        if self.ref_wait_since is None:
            self.ref_wait_since = now
            return False
        limit = self.cfg.ref_timeout_s
        if self.cfg.mode == "realtime":
            limit = max(limit, 3.0 * self.core.dt_s / self.cfg.rate)
        if now - self.ref_wait_since <= limit:
            return False
        reason = f"no reference for step {self.core.k} within {limit} s"
        self.get_logger().error(f"episode {self.core.episode} aborted: {reason}")
        self.core.abort()
        self._event("end", {**self.core.summary(), "aborted": reason, "wall": dict(self.wall)})
        self.inputs.publish()
        self._maybe_begin()
        return True

    def _event(self, kind: str, info: dict) -> None:
        event = cv.EpisodeEvent(kind, max(self.core.episode, 0), self.core.cycle_name,
                                self.core.n_steps, self.core.t_s,
                                {"source": NODE_NAME, **info})
        self.pub_events.publish(cv.episode_event_to_msg(event))


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``vehicle_sim [--flags] [--ros-args ...]`` (``--help`` needs no ROS)."""
    return node_main(argv, VehicleSimConfig, NODE_NAME, __doc__, VehicleSim, (),
                     lambda node: {"fast_timeout_s": min(0.005, node.cfg.cmd_timeout_s / 4)})


if __name__ == "__main__":
    sys.exit(main())
