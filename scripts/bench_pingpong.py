#!/usr/bin/env python3
"""The rclpy ceiling of a lock-step graph: a bare ping-pong between two processes.

    .venv/bin/python scripts/bench_pingpong.py --round-trips 2000

The pinger publishes a ``vehicle/step``-shaped record (``std_msgs/Float64MultiArray``, built by
``hev_msgs_py.step_record``) on ``STATE_QOS``; the ponger answers each with a prebuilt engine
command (``diagnostic_msgs/DiagnosticArray``, ``COMMAND_QOS``) carrying the step; the pinger
waits for it and sends the next. Same message types, QoS, domain settings and per-step spin
path (``hev_msgs_py.compat_rclpy.subscription_waiter``) as the graph's vehicle_sim ⇄ ems_agent
exchange, with nothing else: no model, no policy, no validation, no other topic. Its round
trips per second bound the graph's lock-step steps per second (scripts/bench_graph.py prints
the graph's share of it). Both sides are child processes on a private domain.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_graph import STARTUP_TIMEOUT_S, _test_helper  # noqa: E402

PING, PONG = "bench/ping", "bench/pong"
"""Topics of the ping-pong (relative, on the private domain)."""
WARMUP = 200
"""Round trips run before timing (discovery, first-message allocations)."""
RESULT = re.compile(r"PINGPONG (\{.*\})")
"""The pinger's result line."""


def _node(name: str):
    import rclpy
    from rclpy.node import Node
    rclpy.init()
    return Node(name, start_parameter_services=False)


def pong() -> None:
    """Child: answer every ping with its step in a prebuilt command (until SIGINT)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray
    from hev_msgs_py import conversions as cv, qos
    from hev_msgs_py.compat_rclpy import subscription_waiter
    node = _node("bench_pong")
    pub = node.create_publisher(DiagnosticArray, PONG, qos.COMMAND_QOS)
    cmd = cv.engine_command_to_msg(cv.EngineCommand(0, 0.0, 1000.0))

    def on_ping(msg) -> None:
        cmd.header.frame_id = str(int(msg.data[0]))          # echo the step, as the agent does
        pub.publish(cmd)
    node.create_subscription(Float64MultiArray, PING, on_ping, qos.STATE_QOS)
    waiter = subscription_waiter(node)
    try:
        while True:
            waiter.spin_once(0.01)
    except KeyboardInterrupt:
        pass


def ping(round_trips: int) -> None:
    """Child: time ``round_trips`` lock-step round trips; print ``PINGPONG {json}``."""
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray
    from hev_msgs_py import conversions as cv, qos
    from hev_msgs_py.compat_rclpy import subscription_waiter
    from hev_msgs_py.step_record import step_record_to_msg
    node = _node("bench_ping")
    pub = node.create_publisher(Float64MultiArray, PING, qos.STATE_QOS)
    got = []
    node.create_subscription(DiagnosticArray, PONG, lambda m: got.append(m), qos.COMMAND_QOS)
    waiter = subscription_waiter(node)
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while (pub.get_subscription_count() < 1 or node.count_publishers(PONG) < 1) \
            and time.monotonic() < deadline:
        waiter.spin_once(0.05)
    times = []
    for k in range(WARMUP + round_trips):
        t0 = time.perf_counter()
        pub.publish(step_record_to_msg(cv.VehicleState(k, float(k), 10.0, 0.3, 0.6, 200.0, 5.0)))
        while not got:
            waiter.spin_once(1.0)
        got.clear()
        if k >= WARMUP:
            times.append(time.perf_counter() - t0)
    times.sort()
    print("PINGPONG " + json.dumps({"round_trips_per_s": len(times) / sum(times),
                                    "median_ms": 1e3 * times[len(times) // 2],
                                    "p99_ms": 1e3 * times[int(0.99 * len(times))]}), flush=True)


def pingpong_rate(round_trips: int) -> dict:
    """Run ponger and pinger as child processes on a private domain; the pinger's figures."""
    import tempfile
    RosDomain = _test_helper("ros_helpers.py").RosDomain
    here = str(Path(__file__).resolve())
    code = ("import runpy, sys; sys.argv = [{!r}, '--role', {!r}, '--round-trips', {!r}]; "
            "runpy.run_path({!r}, run_name='__main__')")
    with RosDomain(Path(tempfile.mkdtemp(prefix="hev_bench_pingpong_"))) as dom:
        dom.start(["-c", code.format(here, "pong", str(round_trips), here)], name="pong")
        pinger = dom.start(["-c", code.format(here, "ping", str(round_trips), here)], name="ping")
        match = pinger.wait_for_output(RESULT.pattern, STARTUP_TIMEOUT_S + 120)
    return json.loads(match.group(1))


