"""Hermetic ROS 2 test helpers: a private domain per test, child nodes, bounded waits.

Every test gets its own ``ROS_DOMAIN_ID`` (1–100, reserved with a lock file so concurrent pytest
runs on one machine never share one), ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a temp
``ROS_LOG_DIR``. Child processes inherit that environment; they are stopped with SIGINT, then
SIGTERM, then SIGKILL. Every wait takes a timeout and fails with a message saying what it
waited for. Example::

    import pytest
    from std_msgs.msg import String
    from hev_msgs_py.qos import EVENTS_QOS
    from ros_helpers import ros_domain  # noqa: F401  (the pytest fixture)

    @pytest.mark.ros
    def test_events(ros_domain, tmp_path):
        node = ros_domain.node("probe")              # in-test node, same private domain
        got = ros_domain.collect(node, String, "episode/events", EVENTS_QOS)
        proc = ros_domain.start(["bag_player", "--bag-path", str(tmp_path / "run")])
        # or ros_domain.start(["-m", "hev_sim.nodes.vehicle_sim", "--ros-args", "-p", "x:=1"])
        ros_domain.wait_for_publishers(node, "episode/events", 1, timeout_s=10)
        ros_domain.spin_until(lambda: len(got) >= 2, timeout_s=10, what="2 events")
        assert proc.stop() == 0                      # SIGINT → clean exit (then TERM, KILL)
        assert got.msgs[0].data.startswith("{")      # got.received_ns: DDS receive times

Outside pytest use ``with RosDomain(tmp_dir) as dom: ...``. Only a SingleThreadedExecutor with
``spin_once`` is used (MultiThreadedExecutor is slow/unsafe with these wheels).
"""
from __future__ import annotations

import fcntl
import itertools
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import pytest

DOMAIN_MIN, DOMAIN_MAX = 1, 100
"""Domain ids handed out (Fast DDS on Linux supports 0–101; 0 is everyone's default)."""
LOCK_DIR = Path(tempfile.gettempdir()) / "hev_ros_test_domains"
"""Lock files reserving domain ids across concurrent test processes."""
SIGINT_TIMEOUT_S = 10.0
"""How long a child gets to exit after SIGINT before SIGTERM."""
SIGTERM_TIMEOUT_S = 3.0
"""How long a child gets after SIGTERM before SIGKILL."""
_COUNTER = itertools.count()


def reserve_domain_id() -> tuple[int, Any]:
    """Reserve a free domain id; returns ``(id, lock_handle)`` (close the handle to release)."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    span = DOMAIN_MAX - DOMAIN_MIN + 1
    start = (os.getpid() * 7 + next(_COUNTER) * 13) % span
    for i in range(span):
        domain = DOMAIN_MIN + (start + i) % span
        handle = open(LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError(f"all ROS domain ids {DOMAIN_MIN}–{DOMAIN_MAX} are in use by other tests")


def ros_env(domain_id: int, log_dir: Path) -> dict[str, str]:
    """The inherited environment plus this test's ROS settings."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED="1")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def resolve_command(cmd: Sequence[str]) -> list[str]:
    """``["-m", mod, ...]`` / ``["-c", code]`` → this interpreter; a console script → venv bin/."""
    cmd = [str(c) for c in cmd]
    if cmd and cmd[0] in ("-m", "-c"):
        return [sys.executable, *cmd]
    script = Path(sys.executable).parent / cmd[0]
    return [str(script), *cmd[1:]] if script.exists() else cmd


