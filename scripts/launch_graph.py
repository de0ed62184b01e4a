#!/usr/bin/env python3
"""Start the whole hev-ems graph as separate processes with one command (no ros2 launch needed).

    .venv/bin/python scripts/launch_graph.py --cycle NEDC --checkpoint runs/a/agent.pt
    .venv/bin/python scripts/launch_graph.py --cycle UDDS --agent-mode train --loops 5 \\
        --namespace /car2 --record --bag bags/udds_train

Starts (in this order) the bag recorder (``--record``), ems_agent, vehicle_sim and cycle_player,
all in one namespace, with localhost discovery and a per-run ROS log folder. The graph ends
when the player has played every loop, or on Ctrl-C / SIGTERM: children get SIGINT (the
recorder closes its bag), then SIGTERM, then SIGKILL after timeouts. Exit code 0 when the player
finished and every child exited cleanly. This is the PyPI-machine stand-in for
``ros2 launch hev_ems_agent graph.launch.py`` (same nodes, same parameters).
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

STOP_TIMEOUTS_S = (10.0, 3.0, 3.0)
"""Seconds to wait after SIGINT, SIGTERM and SIGKILL before escalating."""
POLL_S = 0.1
"""How often the launcher checks its children, s."""
RECORDER_DRAIN_S = 2.0
"""After the player finished, the other nodes are stopped first and the recorder gets this long
to write what is still queued (it lags the lock-step pair on a loaded machine) before SIGINT."""
RECORDER_MODULE = "hev_msgs_py.nodes.bag_recorder"
"""Module of the bag recorder node (hev_msgs_py)."""
RECORDER_READY_TIMEOUT_S = 60.0
"""Longest wait for the recorder to subscribe to the sim's and agent's topics, s."""
RECORDED_BEFORE_PLAY = ("vehicle/speed", "vehicle/accel", "vehicle/battery", "vehicle/energy",
                        "vehicle/step", "episode/events")
"""Topics the recorder must have subscribed before the player starts (+ ems/engine_cmd)."""


class RecorderWatch:
    """Forwards the recorder's output and notes the topics it reports recording."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc, self.topics = proc, set()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            sys.stdout.write(line)
            match = re.search(r"recording (\S+) \[", line)
            if match:
                self.topics.add(match.group(1).strip("/"))

    def ready(self, namespace: str, wanted: tuple[str, ...]) -> bool:
        """True when every wanted (relative) topic is recorded in ``namespace``."""
        ns = namespace.strip("/")
        return all(f"{ns}/{t}".strip("/") in self.topics for t in wanted)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command line of the launcher."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--cycle", default="NEDC", help="cycle name, CSV file or MCAP bag to play")
    p.add_argument("--loops", type=int, default=1, help="episodes to play (0 = forever)")
    p.add_argument("--checkpoint", default="", help="policy_path of the agent (.pt)")
    p.add_argument("--agent-mode", choices=("infer", "train"), default="infer")
    p.add_argument("--transfer-mode", choices=("full", "all-but-output"), default="full")
    p.add_argument("--seed", type=int, default=0, help="agent seed (train mode)")
    p.add_argument("--save-path", default="", help="agent save_path (train mode checkpoint)")
    p.add_argument("--agent-flag", action="append", default=[], metavar="FLAG",
                   help="extra ems_agent flag, repeatable, e.g. --agent-flag=--ddpg.learning-starts=100")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                   help="lock-step (as fast as the agent) or real time at --rate")
    p.add_argument("--rate", type=float, default=1.0, help="real-time factor (realtime mode)")
    p.add_argument("--soc-init", type=float, default=0.6, help="SoC at each episode start")
    p.add_argument("--namespace", default="", help="ROS namespace of every node, e.g. /car2")
    p.add_argument("--record", action=argparse.BooleanOptionalAction, default=False,
                   help="record every topic of the namespace to an MCAP bag")
    p.add_argument("--bag", default="", help="bag folder (default: bags/run_<time>)")
    p.add_argument("--no-agent", action="store_true", help="run without ems_agent (fallback)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: env)")
    p.add_argument("--log-dir", default="", help="ROS_LOG_DIR (default: a temp folder)")
    p.add_argument("--timeout-s", type=float, default=0.0, help="stop after this long (0 = none)")
    args = p.parse_args(argv)
    from hev_msgs_py.errors import ParamError
    from hev_msgs_py.topics import check_namespace
    try:                               # once here, not as a traceback in each of the nodes
        args.namespace = check_namespace(args.namespace)
    except ParamError as exc:
        p.exit(2, f"{p.prog}: error: --namespace: {exc}\n")
    return args


