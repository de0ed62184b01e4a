"""Bad input and a crashing agent: the sim rejects/clamps, logs, falls back and keeps running."""
from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, TwistStamped
from std_msgs.msg import String

from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics
from hev_msgs_py.step_record import record_step
from hev_msgs_py.validation import inputs_from_msg
from ros_helpers import ros_domain  # noqa: F401  (pytest fixture)
from helpers.graph import SIM, wait_graph_up, write_checkpoint
from helpers.graph_faults import (GOOD_COMMAND_W, deep_history, fake_player, play_episode,
                                   raw_cmd)

pytestmark = pytest.mark.ros
N_STEPS = 20
"""Steps of the hand-made episode of the bad-input test."""
BAD_COMMANDS = {0: float("nan"), 1: -5000.0, 2: 1e9, 3: float("inf")}
"""Step → command the fake agent sends (all others: GOOD_COMMAND_W)."""
NAN_SPEED_STEP = 5
"""Step whose reference speed is NaN."""
DEAD_AGENT_TIMEOUT_S = 0.5
"""cmd_timeout_s of the killed-agent test: short, so the dead agent's steps pass quickly; a step a
live agent missed under load only adds to the fallback count, which is bounded from below."""


def test_bad_commands_and_states_are_rejected_or_clamped(ros_domain):
    probe, deep, pubs, energy = fake_player(ros_domain)
    pub_cmd = pubs[3]
    speeds = ros_domain.collect(probe, TwistStamped, topics.VEHICLE_SPEED, deep)
    ros_domain.collect(probe, AccelStamped, topics.VEHICLE_ACCEL, deep)
    diags = ros_domain.collect(probe, DiagnosticArray, topics.DIAGNOSTICS,
                               deep_history(qos.DIAGNOSTICS_QOS))
    step_type = topics.topic(topics.VEHICLE_STEP).msg_type
    probe.create_subscription(step_type, topics.VEHICLE_STEP, lambda m: pub_cmd.publish(
        raw_cmd(record_step(m), BAD_COMMANDS.get(record_step(m), GOOD_COMMAND_W))), deep)
    sim = ros_domain.start(SIM, name="vehicle_sim")         # 5 s timeout: no load fallback
    play_episode(ros_domain, pubs, N_STEPS,
                  lambda k: float("nan") if k == NAN_SPEED_STEP else 5.0 + 0.5 * k, 0.5)
    ros_domain.spin_until(lambda: len(energy) >= N_STEPS, 60.0, f"{N_STEPS} energy reports")
    reps = {r.step: r for r in map(cv.energy_from_msg, energy.msgs)}
    assert sorted(reps) == list(range(N_STEPS))
    assert reps[0].extras["cmd_fallback"] == 1.0 and reps[0].extras["power_eng_cmd_w"] == 0.0
    assert reps[1].extras["cmd_fallback"] == 0.0 and reps[1].extras["power_eng_cmd_w"] == 0.0
    assert reps[2].extras["power_eng_cmd_w"] == pytest.approx(56e3)
    assert reps[3].extras["cmd_fallback"] == 1.0
    assert reps[4].extras["power_eng_cmd_w"] == GOOD_COMMAND_W
    v = {cv.step_of(m.header): m.twist.linear.x for m in speeds.msgs}
    assert v[NAN_SPEED_STEP] == v[NAN_SPEED_STEP - 1], "NaN reference must hold the last speed"
    assert all(map(lambda r: r.soc == r.soc, reps.values()))
    assert sim.alive()

    def counts(topic: str) -> dict:
        got: dict = {}
        for msg in diags.msgs:
            got.update(inputs_from_msg(msg))
        return got.get("vehicle_sim", {}).get(topic, {})
    # every bad input is counted on diagnostics (log lines are rate-limited, so not asserted
    # beyond the first): NaN and inf commands rejected, −5 kW and 1e9 W clamped, the NaN speed
    ros_domain.spin_until(lambda: (counts(topics.EMS_ENGINE_CMD).get("rejected"),
                                   counts(topics.EMS_ENGINE_CMD).get("clamped")) == (2, 2)
                          and counts(topics.CYCLE_SPEED_REF).get("rejected") == 1,
                          30.0, "vehicle_sim's input counts")
    assert "rejected" in sim.output()          # the first bad message is always logged


