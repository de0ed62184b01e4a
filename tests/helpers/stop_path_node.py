"""A minimal graph node run by ``hev_msgs_py.nodes.runtime.node_main`` (tests/test_node_signals).

Like the graph nodes, a main node with an ``io`` half whose timer is the per-step work. On tick
``--at-tick`` the timer callback sends this process ``--signal`` (the signal lands inside a
callback of the per-step executor); the teardown sends the other signal while it destroys the
io node (a second signal must be ignored). Every stage prints a ``stop-path:`` line.

    python tests/helpers/stop_path_node.py --signal SIGTERM --at-tick 3
"""
from __future__ import annotations

import os
import signal
import sys
from dataclasses import dataclass, field

from hev_msgs_py.nodes.runtime import node_main

TICK_PERIOD_S = 0.02
"""Timer period of the io half, s."""


@dataclass(frozen=True)
class StopPathConfig:
    """Flags of the stop-path test node."""

    signal: str = field(default="SIGINT", metadata={"choices": ("SIGINT", "SIGTERM")})
    """Signal the node sends itself from its timer callback."""
    at_tick: int = field(default=3, metadata={"range": (1, 1000)})
    """Timer tick (1-based) inside whose callback the signal is sent."""


def say(text: str) -> None:
    """One ``stop-path:`` line, flushed (the test reads the order of the lines)."""
    print(f"stop-path: {text}", flush=True)


def build(overrides: dict):
    """The node pair; the io timer signals on tick ``at_tick``, the teardown signals again."""
    import rclpy
    from rclpy.node import Node
    cfg = StopPathConfig(**overrides)
    sig = signal.Signals[cfg.signal]
    other = signal.SIGTERM if sig == signal.SIGINT else signal.SIGINT
    node, io = Node("stop_path"), Node("stop_path_io")
    node.io, node.poll = io, lambda: None
    ticks = [0]

    def tick() -> None:
        ticks[0] += 1
        say(f"tick {ticks[0]}")
        if ticks[0] == cfg.at_tick:
            os.kill(os.getpid(), sig)
    io.create_timer(TICK_PERIOD_S, tick)
    destroy_io, destroy_node = io.destroy_node, node.destroy_node

    def io_destroyed() -> None:
        say(f"destroy io, context ok {rclpy.ok()}")
        os.kill(os.getpid(), other)
        destroy_io()

    def node_destroyed() -> None:
        say(f"destroy node, context ok {rclpy.ok()}")
        destroy_node()
    io.destroy_node, node.destroy_node = io_destroyed, node_destroyed
    return node


def main(argv=None) -> int:
    import rclpy
    rc = node_main(argv, StopPathConfig, "stop_path", __doc__, build)
    say(f"node_main returned {rc}")
    say(f"context ok {rclpy.ok()}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