def graph_env(args: argparse.Namespace) -> dict[str, str]:
    """Environment of the children: localhost discovery, log folder, optional domain id."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["ROS_LOG_DIR"] = args.log_dir or env.get("ROS_LOG_DIR") or tempfile.mkdtemp(prefix="hev_ros_log_")
    env["PYTHONUNBUFFERED"] = "1"
    if args.domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(args.domain_id)
    return env


def node_commands(args: argparse.Namespace) -> list[tuple[str, list[str]]]:
    """(name, argv) of every child, in start order."""
    py = sys.executable
    ros = ["--ros-args", "-r", f"__ns:={args.namespace}"] if args.namespace else []
    cmds: list[tuple[str, list[str]]] = []
    if args.record:
        bag = args.bag or f"bags/run_{time.strftime('%Y%m%d_%H%M%S')}"
        from hev_msgs_py.topics import TOPICS
        names = ",".join(t.name for t in TOPICS)
        cmds.append(("bag_recorder", [py, "-m", RECORDER_MODULE, "--bag-path", bag,
                                      "--topics", names, *ros]))
    if not args.no_agent:
        agent = [py, "-m", "hev_ems_agent.nodes.ems_agent", "--mode", args.agent_mode,
                 "--transfer-mode", args.transfer_mode, "--seed", str(args.seed)]
        agent += ["--policy-path", args.checkpoint] if args.checkpoint else []
        agent += ["--save-path", args.save_path] if args.save_path else []
        agent += list(args.agent_flag)
        cmds.append(("ems_agent", agent + ros))
    cmds.append(("vehicle_sim", [py, "-m", "hev_sim.nodes.vehicle_sim", "--mode", args.mode,
                                 "--rate", str(args.rate), "--soc-init", str(args.soc_init),
                                 *(["--agent-wait-s", "0"] if args.no_agent else []), *ros]))
    cmds.append(("cycle_player", [py, "-m", "hev_sim.nodes.cycle_player", "--cycle", args.cycle,
                                  "--loops", str(args.loops), "--mode", args.mode,
                                  "--rate", str(args.rate),
                                  "--min-subscribers", "2" if args.record else "1", *ros]))
    return cmds


def stop_all(procs: list[tuple[str, subprocess.Popen]]) -> dict[str, int]:
    """SIGINT every child (last started first), escalating per :data:`STOP_TIMEOUTS_S`."""
    for sig, timeout in zip((signal.SIGINT, signal.SIGTERM, signal.SIGKILL), STOP_TIMEOUTS_S):
        alive = [(n, p) for n, p in reversed(procs) if p.poll() is None]
        if not alive:
            break
        for _name, proc in alive:
            proc.send_signal(sig)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and any(p.poll() is None for _, p in alive):
            time.sleep(POLL_S)
    return {name: proc.wait() for name, proc in procs}


def run(args: argparse.Namespace) -> int:
    """Start the graph, wait for the player (or a signal / timeout), stop everything."""
    env = graph_env(args)
    procs: list[tuple[str, subprocess.Popen]] = []
    stop = {"signal": None}

    def on_signal(signum, _frame):
        stop["signal"] = signum
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    started = time.monotonic()
    reason = "start-up interrupted"
    try:
        watch = None
        for name, cmd in node_commands(args):
            if name == "cycle_player" and watch is not None:
                wanted = RECORDED_BEFORE_PLAY + (() if args.no_agent else ("ems/engine_cmd",))
                deadline = time.monotonic() + RECORDER_READY_TIMEOUT_S
                while (not watch.ready(args.namespace, wanted) and time.monotonic() < deadline
                       and stop["signal"] is None):
                    time.sleep(POLL_S)
            print(f"[launch_graph] starting {name}: {' '.join(cmd)}", flush=True)
            # own process group: a terminal Ctrl-C reaches the launcher only, which forwards it
            piped = {"stdout": subprocess.PIPE, "stderr": subprocess.STDOUT, "text": True}
            proc = subprocess.Popen(cmd, env=env, start_new_session=True,
                                    **(piped if name == "bag_recorder" else {}))
            procs.append((name, proc))
            if name == "bag_recorder":
                watch = RecorderWatch(proc)
        player = procs[-1][1]
        reason = "player finished"
        while player.poll() is None:
            dead = [(n, p.returncode) for n, p in procs if p.poll() is not None]
            if stop["signal"] is not None:
                reason = f"signal {stop['signal']}"
                break
            if dead:
                reason = f"{dead[0][0]} exited with {dead[0][1]}"
                break
            if args.timeout_s and time.monotonic() - started > args.timeout_s:
                reason = f"timeout {args.timeout_s} s"
                break
            time.sleep(POLL_S)
    finally:
        recorder = [(n, p) for n, p in procs if n == "bag_recorder"]
        if recorder and reason == "player finished":
            stop_all([(n, p) for n, p in procs if n != "bag_recorder"])
            time.sleep(RECORDER_DRAIN_S)
        codes = stop_all(procs)
        for s, handler in old.items():
            signal.signal(s, handler)
    print(f"[launch_graph] stopped ({reason}); exit codes {codes}", flush=True)
    clean = all(c in (0, -signal.SIGINT) for c in codes.values())
    return 0 if reason == "player finished" and clean else 1


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    return run(parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