def test_killed_agent_leaves_sim_on_fallback_and_graph_recovers(ros_domain, tmp_path):
    ckpt = write_checkpoint(tmp_path / "agent.pt", seed=5)
    probe = ros_domain.node("probe")
    energy = ros_domain.collect(probe, DiagnosticArray, topics.VEHICLE_ENERGY,
                                deep_history(qos.STATE_QOS))
    events = ros_domain.collect(probe, String, topics.EPISODE_EVENTS, qos.EVENTS_QOS)
    agent_cmd = ["-m", "hev_ems_agent.nodes.ems_agent", "--policy-path", str(ckpt)]
    agent = ros_domain.start(agent_cmd, name="ems_agent")
    sim = ros_domain.start(["-m", "hev_sim.nodes.vehicle_sim", "--cmd-timeout-s",
                            str(DEAD_AGENT_TIMEOUT_S)], name="vehicle_sim")
    wait_graph_up(ros_domain, probe)
    ros_domain.start(["-m", "hev_sim.nodes.cycle_player", "--cycle", "NEDC"], name="player")

    def fallbacks():
        return [cv.energy_from_msg(m).extras["cmd_fallback"] for m in energy.msgs]
    ros_domain.spin_until(lambda: len(energy) >= 100, 120.0, "100 steps")
    agent.popen.kill()                                       # a crash, not a clean shutdown
    agent.popen.wait(timeout=10)
    ros_domain.spin_until(lambda: sum(fallbacks()[-10:]) == 10, 30.0, "10 fallback steps")
    n_dead = len(energy)
    assert sim.alive()
    ros_domain.start(agent_cmd, name="ems_agent_restarted")
    ros_domain.spin_until(lambda: len(energy) > n_dead and fallbacks()[-1] == 0.0, 180.0,
                          "commands from the restarted agent")     # start-up: torch import

    def ended():
        return [e for e in map(cv.episode_event_from_msg, events.msgs)
                if e.kind == "end" and e.info.get("source") == "vehicle_sim"]
    ros_domain.spin_until(ended, 120.0, "episode end")
    counts = ended()[0].info["commands"]
    assert counts["fallback"] >= 10 and counts["ok"] >= 100 + 100
    assert sum(counts.values()) == 1180
    assert sim.alive()


def test_step0_handshake_waits_for_a_late_agent_instead_of_falling_back(ros_domain):
    """The agent ignores the first step-0 state (a lost reply / warming up): no fallback."""
    probe, deep, pubs, energy = fake_player(ros_domain)
    seen = []

    def late_agent(msg):
        k = record_step(msg)
        seen.append(k)
        if seen.count(0) > 1 or k > 0:                   # the first step-0 state goes unanswered
            pubs[3].publish(raw_cmd(k, GOOD_COMMAND_W))
    probe.create_subscription(topics.topic(topics.VEHICLE_STEP).msg_type, topics.VEHICLE_STEP,
                              late_agent, deep)
    sim = ros_domain.start(SIM, name="vehicle_sim")   # re-sends step 0 after cmd_timeout_s
    n_steps = 3
    play_episode(ros_domain, pubs, n_steps, lambda k: 5.0, 0.0)
    ros_domain.spin_until(lambda: len(energy) >= n_steps, 60.0, f"{n_steps} energy reports")
    reps = [cv.energy_from_msg(m) for m in energy.msgs]
    assert seen[:2] == [0, 0], "step 0 must be re-sent while unanswered"
    assert [r.extras["cmd_fallback"] for r in reps] == [0.0] * n_steps
    assert [r.extras["power_eng_cmd_w"] for r in reps] == [GOOD_COMMAND_W] * n_steps
    assert "re-sending" in sim.output() and sim.alive()
