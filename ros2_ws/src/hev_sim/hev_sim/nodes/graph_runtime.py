"""ROS-side runtime shared by the graph nodes (cycle_player, vehicle_sim, ems_agent).

Parameters from config dataclasses (:func:`declare_config`) and the
single-thread spin of a node's two halves (:func:`run_node`): the main node (parameters,
services, episode events) and its ``<node>_io`` node (the per-step subscriptions, no parameter
services), waited on by :class:`SubscriptionWaiter` — see docs/architecture.md (issue 5).
"""
from __future__ import annotations

import dataclasses
import time

from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from hev_msgs_py import qos, topics, validation
from hev_msgs_py.params import add_validator, declare_from_specs
from hev_sim import configtools
from hev_sim.nodes.core import cli_overrides, spin_loop, take_one
from hev_sim.nodes.message_bounds import message_bounds

SLOW_PERIOD_S = 0.05
"""Period of the main node's ``spin_once(0)`` (parameters, services, episode events), s. Each
call rebuilds rclpy's wait set (~0.3–0.8 ms here), so 100 Hz cost 3–8 % of a lock-step graph's
time; 20 Hz keeps a parameter set or service call within 50 ms of its arrival."""
DIAGNOSTICS_PERIOD_S = 0.5
"""Shortest interval between two ``diagnostics`` messages of one node (sent only on change)."""


def episode_event_or_warn(node: Node, msg):
    """The :class:`EpisodeEvent` of an ``episode/events`` message, or None if malformed (then
    counted and logged, rate-limited, by the node's :class:`InputDiagnostics`)."""
    return node.inputs.check(topics.EPISODE_EVENTS, validation.episode_event_checked, msg).value


class InputDiagnostics:
    """A node's :class:`hev_msgs_py.validation.InputGuard` and its ``diagnostics`` publisher.

    ``check(topic, checker, msg, ...)`` returns the checker's :class:`Checked` verdict (never
    raises); :meth:`poll` publishes the counts when they changed, at most every
    :data:`DIAGNOSTICS_PERIOD_S`, and :meth:`publish` at once (episode ends, start-up).
    """

    def __init__(self, node: Node, bounds=None) -> None:
        self.guard = validation.InputGuard(node.get_name(), node.get_logger().warn,
                                           bounds or message_bounds())
        self.pub = make_pub(node, topics.DIAGNOSTICS, qos.DIAGNOSTICS_QOS)
        self.next_s = 0.0
        self.publish()

    @property
    def bounds(self):
        """The value envelope the guard applies."""
        return self.guard.bounds

    def check(self, topic: str, checker, msg, *args):
        """The guard's verdict on ``msg`` (counted, logged if bad)."""
        return self.guard.check(topic, checker, msg, *args)

    def publish(self) -> None:
        """Send the counts now."""
        self.pub.publish(self.guard.to_msg())
        self.next_s = time.monotonic() + DIAGNOSTICS_PERIOD_S

    def poll(self) -> None:
        """Send the counts if they changed and the period has passed."""
        if self.guard.changed and time.monotonic() >= self.next_s:
            self.publish()


def unused_callback(_msg) -> None:
    """Callback of subscriptions read with take_all (never spun)."""


class SubscriptionWaiter:
    """``spin_once`` for a node that only has subscriptions, on one reusable rcl wait set.

    rclpy's executor rebuilds its wait set in Python on every call (~170 µs measured per wake-up
    on these machines); this waits on the same rcl wait set (``rclpy_implementation.WaitSet``, as
    the executor does internally) and takes the messages itself (~50 µs). Used for the per-step
    ``<node>_io`` nodes when they have no timers (lock-step mode).
    """

    def __init__(self, node: Node) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation
        self.subs = list(node.subscriptions)
        self.context = node.context
        self.wait_set = rclpy_implementation.WaitSet(len(self.subs), 0, 0, 0, 0, 0,
                                                     node.context.handle)

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        """Release the wait set (before the node's subscriptions are destroyed)."""
        del timeout_sec
        self.wait_set.clear_entities()
        self.wait_set.destroy_when_not_in_use()
        self.subs = []
        return True

    def spin_once(self, timeout_sec: float) -> None:
        """Wait up to ``timeout_sec`` for messages and run their callbacks."""
        if not self.subs:
            time.sleep(timeout_sec)
            return
        ws = self.wait_set
        ws.clear_entities()
        for sub in self.subs:
            ws.add_subscription(sub.handle)
        ws.wait(int(timeout_sec * 1e9))
        ready = ws.get_ready_entities("subscription")
        for sub in self.subs:
            if sub.handle.pointer in ready:
                msg = take_one(sub)         # the wait set is level-triggered: more waiting
                if msg is not None:         # messages wake the next wait at once, so one
                    sub.callback(msg)       # take per wake-up spares the empty take


