"""Smoke test: a signal in the middle of an episode, every graph node exits 0, no traceback.

vehicle_sim once exited 1 on SIGINT (rclpy's signal handler shut the context down while the spin
thread was inside ``take_message``: ``RuntimeError``/``RCLError``) and a real-time one died of
SIGSEGV; the nodes now take SIGINT and SIGTERM as a flag their spin loop polls
(:class:`hev_msgs_py.nodes.runtime.StopRequest`). Where the signal lands cannot be forced here, so
the stop path itself is unit-tested with the signal injected at each place it can land
(tests/test_node_signals.py); this test checks that the real nodes use it, one graph per mode
(lock-step: SIGINT to all three; real time, whose timer callbacks run on the per-step executor:
SIGTERM to the player and the agent, SIGINT to the sim). Each graph costs ~40 s under load.
"""
from __future__ import annotations

import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from hev_msgs_py import qos, topics
from ros_helpers import ros_domain  # noqa: F401  (pytest fixture)
from helpers.graph import SIM, wait_graph_up, write_checkpoint

pytestmark = pytest.mark.ros
STEPS_BEFORE_SIGINT = 50
"""Energy reports seen before the signal: the graph is mid-episode and every node busy."""
TIMEOUT_S = 120.0
"""Generous bound for start-up and the first steps on a loaded 2-core machine."""
EXIT_TIMEOUT_S = 30.0
"""Bound for a node to exit after SIGINT (typ. < 1 s)."""
ROUNDS = 1
"""Graphs started and interrupted per mode (raise it to hunt the race: ~40 s per round)."""
MODE_FLAGS = {"lockstep": [], "realtime": ["--mode", "realtime", "--rate", "20"]}
"""vehicle_sim / cycle_player flags per mode (real time: 50 ms per 1 s step)."""
SIGNALS = {"lockstep": {}, "realtime": {"cycle_player": signal.SIGTERM,
                                       "ems_agent": signal.SIGTERM}}
"""Signal per node and mode where it is not SIGINT (both go through the same flag)."""


@pytest.mark.parametrize("mode", sorted(MODE_FLAGS))
def test_sigint_mid_episode_exits_every_node_cleanly(ros_domain, tmp_path, mode):
    ckpt = write_checkpoint(tmp_path / "agent.pt", seed=6)
    probe = ros_domain.node("probe")
    energy = ros_domain.collect(probe, DiagnosticArray, topics.VEHICLE_ENERGY,
                                qos.deep_qos(qos.STATE_QOS, 5000))
    for rnd in range(ROUNDS):
        n_before = len(energy)
        procs = {
            "ems_agent": ros_domain.start(["-m", "hev_ems_agent.nodes.ems_agent",
                                           "--policy-path", str(ckpt)], name=f"ems_agent{rnd}"),
            "vehicle_sim": ros_domain.start([*SIM, *MODE_FLAGS[mode]], name=f"vehicle_sim{rnd}"),
        }
        wait_graph_up(ros_domain, probe, timeout_s=TIMEOUT_S)
        procs["cycle_player"] = ros_domain.start(
            ["-m", "hev_sim.nodes.cycle_player", "--cycle", "NEDC", *MODE_FLAGS[mode]],
            name=f"player{rnd}")
        ros_domain.spin_until(lambda: len(energy) - n_before >= STEPS_BEFORE_SIGINT, TIMEOUT_S,
                              f"{STEPS_BEFORE_SIGINT} steps of round {rnd}")
        assert all(p.alive() for p in procs.values()), "a node ended before the signal"
        for name, proc in procs.items():
            proc.send(SIGNALS[mode].get(name, signal.SIGINT))
        codes = {name: proc.wait(EXIT_TIMEOUT_S) for name, proc in procs.items()}
        outputs = {name: proc.output() for name, proc in procs.items()}
        assert codes == dict.fromkeys(procs, 0), (codes, {n: o[-2000:] for n, o in outputs.items()})
        assert not [n for n, o in outputs.items() if "Traceback" in o], outputs
        for proc in procs.values():
            proc.stop()                    # closes the log; the processes have exited
        ros_domain.spin_for(0.5)           # the old endpoints leave the graph before the next round
