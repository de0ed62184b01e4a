"""ems_agent node: the DDPG energy-management strategy as a ROS 2 node.

Subscribes ``vehicle/speed``, ``vehicle/accel``, ``vehicle/battery`` (joined by step index) and
publishes one ``ems/engine_cmd`` per state; subscribes ``vehicle/energy`` for the agent-side
reward and ``episode/events`` for episode boundaries. ``mode:=infer`` acts with the actor of
``policy_path``; ``mode:=train`` learns online (OnlineDDPG) from the transitions it sees.

Transfer is a parameter reload: ``ros2 param set /ems_agent policy_path new.pt`` (with
``transfer_mode`` full | all-but-output) loads the checkpoint between two steps; a bad path or an
incompatible checkpoint is rejected with the reason and the old policy keeps running.
Services (std_srvs/Trigger): ``~/save_checkpoint`` (to ``save_path``), ``~/reset``.
Logic: :class:`hev_ems_agent.agent_core.AgentCore`. Run ``ems_agent --help`` for parameters.
"""
from __future__ import annotations

import sys
import time

import rclpy
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult
from std_srvs.srv import Trigger

from hev_ems_agent.agent_core import AgentCore, EmsAgentConfig, PolicyLoadError
from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics
from hev_msgs_py.errors import ConversionError
from hev_msgs_py.params import make_validator
from hev_sim import configtools
from hev_sim.node_core import cli_overrides, event_source, take_all
from hev_sim.nodes.graph_runtime import unused_callback, declare_config, run_node

NODE_NAME = "ems_agent"
"""Default node name."""
JOIN_TIMEOUT_S = 0.05
"""Longest wait for a step's speed/accel after its battery message arrived, s."""
JOIN_POLL_S = 0.0002
"""Sleep between two takes while joining a step's messages, s."""


