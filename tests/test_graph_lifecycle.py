"""Managed nodes: vehicle_sim_managed and ems_agent_managed driven through the real
lifecycle_msgs services from this (another) process, on a private domain."""
from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from std_msgs.msg import Float64MultiArray, String

from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics
from ros_helpers import ros_domain  # noqa: F401  (pytest fixture)
from helpers.graph import sim_events, write_checkpoint

pytestmark = pytest.mark.ros
AGENT = "hev_ems_agent.nodes.ems_agent_managed"
SIM = "hev_sim.nodes.vehicle_sim_managed"
PLAYER = "hev_sim.nodes.cycle_player"
CYCLE, N_STEPS = "ECE15", 195
CMD_TIMEOUT_S = 0.3
"""The sim's command timeout here: short, so the fallback steps of an inactive agent come fast."""
SERVICE_TIMEOUT_S = 30.0


class Lifecycle:
    """Client of one node's ``change_state`` / ``get_state`` services."""

    def __init__(self, dom, probe, node: str) -> None:
        self.dom, self.node = dom, node
        self.change = probe.create_client(ChangeState, f"/{node}/change_state")
        self.get = probe.create_client(GetState, f"/{node}/get_state")
        dom.spin_until(lambda: self.change.service_is_ready() and self.get.service_is_ready(),
                       SERVICE_TIMEOUT_S, f"{node}'s lifecycle services")

    def _call(self, client, request):
        fut = client.call_async(request)
        self.dom.spin_until(fut.done, SERVICE_TIMEOUT_S, f"{self.node} {type(request).__name__}")
        return fut.result()

    def state(self) -> str:
        """Label of the node's current state."""
        return self._call(self.get, GetState.Request()).current_state.label

    def go(self, transition_id: int) -> bool:
        """Trigger a transition; its success flag."""
        req = ChangeState.Request()
        req.transition.id = transition_id
        return self._call(self.change, req).success


def test_lifecycle_transitions_gate_the_graph(ros_domain, tmp_path):
    ckpt = write_checkpoint(tmp_path / "a.pt", seed=1)
    probe = ros_domain.node("probe")
    cmds = ros_domain.collect(probe, DiagnosticArray, topics.EMS_ENGINE_CMD,
                              qos.deep_qos(qos.COMMAND_QOS, 5000))
    energy = ros_domain.collect(probe, DiagnosticArray, topics.VEHICLE_ENERGY,
                                qos.deep_qos(qos.STATE_QOS, 5000))
    steps = ros_domain.collect(probe, Float64MultiArray, topics.VEHICLE_STEP,
                               qos.deep_qos(qos.STATE_QOS, 5000))
    events = ros_domain.collect(probe, String, topics.EPISODE_EVENTS, qos.EVENTS_QOS)
    agent_p = ros_domain.start(["-m", AGENT, "--policy-path", str(ckpt)], name="agent")
    sim_p = ros_domain.start(["-m", SIM, "--cmd-timeout-s", str(CMD_TIMEOUT_S),
                              "--agent-wait-s", "0.5"], name="sim")
    agent, sim = Lifecycle(ros_domain, probe, "ems_agent"), Lifecycle(ros_domain, probe,
                                                                       "vehicle_sim")
    assert agent.state() == sim.state() == "unconfigured"
    assert probe.count_publishers(topics.EMS_ENGINE_CMD) == 0, "topics before configure"
    assert agent.go(Transition.TRANSITION_CONFIGURE) and sim.go(Transition.TRANSITION_CONFIGURE)
    assert agent.state() == sim.state() == "inactive"
    assert "configured" in agent_p.wait_for_output("configured", 10.0).group(0)
    ros_domain.wait_for_publishers(probe, topics.EMS_ENGINE_CMD, 1, timeout_s=30.0)
    ros_domain.wait_for_publishers(probe, topics.VEHICLE_STEP, 1, timeout_s=30.0)
    ros_domain.spin_for(0.5)
    ros_domain.start(["-m", PLAYER, "--cycle", CYCLE], name="player")
    ros_domain.spin_for(2.0)
    assert not steps.msgs and not sim_events(events, "start"), "an inactive sim stepped"
    assert sim.go(Transition.TRANSITION_ACTIVATE)         # the sim runs; the agent does not
    ros_domain.spin_until(lambda: len(steps) >= 3, 30.0, "the sim's first steps")
    assert not cmds.msgs, "an inactive agent published a command"
    assert agent.go(Transition.TRANSITION_ACTIVATE) and agent.state() == "active"
    ros_domain.spin_until(lambda: len(cmds) >= 40, 60.0, "40 commands")
    assert agent.go(Transition.TRANSITION_DEACTIVATE) and agent.state() == "inactive"
    ros_domain.spin_for(0.3)
    n_cmds, n_steps = len(cmds), len(steps)
    ros_domain.spin_until(lambda: len(steps) >= n_steps + 3, 30.0, "steps on the fallback")
    assert len(cmds) == n_cmds, "a deactivated agent kept commanding"
    last_cmd = max(cv.engine_command_from_msg(m).step for m in cmds.msgs)
    held = [cv.energy_from_msg(m) for m in energy.msgs]
    assert all(r.extras["cmd_fallback"] == 1.0 for r in held if r.step > last_cmd + 1)
    assert agent.go(Transition.TRANSITION_ACTIVATE)
    ros_domain.spin_until(lambda: sim_events(events, "end"), 120.0, f"{CYCLE} end")
    (end,) = sim_events(events, "end")
    counts = end.info["commands"]
    assert counts["ok"] + counts["fallback"] == N_STEPS and counts["rejected"] == 0
    assert counts["fallback"] >= 4 and counts["ok"] >= 40
    assert agent.go(Transition.TRANSITION_DEACTIVATE) and agent.go(Transition.TRANSITION_CLEANUP)
    assert agent.state() == "unconfigured"
    ros_domain.spin_until(lambda: probe.count_publishers(topics.EMS_ENGINE_CMD) == 0, 30.0,
                          "the agent's command publisher to go with cleanup")
    assert agent.go(Transition.TRANSITION_CONFIGURE), "configure again after cleanup"
    assert agent.go(Transition.TRANSITION_INACTIVE_SHUTDOWN)
    assert sim.go(Transition.TRANSITION_ACTIVE_SHUTDOWN)
    assert agent_p.wait(30.0) == 0 and sim_p.wait(30.0) == 0


def test_configure_fails_with_the_reason_on_a_bad_policy(ros_domain, tmp_path):
    bad = write_checkpoint(tmp_path / "bad.pt", seed=2)
    bad.write_bytes(b"not a torch file")
    probe = ros_domain.node("probe")
    proc = ros_domain.start(["-m", AGENT, "--policy-path", str(bad)], name="agent")
    agent = Lifecycle(ros_domain, probe, "ems_agent")
    assert not agent.go(Transition.TRANSITION_CONFIGURE)
    assert agent.state() == "unconfigured"
    line = proc.wait_for_output(r"configure failed: .*", 10.0).group(0)
    assert str(bad) in line and "rejected" in line
    ros_domain.spin_for(0.5)
    assert probe.count_publishers(topics.EMS_ENGINE_CMD) == 0
    assert not agent.go(Transition.TRANSITION_ACTIVATE), "activate without configure"
    assert agent.go(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert proc.wait(30.0) == 0
