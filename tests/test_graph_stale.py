"""Stale inputs end in a counted fallback, never a hang: real-time commands older than
cmd_max_age_steps and an episode whose references stop (a forged n_steps)."""
from __future__ import annotations


import pytest
from std_msgs.msg import String

from hev_msgs_py import conversions as cv
from hev_msgs_py import topics
from hev_msgs_py.step_record import record_step
from ros_helpers import ros_domain  # noqa: F401  (pytest fixture)
from helpers.graph_faults import (GOOD_COMMAND_W, announce_episode, deep_history, fake_player,
                                  play_episode, raw_cmd, stream_references)

pytestmark = pytest.mark.ros
RATE = 2.0
"""Real-time factor: 500 ms per step (200 ms flaked twice in full-suite runs on 2 cores), so a
loaded machine answers the fake agent's steps within their deadline."""
N_STEPS, LAST_ANSWERED = 30, 9
"""Steps of the first episode; the fake agent answers steps 0..LAST_ANSWERED, then dies."""
MAX_AGE = 2
"""vehicle_sim cmd_max_age_steps (the default)."""


@pytest.mark.parametrize("fallback", ["constant", "hold"])
def test_dead_agent_in_realtime_falls_back_after_max_age_and_across_episodes(ros_domain,
                                                                              fallback):
    """With ``--fallback hold`` too (issue 24 item 13): the hold ends after cmd_max_age_steps,
    then fallback_power_eng_w (0 W) applies; it held the dead agent's command for 150+ steps."""
    probe, deep, pubs, energy = fake_player(ros_domain)
    events = ros_domain.collect(probe, String, topics.EPISODE_EVENTS, deep)

    def agent(msg):
        k = record_step(msg)
        if k <= LAST_ANSWERED and not ended():
            pubs[3].publish(raw_cmd(k, GOOD_COMMAND_W))
    probe.create_subscription(topics.topic(topics.VEHICLE_STEP).msg_type, topics.VEHICLE_STEP,
                              agent, deep_history(deep))
    sim = ros_domain.start(["-m", "hev_sim.nodes.vehicle_sim", "--mode", "realtime", "--rate",
                            str(RATE), "--cmd-max-age-steps", str(MAX_AGE), "--fallback",
                            fallback], name="vehicle_sim")

    def ended():
        return [e for e in map(cv.episode_event_from_msg, events.msgs)
                if e.kind == "end" and e.info.get("source") == "vehicle_sim"]
    play_episode(ros_domain, pubs, N_STEPS, lambda k: 5.0, 0.0)
    ros_domain.spin_until(lambda: len(ended()) == 1, 120.0, "end of episode 0")
    reps = [cv.energy_from_msg(m) for m in energy.msgs]
    flags = {r.step: r.extras["cmd_fallback"] for r in reps}
    power = {r.step: r.extras["power_eng_cmd_w"] for r in reps}
    assert sorted(flags) == list(range(N_STEPS))
    assert all(flags[k] == 0.0 and power[k] == GOOD_COMMAND_W for k in range(1, LAST_ANSWERED))
    stale = range(LAST_ANSWERED + MAX_AGE + 1, N_STEPS)
    assert all(flags[k] == 1.0 and power[k] == 0.0 for k in stale), flags
    counts = ended()[0].info["commands"]
    assert counts["fallback"] >= len(stale)
    assert "latest command" in sim.output() and "fallback" in sim.output()
    # the next episode: the dead agent's last command must not carry over the boundary
    n_before = len(energy)
    announce_episode(pubs[2], 1, "fake", 5, float(N_STEPS))
    stream_references(pubs, 5, lambda k: 5.0, 0.0, t0_s=float(N_STEPS))
    ros_domain.spin_until(lambda: len(ended()) == 2, 120.0, "end of episode 1")
    second = [cv.energy_from_msg(m) for m in energy.msgs[n_before:]]
    assert [r.extras["cmd_fallback"] for r in second] == [1.0] * 5
    assert "none this episode" in sim.output()
    assert sim.alive() and sim.stop() == 0


def test_episode_whose_references_stop_is_aborted_not_stalled(ros_domain):
    """A start announcing more steps than references arrive (a forged, in-bounds n_steps)."""
    probe, deep, pubs, energy = fake_player(ros_domain)
    events = ros_domain.collect(probe, String, topics.EPISODE_EVENTS, deep)
    probe.create_subscription(topics.topic(topics.VEHICLE_STEP).msg_type, topics.VEHICLE_STEP,
                              lambda m: pubs[3].publish(raw_cmd(record_step(m), GOOD_COMMAND_W)),
                              deep_history(deep))
    sim = ros_domain.start(["-m", "hev_sim.nodes.vehicle_sim", "--ref-timeout-s", "2",
                            "--cmd-timeout-s", "5"], name="vehicle_sim")
    announced, streamed = 1000, 6
    for pub in pubs:
        ros_domain.wait_for_match(pub, 1, timeout_s=60.0)
    announce_episode(pubs[2], 0, "forged", announced, 0.0)
    stream_references(pubs, streamed, lambda k: 5.0, 0.0)

    def ended():
        return [e for e in map(cv.episode_event_from_msg, events.msgs)
                if e.kind == "end" and e.info.get("source") == "vehicle_sim"]
    ros_domain.spin_until(ended, 120.0, "the aborted episode's end event")
    (end,) = ended()
    assert end.info["steps_done"] == streamed and end.info["n_steps"] == announced
    assert "no reference for step 6" in end.info["aborted"]
    assert "aborted" in sim.output() and sim.alive()
