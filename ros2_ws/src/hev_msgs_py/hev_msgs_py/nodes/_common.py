"""Shared plumbing of the hev_msgs_py nodes: argv split, message classes, the spin loop."""
from __future__ import annotations

import importlib
import signal
import sys
from typing import Any, Callable, Sequence

__all__ = ["split_ros_args", "message_class", "spin_until_shutdown", "spin_once_safe",
           "quiet_signals"]


def split_ros_args(argv: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """Split ``argv`` (without the program name) into (own flags, ``--ros-args …``)."""
    args = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in args:
        i = args.index("--ros-args")
        return args[:i], args[i:]
    return args, []


def parse_node_args(argv: Sequence[str] | None, prog: str, doc: str | None,
                    specs: Sequence[Any]) -> tuple[list[Any], list[str]]:
    """Parse a node's own flags (``--help`` needs no ROS) and split off its ``--ros-args``.

    Returns ``(parameter_overrides, rclpy_init_args)``; a bad flag exits with code 2 and the
    reason before ROS starts.
    """
    import argparse

    from hev_msgs_py.errors import ParamError
    from hev_msgs_py.params import add_cli_flags, cli_overrides
    own, ros_args = split_ros_args(argv)
    parser = argparse.ArgumentParser(prog=prog, description=(doc or "").split("\n")[0])
    add_cli_flags(parser, specs)
    try:
        overrides = cli_overrides(parser.parse_args(own), specs)
    except ParamError as exc:
        parser.error(str(exc))
    return overrides, [sys.argv[0], *ros_args]


def message_class(type_name: str) -> type:
    """``pkg/msg/Type`` → the rclpy message class (ValueError naming the type if unknown)."""
    try:
        pkg, kind, name = type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise ValueError(f"message type {type_name!r} is not importable here; install its "
                         "interface package") from None


def spin_once_safe(executor: Any, context: Any, timeout_s: float) -> bool:
    """One ``spin_once``; False once the context is shut down (SIGINT/SIGTERM), else True."""
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException
    if not context.ok():
        return False
    try:
        executor.spin_once(timeout_sec=timeout_s)
    except (KeyboardInterrupt, ExternalShutdownException):
        return False
    except RCLError:
        if context.ok():        # a real error, not the shutdown racing the wait
            raise
        return False
    return context.ok()


def spin_until_shutdown(executor: Any, context: Any, done: Callable[[], bool] = lambda: False,
                        period_s: float = 0.05) -> None:
    """``spin_once`` until the context shuts down (SIGINT/SIGTERM) or ``done()``."""
    while not done() and spin_once_safe(executor, context, period_s):
        pass


def quiet_signals() -> None:
    """Make SIGINT/SIGTERM only shut ROS down, never raise mid-write.

    Call before ``rclpy.init``: rclpy's handler shuts the context down (ending
    :func:`spin_until_shutdown`) and then chains to these no-op handlers instead of raising
    KeyboardInterrupt in the middle of a bag write; a second signal during close is harmless.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: None)
