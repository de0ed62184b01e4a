"""Graph nodes stop cleanly (exit 0) on SIGINT and on SIGTERM, also in the middle of stepping.

A signal only raises a flag (``graph_runtime.StopRequest``); the spin loop ends between two
iterations and the node destroys its executors and nodes before rclpy shuts down. Before that,
rclpy's asynchronous shutdown racing the spin thread ended a real-time vehicle_sim with SIGSEGV.
"""
from __future__ import annotations

import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from hev_msgs_py import qos, topics
from ros_helpers import ros_domain  # noqa: F401  (pytest fixture)
from helpers.graph import wait_graph_up

pytestmark = pytest.mark.ros
STEPS_BEFORE_STOP = 30
"""Energy reports seen before the signals (the nodes are mid-episode, timers firing)."""
SIGNALS = {"player": signal.SIGTERM, "vehicle_sim": signal.SIGINT, "ems_agent": signal.SIGTERM}
"""The signal each node gets: both kinds go through the same StopRequest flag."""


def _stop_with(proc, sig: signal.Signals, timeout_s: float = 20.0) -> int:
    proc.popen.send_signal(sig)
    return proc.popen.wait(timeout=timeout_s)


def test_realtime_graph_nodes_exit_zero_when_signalled_mid_episode(ros_domain):
    probe = ros_domain.node("probe")
    energy = ros_domain.collect(probe, DiagnosticArray, topics.VEHICLE_ENERGY,
                                qos.deep_qos(qos.STATE_QOS, 5000))
    procs = {"vehicle_sim": ros_domain.start(["-m", "hev_sim.nodes.vehicle_sim", "--mode",
                                              "realtime", "--rate", "20", "--cmd-timeout-s",
                                              "5.0"], name="vehicle_sim"),
             "ems_agent": ros_domain.start(["-m", "hev_ems_agent.nodes.ems_agent", "--mode",
                                            "train"], name="ems_agent")}
    wait_graph_up(ros_domain, probe)
    procs["player"] = ros_domain.start(["-m", "hev_sim.nodes.cycle_player", "--cycle", "NEDC",
                                        "--mode", "realtime", "--rate", "20"], name="player")
    ros_domain.spin_until(lambda: len(energy) >= STEPS_BEFORE_STOP, 120.0,
                          f"{STEPS_BEFORE_STOP} energy reports")
    codes = {name: _stop_with(procs[name], sig) for name, sig in SIGNALS.items()}
    outputs = {name: p.output()[-1500:] for name, p in procs.items()}
    assert codes == dict.fromkeys(SIGNALS, 0), (codes, outputs)
    assert not [name for name, out in outputs.items() if "Traceback" in out], outputs