def run_node(node: Node, fast_timeout_s: float, should_stop=None) -> None:
    """Spin ``node`` (slow executor) and ``node.io`` (fast) in one thread until shutdown."""
    if list(node.io.timers):
        fast = SingleThreadedExecutor()
        fast.add_node(node.io)
    else:
        fast = SubscriptionWaiter(node.io)
    slow = SingleThreadedExecutor()
    slow.add_node(node)
    try:
        spin_loop(fast, slow, node.poll, fast_timeout_s, slow_period_s=SLOW_PERIOD_S,
                  should_stop=should_stop)
    finally:
        for executor in (fast, slow):
            shutdown = getattr(executor, "shutdown", None)
            if shutdown is not None:
                shutdown(timeout_sec=1.0)


class StopRequest:
    """SIGINT / SIGTERM as a flag the spin loop polls, instead of rclpy's asynchronous shutdown.

    rclpy's own handler shuts the context down from its signal thread while this thread may be
    inside a wait set, a ``take`` or a timer call; under load that race ended a node with
    SIGSEGV (exit −11) now and then. With the flag, the loop ends between two iterations (within
    ``fast_timeout_s``) and :func:`node_main` then destroys the executors and nodes and shuts
    rclpy down in that order, in this thread. A second signal is ignored (the stop is under way).
    """

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = ""

    def install(self) -> None:
        """Take SIGINT and SIGTERM (call from the main thread, before ``rclpy.init``)."""
        import signal
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, _frame) -> None:
        import signal
        self.requested = True
        self.signal_name = signal.Signals(signum).name

    def __call__(self) -> bool:
        return self.requested


def node_main(argv, cls: type, name: str, doc: str | None, build, load_errors=(),
              run_kwargs=lambda node: {"fast_timeout_s": 0.01}) -> int:
    """The shared console entry point of the graph nodes.

    Parses ``--flags`` of config ``cls`` (``--help`` works without ROS), initialises rclpy with the
    remaining ``--ros-args`` (rclpy's signal handlers off: see :class:`StopRequest`), builds the
    node with ``build(overrides)`` and spins it with :func:`run_node` (``run_kwargs(node)`` gives
    its arguments) until SIGINT/SIGTERM or the node's own ``should_stop``. Returns 0 on a clean
    stop, 2 when ``build`` raises one of ``load_errors`` (printed as ``<name>: <reason>``).
    """
    import sys

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    argv = list(sys.argv if argv is None else argv)
    overrides, ros_argv = cli_overrides(argv, cls, name, doc)
    stop = StopRequest()
    stop.install()
    rclpy.init(args=ros_argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        node = build(overrides)
        kwargs = dict(run_kwargs(node))
        own_stop = kwargs.pop("should_stop", None)
        run_node(node, should_stop=lambda: stop() or (own_stop is not None and own_stop()),
                 **kwargs)
    except tuple(load_errors) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            destroy_node_pair(node)
        try_shutdown()
    return 0


def destroy_node_pair(node: Node) -> None:
    """Destroy a graph node's ``<node>_io`` half and then the node itself (before shutdown)."""
    io = getattr(node, "io", None)
    if io is not None:
        io.destroy_node()
    node.destroy_node()


def try_shutdown() -> None:
    """``rclpy.try_shutdown()`` that tolerates rclpy's own SIGINT handler shutting down first.

    ``try_shutdown`` checks ``ok()`` and then shuts down, not atomically: a SIGINT landing in
    between (the launcher stops every node with one) raised ``RCLError: rcl_shutdown already
    called`` and turned a clean stop into exit code 1.
    """
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    try:
        rclpy.try_shutdown()
    except RCLError as exc:
        if "already called" not in str(exc):
            raise


def make_pub(node: Node, name: str, profile):
    """A publisher of contract topic ``name`` (type from hev_msgs_py.topics) on ``node``."""
    return node.create_publisher(topics.topic(name).msg_type, name, profile)


def declare_config(node: Node, cls: type, overrides: dict | None = None, checks=None):
    """Declare ``cls``'s fields as parameters (CLI flags as defaults), validate, build ``cls``.

    Shared by the hev nodes: ranges/choices go into the descriptors, runtime sets are validated
    (``checks``: extra per-name checks returning a reason), and the config is rebuilt through
    ``configtools.from_dict`` so a bad value raises ``ConfigError`` naming the field.
    """
    overrides = overrides or {}
    specs = [dataclasses.replace(s, default=overrides.get(s.name, s.default))
             for s in configtools.parameter_specs(cls)]
    values = declare_from_specs(node, specs)
    add_validator(node, specs, checks)
    return configtools.from_dict(cls, {k: v for k, v in values.items() if v is not None})


