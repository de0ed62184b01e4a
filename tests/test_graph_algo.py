"""The ems_agent node trains TD3 online through the graph (``algo:=td3``), three processes."""
from __future__ import annotations

import copy

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import String
from std_srvs.srv import Trigger

from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics
from hev_sim.envs.reward import RewardConfig, paper_reward
from ros_helpers import ros_domain  # noqa: F401  (pytest fixture)
from helpers.graph import SIM, wait_graph_up

pytestmark = pytest.mark.ros
EPISODES = 2
"""Short ECE-15 episodes (195 steps each)."""
TIMEOUT_S = 120.0
"""Bound for the whole run on a loaded 2-core machine (typ. 10-20 s)."""
AGENT_FLAGS = {"algo": "td3", "seed": 3, "ddpg.learning_starts": 50,
               "ddpg.hidden_sizes": "32,16", "td3.policy_delay": 2, "reward.beta": 300.0}
"""The node's settings: TD3 on small nets, a reward other than the default."""
RETURN_RTOL = 1e-9
"""The graph replays the in-process lock-step loop exactly (same transitions, same order)."""


def _inprocess_returns() -> list[float]:
    from hev_ems_agent.agent_core import AgentCore, EmsAgentConfig, run_lockstep
    from hev_sim import configtools
    from hev_sim.nodes.core import SimCore, VehicleSimConfig
    from hev_sim.nodes.reference import load_reference
    cfg = configtools.from_dict(EmsAgentConfig, {"mode": "train", **AGENT_FLAGS})
    return run_lockstep(AgentCore(cfg), SimCore(VehicleSimConfig()), load_reference("ECE15"),
                        EPISODES)


def test_node_trains_td3_like_the_inprocess_loop_and_saves_it(ros_domain, tmp_path):
    want = _inprocess_returns()
    probe = ros_domain.node("probe")
    deep = copy.copy(qos.STATE_QOS)
    deep.depth = 5000
    energy = ros_domain.collect(probe, DiagnosticArray, topics.VEHICLE_ENERGY, deep)
    events = ros_domain.collect(probe, String, topics.EPISODE_EVENTS, qos.EVENTS_QOS)
    save = tmp_path / "td3.pt"
    flags = [a for k, v in AGENT_FLAGS.items() for a in ("--" + k.replace("_", "-"), str(v))]
    ros_domain.start(["-m", "hev_ems_agent.nodes.ems_agent", "--mode", "train", *flags,
                      "--save-path", str(save)], name="ems_agent")
    ros_domain.start(SIM, name="vehicle_sim")
    wait_graph_up(ros_domain, probe)
    ros_domain.start(["-m", "hev_sim.nodes.cycle_player", "--cycle", "ECE15",
                      "--loops", str(EPISODES)], name="player")

    def ends():
        return [e for e in map(cv.episode_event_from_msg, events.msgs)
                if e.kind == "end" and e.info.get("source") == "vehicle_sim"]
    ros_domain.spin_until(lambda: len(ends()) >= EPISODES, TIMEOUT_S, f"{EPISODES} episodes")
    ros_domain.spin_until(lambda: len(energy) >= EPISODES * 195, 10.0, "all energy reports")
    reward = RewardConfig(beta=AGENT_FLAGS["reward.beta"])
    by_ep: dict[int, float] = {}
    for m in energy.msgs:
        rep = cv.energy_from_msg(m)
        r, _ = paper_reward(rep.fuel_g, rep.power_batt_w, rep.soc, 1.0, reward)
        by_ep[rep.episode] = by_ep.get(rep.episode, 0.0) + float(r)
    returns = [by_ep[e] for e in sorted(by_ep)]
    assert returns == pytest.approx(want, rel=RETURN_RTOL)
    client = probe.create_client(Trigger, "ems_agent/save_checkpoint")
    assert client.wait_for_service(timeout_sec=10.0)
    fut = client.call_async(Trigger.Request())
    ros_domain.spin_until(fut.done, 10.0, "save_checkpoint reply")
    assert fut.result().success, fut.result().message
    from hev_ems_agent.checkpoint import load_checkpoint
    weights, meta = load_checkpoint(save)
    assert meta["algo"] == "td3" and meta["td3"]["policy_delay"] == 2
    assert meta["reward"]["beta"] == AGENT_FLAGS["reward.beta"]      # the node's own reward
    assert "critic2.out.weight" in weights and meta["steps"] == EPISODES * 195