def _default_signals() -> None:
    """In the child, before exec: SIGINT and SIGTERM back to their default dispositions.

    A test run started in the background of a non-interactive shell (``pytest &``, CI runners)
    inherits SIGINT *ignored*, and Python then installs no KeyboardInterrupt handler: a child
    started from there would not stop on SIGINT as it does from a terminal.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


class RosProcess:
    """A child process with its output captured to a file (no pipe can fill up)."""

    def __init__(self, cmd: Sequence[str], env: dict[str, str], log_path: Path) -> None:
        self.cmd = resolve_command(cmd)
        self.log_path = log_path
        self._log = open(log_path, "wb")
        self.popen = subprocess.Popen(self.cmd, env=env, stdout=self._log,
                                      stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                      preexec_fn=_default_signals)

    @property
    def pid(self) -> int:
        """Process id."""
        return self.popen.pid

    def alive(self) -> bool:
        """True while the child runs."""
        return self.popen.poll() is None

    def output(self) -> str:
        """Everything the child printed so far (stdout and stderr)."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait_for_output(self, pattern: str, timeout_s: float) -> re.Match:
        """Wait until the output matches regex ``pattern``; fails on timeout or early exit."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            match = re.search(pattern, self.output())
            if match:
                return match
            if not self.alive():
                break
            time.sleep(0.02)
        raise AssertionError(f"{self.cmd[0]}: no output matching {pattern!r} within {timeout_s} s "
                             f"(exit code {self.popen.poll()}); output:\n{self.output()[-3000:]}")

    def send(self, sig: int) -> None:
        """Send a signal if the child still runs."""
        if self.alive():
            self.popen.send_signal(sig)

    def wait(self, timeout_s: float) -> int:
        """Wait for the child to exit on its own; fails with its output on timeout."""
        try:
            return self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{self.cmd[0]} still running after {timeout_s} s; output:\n"
                                 f"{self.output()[-3000:]}") from None

    def stop(self, sigint_timeout_s: float = SIGINT_TIMEOUT_S,
             sigterm_timeout_s: float = SIGTERM_TIMEOUT_S) -> int:
        """SIGINT, then SIGTERM, then SIGKILL after the timeouts; returns the exit code."""
        for sig, timeout in ((signal.SIGINT, sigint_timeout_s), (signal.SIGTERM, sigterm_timeout_s),
                             (signal.SIGKILL, 5.0)):
            if not self.alive():
                break
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()
        return self.popen.wait(timeout=5.0)


class Collector:
    """Messages received on one subscription, with their times.

    ``recv_ns``: monotonic time the callback ran; ``received_ns`` / ``source_ns``: the DDS
    receive and publish timestamps (system clock), free of this process's executor jitter.
    """

    def __init__(self) -> None:
        self.msgs: list[Any] = []
        self.recv_ns: list[int] = []
        self.received_ns: list[int] = []
        self.source_ns: list[int] = []

    def __call__(self, msg: Any, info: Any) -> None:
        self.msgs.append(msg)
        self.recv_ns.append(time.monotonic_ns())
        self.received_ns.append(int(info["received_timestamp"]))
        self.source_ns.append(int(info["source_timestamp"]))

    def __len__(self) -> int:
        return len(self.msgs)


class RosDomain:
    """A private ROS domain for one test: env, an rclpy Context, nodes and child processes."""

    def __init__(self, work_dir: Path | str) -> None:
        self.work_dir = Path(work_dir)
        self.log_dir = self.work_dir / "ros_log"
        self.domain_id, self._lock = reserve_domain_id()
        self.env = ros_env(self.domain_id, self.log_dir)
        self.processes: list[RosProcess] = []
        self.context: Any = None
        self.executor: Any = None
        self._nodes: list[Any] = []

    def __enter__(self) -> "RosDomain":
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        self.log_dir.mkdir(parents=True, exist_ok=True)
        # rclpy sets up logging once per process: keep this process's log out of ~/.ros/log
        os.environ.setdefault("ROS_LOG_DIR", str(Path(tempfile.gettempdir()) / "hev_ros_test_logs"))
        self.context = Context()
        # No rclpy signal handlers in the test process: Ctrl-C must still stop pytest.
        rclpy.init(context=self.context, domain_id=self.domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.executor = SingleThreadedExecutor(context=self.context)
        return self

    def __exit__(self, *exc: Any) -> None:
        import rclpy
        try:
            for proc in self.processes:
                proc.stop()
            for node in self._nodes:
                self.executor.remove_node(node)
                node.destroy_node()
            self.executor.shutdown(timeout_sec=1.0)
        finally:
            rclpy.try_shutdown(context=self.context)
            self._lock.close()

    def start(self, cmd: Sequence[str], name: str | None = None) -> RosProcess:
        """Start a console script (``["bag_recorder", ...]``) or ``["-m", "pkg.mod", ...]``."""
        label = name or ("python" if cmd[0] == "-c" else
                         Path(str(cmd[1] if cmd[0] == "-m" else cmd[0])).name)
        log = self.work_dir / f"{label}.{len(self.processes)}.out"
        proc = RosProcess(cmd, self.env, log)
        self.processes.append(proc)
        return proc

    def node(self, name: str, **kwargs: Any) -> Any:
        """Create an in-test node in this domain, added to the executor."""
        from rclpy.node import Node
        node = Node(name, context=self.context, **kwargs)
        self.executor.add_node(node)
        self._nodes.append(node)
        return node

    def collect(self, node: Any, msg_type: type, topic: str, qos: Any, *,
                raw: bool = False) -> Collector:
        """Subscribe and gather messages (CDR ``bytes`` when ``raw``)."""
        sink = Collector()
        node.create_subscription(msg_type, topic, sink, qos, raw=raw)
        return sink

    def spin_for(self, seconds: float) -> None:
        """Spin the in-test nodes for ``seconds``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.01, max(deadline - time.monotonic(), 0)))

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Spin until ``predicate()``; fails naming ``what`` (and dead children) on timeout."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                dead = [f"{p.cmd[0]} exited {p.popen.poll()}:\n{p.output()[-2000:]}"
                        for p in self.processes if not p.alive()]
                raise AssertionError(f"timed out after {timeout_s} s waiting for {what}"
                                     + ("; " + "\n".join(dead) if dead else ""))
            self.executor.spin_once(timeout_sec=0.01)

    def wait_for_publishers(self, node: Any, topic: str, count: int = 1,
                            timeout_s: float = 10.0) -> None:
        """Wait until ``topic`` (resolved against ``node``) has ``count`` publishers."""
        self.spin_until(lambda: node.count_publishers(topic) >= count, timeout_s,
                        f"{count} publisher(s) on {topic}")

    def wait_for_subscribers(self, node: Any, topic: str, count: int = 1,
                             timeout_s: float = 10.0) -> None:
        """Wait until ``topic`` has ``count`` subscribers."""
        self.spin_until(lambda: node.count_subscribers(topic) >= count, timeout_s,
                        f"{count} subscriber(s) on {topic}")

    def wait_for_match(self, endpoint: Any, count: int = 1, timeout_s: float = 10.0) -> None:
        """Wait until a Publisher/Subscription is matched with ``count`` remote endpoints."""
        what = f"{count} match(es) for {endpoint.topic_name}"
        counter = (endpoint.get_subscription_count if hasattr(endpoint, "get_subscription_count")
                   else endpoint.get_publisher_count)
        self.spin_until(lambda: counter() >= count, timeout_s, what)


@pytest.fixture
def ros_domain(tmp_path: Path):
    """Pytest fixture: a :class:`RosDomain` in ``tmp_path``, torn down after the test."""
    with RosDomain(tmp_path) as domain:
        yield domain
