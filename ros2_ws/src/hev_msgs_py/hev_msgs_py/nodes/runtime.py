"""The node runtime every hev node shares: flags, start-up, the spin loop and a clean stop.

* :func:`parse_node_flags` — a node's config flags before ``--ros-args`` (``--help`` needs no
  ROS), the rest for rclpy;
* :class:`StopRequest` + :func:`start_ros` — rclpy starts with its signal handlers off; SIGINT
  and SIGTERM only set a flag that the loops poll (rclpy's own handler shut the context down from
  its signal thread while the spin thread was inside a wait or a take: ``RCLError: rcl_shutdown
  already called`` or, for a real-time node, SIGSEGV);
* :func:`spin_loop` / :func:`run_node` — one thread spinning a node's per-step half
  (``<node>_io``, no parameter services, on :func:`compat_rclpy.subscription_waiter`) and its
  main half (parameters, services, events) between steps; :func:`spin_until_shutdown` for nodes
  with one executor (the bag nodes);
* :func:`node_main` — the graph nodes' console entry point: executors, then nodes destroyed,
  then rclpy shut down, all in the main thread (:func:`destroy_node_pair`, :func:`try_shutdown`).
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time
from typing import Any, Callable, Sequence

from hev_msgs_py import compat_rclpy
from hev_msgs_py.config import add_arguments, flag_values, parameter_specs

__all__ = ["SLOW_PERIOD_S", "split_ros_args", "parse_node_flags", "message_class", "StopRequest",
           "start_ros", "spin_once_safe", "spin_until_shutdown", "spin_loop", "run_node",
           "node_main", "destroy_node_pair", "try_shutdown"]

SLOW_PERIOD_S = 0.05
"""Period of the main node's ``spin_once(0)`` (parameters, services, episode events), s. Each
call rebuilds rclpy's wait set, so 100 Hz cost a few per cent of a lock-step graph's time; 20 Hz
keeps a parameter set or service call within 50 ms of its arrival."""
ROS_EPILOG = ("ROS arguments follow --ros-args, e.g. --ros-args -r __ns:=/car2 "
              "-p mode:=realtime")
"""The ``--help`` epilog of the graph nodes."""


def split_ros_args(args: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split arguments (without the program name) into (own flags, ``--ros-args …``)."""
    args = list(args)
    if "--ros-args" in args:
        i = args.index("--ros-args")
        return args[:i], args[i:]
    return args, []


def _check_ranges(cls: type, overrides: dict) -> None:
    from hev_msgs_py.errors import ParamError
    from hev_msgs_py.params import check_value
    for spec in parameter_specs(cls):
        reason = check_value(spec, overrides.get(spec.name))
        if reason:
            raise ParamError(reason)


def parse_node_flags(argv: Sequence[str], cls: type, prog: str, doc: str | None,
                     check: Callable[[type, dict], Any] | None = None,
                     epilog: str | None = ROS_EPILOG) -> tuple[dict, list[str]]:
    """Split a node's command line into config-flag values and rclpy's arguments.

    Everything after ``--ros-args`` goes to rclpy untouched; the flags before it are the config
    dataclass's fields (:func:`hev_msgs_py.config.add_arguments`), so ``--help`` works without
    ROS. ``check(cls, values)`` validates the values (raising ``ValueError``; default: ranges and
    choices of the specs); a bad flag exits with code 2 and the reason before ROS starts.

    Args:
        argv: the full command line, program name first.

    Returns:
        ``(values, ros_argv)``: the flags given (dotted field → value; tuple fields split on
        commas) and ``[argv[0], ...ros]``.
    """
    own, ros = split_ros_args(argv[1:])
    parser = argparse.ArgumentParser(prog=prog, description=(doc or "").split("\n\n")[0],
                                     epilog=epilog)
    add_arguments(parser, cls)
    values = flag_values(parser.parse_args(own), cls, split_tuples=True)
    try:
        _check_ranges(cls, values)             # what ROS itself needs: ranges, choices, UTF-8
        if check is not None:
            check(cls, values)
    except ValueError as exc:
        parser.error(str(exc))
    return values, list(argv[:1]) + ros


def message_class(type_name: str) -> type:
    """``pkg/msg/Type`` → the rclpy message class (ValueError naming the type if unknown)."""
    try:
        pkg, kind, name = type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise ValueError(f"message type {type_name!r} is not importable here; install its "
                         "interface package") from None


class StopRequest:
    """SIGINT / SIGTERM as a flag the spin loops poll, instead of rclpy's asynchronous shutdown.

    The loop ends between two iterations and the caller then destroys its executors and nodes
    and shuts rclpy down, in that order, in the main thread. A second signal is ignored.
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


def start_ros(ros_argv: list[str]) -> StopRequest:
    """Install a :class:`StopRequest` and ``rclpy.init`` with rclpy's signal handlers off."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    stop = StopRequest()
    stop.install()
    rclpy.init(args=ros_argv, signal_handler_options=SignalHandlerOptions.NO)
    return stop


