"""A hand-made cycle_player + agent for the vehicle_sim fault tests (bad commands, stale agents)."""
from __future__ import annotations

import json

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
from std_msgs.msg import String

from hev_msgs_py import conversions as cv
from hev_msgs_py import qos, topics
from hev_msgs_py.stamps import set_header


GOOD_COMMAND_W = 10_000.0


def deep_history(profile):
    return qos.deep_qos(profile, 5000)


def raw_cmd(step: int, power_w: float) -> DiagnosticArray:
    """An engine command built by hand (the conversions refuse NaN, a buggy agent might not)."""
    msg = DiagnosticArray(status=[DiagnosticStatus(
        name=cv.COMMAND_STATUS_NAME, values=[KeyValue(key="power_eng_w", value=repr(power_w))])])
    set_header(msg.header, step, float(step))
    return msg


def fake_player(ros_domain):
    """A probe node standing in for cycle_player and ems_agent: (probe, deep QoS, publishers of
    speed refs, accel refs, events, commands, and the collector of vehicle/energy)."""
    probe = ros_domain.node("cycle_player")   # the sim takes starts only from a node so named
    deep = deep_history(qos.STATE_QOS)
    pubs = (probe.create_publisher(TwistStamped, topics.CYCLE_SPEED_REF, deep),
            probe.create_publisher(AccelStamped, topics.CYCLE_ACCEL_REF, deep),
            probe.create_publisher(String, topics.EPISODE_EVENTS, qos.EVENTS_QOS),
            probe.create_publisher(DiagnosticArray, topics.EMS_ENGINE_CMD, qos.COMMAND_QOS))
    energy = ros_domain.collect(probe, DiagnosticArray, topics.VEHICLE_ENERGY, deep)
    return probe, deep, pubs, energy


def announce_episode(pub_events, episode: int, cycle: str, n_steps: int, t_s: float) -> None:
    """Publish the cycle_player's start event of an episode (1 s steps)."""
    pub_events.publish(String(data=json.dumps({"kind": "start", "episode": episode, "cycle": cycle,
                                               "n_steps": n_steps, "t_s": t_s,
                                               "info": {"source": "cycle_player", "dt_s": 1.0}})))


def stream_references(pubs, n_steps: int, speed_mps, accel_mps2: float, t0_s: float = 0.0) -> None:
    """Publish steps 0..n_steps−1 of speed ``speed_mps(k)`` and accel refs, stamped t0_s + k."""
    pub_speed, pub_accel = pubs[0], pubs[1]
    for k in range(n_steps):
        twist, accel = TwistStamped(), AccelStamped()
        set_header(twist.header, k, t0_s + k)
        set_header(accel.header, k, t0_s + k)
        twist.twist.linear.x, accel.accel.linear.x = speed_mps(k), accel_mps2
        pub_accel.publish(accel)
        pub_speed.publish(twist)


def play_episode(ros_domain, pubs, n_steps: int, speed_mps, accel_mps2: float) -> None:
    """Once the sim matched every publisher: announce a 'fake' episode, stream its references."""
    for pub in pubs:                                         # volatile topics: match first
        ros_domain.wait_for_match(pub, 1, timeout_s=30.0)
    announce_episode(pubs[2], 0, "fake", n_steps, 0.0)
    stream_references(pubs, n_steps, speed_mps, accel_mps2)