def _graph_messages() -> dict:
    """One step's messages of the graph, built as the nodes build them: {name: (type, msg)}."""
    from hev_msgs_py import conversions as cv
    from hev_msgs_py.step_record import step_record_to_msg
    state = cv.VehicleState(7, 7.0, 10.0, 0.3, 0.6, 200.0, 5.0)
    report = cv.EnergyReport(step=6, t_s=6.0, fuel_rate_g_s=1.2, fuel_g=1.2, power_batt_w=900.0,
                             power_eng_w=20000.0, soc=0.6, limit_flags=0, episode=0, done=False,
                             extras={"power_eng_cmd_w": 20000.0, "current_batt_a": 5.0,
                                     "voltage_batt_v": 200.0, "cmd_fallback": 0.0})
    speed, accel, batt = cv.vehicle_state_to_msgs(state)
    msgs = {"vehicle/step": step_record_to_msg(state, report), "vehicle/speed": speed,
            "vehicle/accel": accel, "vehicle/battery": batt,
            "vehicle/energy": cv.energy_to_msg(report), "/clock": cv.clock_msg(7.0),
            "ems/engine_cmd": cv.engine_command_to_msg(cv.EngineCommand(7, 7.0, 20000.0))}
    return {name: (type(m), m) for name, m in msgs.items()}


def breakdown(n: int = 2000) -> dict:
    """CPU time (this thread's clock, so other processes' load does not count) per message of
    each per-step topic: publish (serialise + DDS write, one subscriber matched) and receive
    (wait set + take + deserialise + callback), two nodes in one process. µs per message."""
    import rclpy
    from rclpy.node import Node
    from hev_msgs_py import qos
    from hev_msgs_py.compat_rclpy import subscription_waiter
    rclpy.init()
    out = {}
    for name, (msg_type, msg) in _graph_messages().items():
        tx = Node("bench_tx", start_parameter_services=False)
        rx = Node("bench_rx", start_parameter_services=False)
        got = []
        topic = "bench/" + name.strip("/").replace("/", "_")
        pub = tx.create_publisher(msg_type, topic, qos.deep_qos(qos.STATE_QOS, n))
        rx.create_subscription(msg_type, topic, lambda m: got.append(1),
                               qos.deep_qos(qos.STATE_QOS, n))
        waiter = subscription_waiter(rx)
        while pub.get_subscription_count() < 1:
            waiter.spin_once(0.01)
        t0 = time.thread_time()
        for _ in range(n):
            pub.publish(msg)
        t_pub = time.thread_time() - t0
        time.sleep(0.2)                                      # let every sample arrive
        t0 = time.thread_time()
        while len(got) < n:
            waiter.spin_once(1.0)
        out[name] = {"publish_us": 1e6 * t_pub / n, "receive_us": 1e6 * (time.thread_time() - t0) / n}
        waiter.shutdown()
        tx.destroy_node()
        rx.destroy_node()
    rclpy.try_shutdown()
    return out


def main(argv: list[str] | None = None) -> int:
    """Run one side (``--role``) or the whole ping-pong (default) and print its figures."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--role", choices=["both", "ping", "pong"], default="both")
    p.add_argument("--round-trips", type=int, default=2000)
    p.add_argument("--breakdown", action="store_true",
                   help="instead: CPU µs per publish / receive of each per-step graph message")
    args = p.parse_args(argv)
    if args.breakdown:
        for name, row in breakdown().items():
            print(f"{name:16s} publish {row['publish_us']:6.1f} µs  receive {row['receive_us']:6.1f} µs")
        return 0
    if args.role == "pong":
        pong()
    elif args.role == "ping":
        ping(args.round_trips)
    else:
        print(json.dumps(pingpong_rate(args.round_trips)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