def spin_once_safe(executor: Any, context: Any, timeout_s: float,
                   stop: Callable[[], bool] | None = None) -> bool:
    """One ``spin_once``; False once ``stop()`` or the context is shut down, else True."""
    from rclpy.executors import ExternalShutdownException
    if not context.ok() or (stop is not None and stop()):
        return False
    try:
        executor.spin_once(timeout_sec=timeout_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        return False
    except Exception as exc:  # noqa: BLE001 - judged below
        if not compat_rclpy.is_rcl_error(exc) or context.ok():
            raise               # a real error, not a shutdown racing the wait
        return False
    return context.ok() and not (stop is not None and stop())


def spin_until_shutdown(executor: Any, context: Any, done: Callable[[], bool] = lambda: False,
                        period_s: float = 0.05) -> None:
    """``spin_once`` until ``done()`` (e.g. a :class:`StopRequest`) or the context shuts down."""
    while not done() and spin_once_safe(executor, context, period_s, done):
        pass


def spin_loop(fast: Any, slow: Any, poll: Any, fast_timeout_s: float,
              slow_period_s: float = 0.01, should_stop: Any = None) -> None:
    """Bounded ``spin_once`` loop over two executors in one thread.

    ``fast`` spins the per-step entities (a node without parameter services); ``slow`` the node
    with parameters, services and episode events, at most every ``slow_period_s``. Everything
    runs in this thread, so a parameter callback (e.g. a policy swap) always falls between two
    steps.

    Args:
        fast: executor (or :class:`compat_rclpy.SubscriptionWaiter`) of the per-step node.
        slow: executor of the main node.
        poll: called after every iteration (timeouts, draining taken topics).
        fast_timeout_s: longest wait for a per-step callback, s.
        slow_period_s: period of the main node's ``spin_once(0)``, s.
        should_stop: optional callable; the loop ends when it returns True.

    An exception raised after the context was shut down (e.g. inside a take) ends the loop
    cleanly; one raised while the context is still up propagates.
    """
    context, next_slow = fast.context, 0.0
    while context.ok() and not (should_stop is not None and should_stop()):
        try:
            fast.spin_once(timeout_sec=fast_timeout_s)
            now = time.monotonic()
            if now >= next_slow:
                slow.spin_once(timeout_sec=0.0)
                next_slow = now + slow_period_s
            poll()
        except Exception:  # noqa: BLE001 - judged below
            if context.ok():
                raise
            return              # the context was shut down mid-call


def fast_executor(io: Any) -> Any:
    """The ``spin_once`` object of a per-step node: an executor if it has timers, else the
    faster :func:`compat_rclpy.subscription_waiter`."""
    from rclpy.executors import SingleThreadedExecutor
    if list(io.timers):
        fast = SingleThreadedExecutor()
        fast.add_node(io)
        return fast
    return compat_rclpy.subscription_waiter(io)


def run_node(node: Any, fast_timeout_s: float, should_stop=None) -> None:
    """Spin ``node`` (slow executor) and ``node.io`` (fast) in one thread until shutdown."""
    from rclpy.executors import SingleThreadedExecutor
    fast = fast_executor(node.io)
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


def node_main(argv, cls: type, name: str, doc: str | None, build, load_errors=(),
              run_kwargs=lambda node: {"fast_timeout_s": 0.01}, check=None) -> int:
    """The shared console entry point of the graph nodes.

    Parses ``--flags`` of config ``cls`` (:func:`parse_node_flags`, validated by ``check``),
    starts rclpy with the remaining ``--ros-args`` (:func:`start_ros`), builds the node with
    ``build(overrides)`` and spins it with :func:`run_node` (``run_kwargs(node)`` gives its
    arguments) until SIGINT/SIGTERM or the node's own ``should_stop``. Returns 0 on a clean stop,
    2 when ``build`` raises one of ``load_errors`` (printed as ``<name>: <reason>``).
    """
    from rclpy.executors import ExternalShutdownException
    argv = list(sys.argv if argv is None else argv)
    overrides, ros_argv = parse_node_flags(argv, cls, name, doc, check)
    stop = start_ros(ros_argv)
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


def destroy_node_pair(node: Any) -> None:
    """Destroy a graph node's ``<node>_io`` half (if any) and then the node (before shutdown)."""
    io = getattr(node, "io", None)
    if io is not None:
        io.destroy_node()
    node.destroy_node()


def try_shutdown() -> None:
    """``rclpy.try_shutdown()`` that tolerates a shutdown that happened in between.

    ``try_shutdown`` checks ``ok()`` and then shuts down, not atomically: a shutdown landing in
    between raised ``RCLError: rcl_shutdown already called`` and turned a clean stop into exit 1.
    """
    import rclpy
    try:
        rclpy.try_shutdown()
    except Exception as exc:  # noqa: BLE001 - judged below
        if not (compat_rclpy.is_rcl_error(exc) and "already called" in str(exc)):
            raise