class EmsAgent(Node):
    """ROS wrapper of :class:`AgentCore`."""

    def __init__(self, overrides: dict | None = None) -> None:
        super().__init__(NODE_NAME)
        self.cfg: EmsAgentConfig = declare_config(self, EmsAgentConfig, overrides)
        self.core = AgentCore(self.cfg)
        self._validate = make_validator(configtools.parameter_specs(EmsAgentConfig))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        st = qos.STATE_QOS
        self.pub_cmd = self.create_publisher(topics.topic(topics.EMS_ENGINE_CMD).msg_type,
                                             topics.EMS_ENGINE_CMD, qos.COMMAND_QOS)
        # per-step entities: the battery message (published last) wakes the fast executor;
        # speed, accel and energy are taken from a node no executor spins
        self.io = Node(NODE_NAME + "_io", start_parameter_services=False)
        self.taken = Node(NODE_NAME + "_take", start_parameter_services=False)
        self.io.create_subscription(topics.topic(topics.VEHICLE_BATTERY).msg_type,
                                    topics.VEHICLE_BATTERY, self._on_battery, st)
        self.subs = {part: self.taken.create_subscription(topics.topic(name).msg_type, name,
                                                          unused_callback, st)
                     for part, name in (("speed", topics.VEHICLE_SPEED),
                                        ("accel", topics.VEHICLE_ACCEL),
                                        ("energy", topics.VEHICLE_ENERGY))}
        self.create_subscription(topics.topic(topics.EPISODE_EVENTS).msg_type,
                                 topics.EPISODE_EVENTS, self._on_event, qos.EVENTS_QOS)
        self.create_service(Trigger, "~/save_checkpoint", self._on_save)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.parts: dict[int, dict] = {}
        self.wall = {"join_s": 0.0, "act_s": 0.0, "total_s": 0.0}   # per-episode wall time
        self.get_logger().info(f"ems_agent ready: mode={self.cfg.mode}, "
                               f"policy={self.cfg.policy_path or '(fresh)'}")

    # -- parameters -----------------------------------------------------------------------
    def _on_set_parameters(self, params: list) -> SetParametersResult:
        """Validate, then apply ``policy_path`` (+ ``transfer_mode``) and ``explore`` live."""
        result = self._validate(params)
        if not result.successful:
            return result
        new = {p.name: p.value for p in params}
        fixed = sorted(set(new) - {"policy_path", "transfer_mode", "explore", "save_path"})
        if fixed:
            return SetParametersResult(successful=False, reason=f"parameters {fixed} are fixed at"
                                       " start-up; restart the node to change them")
        mode = new.get("transfer_mode", self.cfg.transfer_mode)
        if new.get("policy_path"):
            try:
                self.core.load_policy(new["policy_path"], mode)
            except PolicyLoadError as exc:
                self.get_logger().error(str(exc))
                return SetParametersResult(successful=False, reason=str(exc))
            self.get_logger().info(f"policy swapped to {new['policy_path']} ({mode})")
        changes = {k: v for k, v in new.items() if k in ("policy_path", "transfer_mode",
                                                         "explore", "save_path")}
        self.cfg = configtools.replace(self.cfg, **changes)
        self.core.cfg = self.cfg
        return SetParametersResult(successful=True)

    # -- topics ---------------------------------------------------------------------------
    def _join(self, step: int) -> dict | None:
        """Speed and accel messages of ``step`` (taken; waits up to JOIN_TIMEOUT_S for them)."""
        deadline = time.monotonic() + JOIN_TIMEOUT_S
        while True:
            for part in ("speed", "accel"):
                for msg in take_all(self.subs[part]):
                    if msg.header.frame_id.isdigit():
                        self.parts.setdefault(int(msg.header.frame_id), {})[part] = msg
            got = self.parts.pop(step, {})
            for old in [s for s in self.parts if s < step]:
                del self.parts[old]
            if len(got) == 2 or time.monotonic() > deadline:
                return got if len(got) == 2 else None
            self.parts[step] = got
            time.sleep(JOIN_POLL_S)

    def _on_battery(self, msg) -> None:
        try:
            step = cv.step_of(msg.header)
        except ConversionError as exc:
            self.get_logger().warn(f"ignored battery message: {exc}", throttle_duration_sec=1.0)
            return
        t0 = time.monotonic()
        self.drain_energy()                 # step k−1's outcome (and an episode's end) first
        got = self._join(step)
        self.wall["join_s"] += time.monotonic() - t0
        if got is None:
            self.get_logger().warn(f"step {step}: speed/accel never arrived; no command",
                                   throttle_duration_sec=1.0)
            return
        speed, accel = got["speed"].twist.linear.x, got["accel"].accel.linear.x
        try:
            power_w = self.core.act(step, msg.percentage, speed, accel)
        except ValueError as exc:
            self.get_logger().warn(f"step {step}: state rejected ({exc}); no command",
                                   throttle_duration_sec=1.0)
            return
        self.pub_cmd.publish(cv.engine_command_to_msg(cv.EngineCommand(
            step, cv.t_s_of(msg.header), power_w)))
        self.wall["act_s"] += time.monotonic() - t0
        if self.core.learner is not None:
            self.core.learn()                # gradient steps overlap with the sim's step
        self.wall["total_s"] += time.monotonic() - t0

    def drain_energy(self) -> None:
        """Hand every waiting energy report to the core (reward, transitions, updates)."""
        for msg in take_all(self.subs["energy"]):
            try:
                rep = cv.energy_from_msg(msg)
            except ConversionError as exc:
                self.get_logger().warn(f"ignored energy report: {exc}", throttle_duration_sec=1.0)
                continue
            self.core.on_energy(rep.step, rep.fuel_g, rep.power_batt_w, rep.soc, rep.power_eng_w,
                                rep.done)

    def _on_event(self, msg) -> None:
        try:
            event = cv.episode_event_from_msg(msg)
        except ConversionError:
            return
        if event_source(event) != "vehicle_sim":
            return
        if event.kind == "end":              # the core closed the episode on its done report
            self.drain_energy()
            if self.core.learner is not None:
                self.core.learn()
            ret = self.core.returns[-1] if self.core.returns else float("nan")
            self.get_logger().info(f"episode {event.episode} ({event.cycle}) return {ret:.2f}; "
                                   f"wall in callbacks {self.wall}")
            self.wall = dict.fromkeys(self.wall, 0.0)

    # -- services -------------------------------------------------------------------------
    def _on_save(self, _request, response):
        try:
            response.message = self.core.save(self.cfg.save_path)
            response.success = True
        except (PolicyLoadError, OSError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def poll(self) -> None:
        """Nothing periodic: the agent only reacts to states."""

    def _on_reset(self, _request, response):
        self.core.reset()
        self.parts.clear()
        response.success, response.message = True, "episode state and noise reset"
        return response


def main(argv: list[str] | None = None) -> int:
    """Console entry point: ``ems_agent [--flags] [--ros-args ...]`` (``--help`` needs no ROS)."""
    argv = list(sys.argv if argv is None else argv)
    overrides, ros_argv = cli_overrides(argv, EmsAgentConfig, NODE_NAME, __doc__)
    rclpy.init(args=ros_argv)
    try:
        node = EmsAgent(overrides)
        run_node(node, fast_timeout_s=0.01)
    except PolicyLoadError as exc:
        print(f"ems_agent: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
